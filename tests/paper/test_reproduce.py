"""``scpg reproduce``: every experiment at --quick size, asserted on measured spikes.

Quick sizes use 3-4 seeds and 2-5 s runs. Tolerances: the paper's bands are ±1 Hz
around single values and our means over 3 seeds have sd ~0.5-1 Hz (docs/model.md),
so the tests check the headline *behaviour* (alternation, the frequency rising with
Ref, saturation, the stability trend), and the report rows' arithmetic.
"""

import csv
import json

import pytest

from scpg.cli import main
from scpg.experiments.reproduce import reproduce

pytestmark = pytest.mark.paper


def rows(path):
    return list(csv.DictReader(open(path)))


def test_cpg_ab_quick(tmp_path):
    out = tmp_path / "cpg-ab"
    done = reproduce("cpg-ab", out, quick=True, scheduler="inline", progress=False)
    rep = {r["quantity"]: r for r in done["cpg-ab"]["report"]}
    assert rep["alternation index, 2.2 nA"]["ours_mean"] > 0.85
    f = rep["CPG_AB frequency (A+B), 2.2 nA"]
    assert 9.0 < f["ours_mean"] < 16.0 and f["n"] == 4  # paper 11.6 Hz; calibrated ~13 Hz
    # 10 nA: a lock, one half-centre tonic (docs/model.md, the 10 nA caption), reported as missed, not hidden
    ten = rep["CPG_AB frequency (A+B), 10 nA"]
    assert not ten["within"] and ten["healthy_fraction"] == 0.0 and ten["verdict"] == "FAILS"
    assert (out / "raster_2p2nA.png").stat().st_size > 20_000
    table = rows(out / "table.csv")
    assert {r["i_st_na"] for r in table} == {"2.2", "10.0"} and len(table) == 8
    assert json.loads((out / "config.json").read_text())["jobs"][0]["seeds"] == [1, 2, 3, 4]


def test_population_size_quick_on_a_local_dask_cluster(tmp_path):
    out = tmp_path / "pop"
    done = reproduce("population-size", out, quick=True, scheduler="local", workers=2, progress=False)
    summary = rows(out / "summary.csv")
    assert [int(s["size"]) for s in summary] == [10, 40, 100]
    assert all(int(s["n"]) == 24 for s in summary)
    sd = {int(s["size"]): float(s["sd_hz"]) for s in summary}
    assert sd[100] < sd[10]  # bigger populations give a steadier rhythm (the paper's trend)
    assert len(list((out / "chunks").glob("*.json"))) == 6
    assert done["population-size"]["report"][0]["quantity"] == "largest sd for sizes >= 40"


def test_steps_random_ramp_quick(tmp_path):
    for name in ("steps", "random", "ramp"):
        reproduce(name, tmp_path / name, quick=True, scheduler="inline", progress=False)
    steps = {int(r["segment"]): float(r["mean_hz"]) for r in rows(tmp_path / "steps" / "summary.csv")}
    assert min(steps[1], steps[3]) > max(steps[0], steps[2], steps[4]) + 1.0  # 5 V segments faster
    rand = json.loads((tmp_path / "random" / "report.json").read_text())
    assert rand[2]["quantity"].startswith("correlation") and rand[2]["ours_mean"] > 0.5
    ramp = [float(r["mean_hz"]) for r in rows(tmp_path / "ramp" / "summary.csv")]
    assert max(ramp) > ramp[0] + 2.0  # the ramp speeds the rhythm up from Ref = 0


def test_reproduce_all_quick_writes_the_report(tmp_path, capsys):
    out = tmp_path / "all"
    assert main(["reproduce", "all", "--quick", "--scheduler", "inline", "--no-progress", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    for name in ("cpg-ab", "population-size", "steps", "random", "ramp", "sweep", "spinnaker", "loihi"):
        assert f"## {name}" in report
        assert (out / name / "table.csv").exists()
    assert "![sweep](sweep/sweep.png)" in report and "![loihi](loihi/platforms.png)" in report
    # The two neuromorphic numerics beside the float engine, same seeds and draws (measured at quick size:
    # Loihi 2's integer LIF follows the exact curve, r = 0.999; CPG_AB alone 12.4 Hz on both).
    loihi = {r["quantity"]: r for r in json.loads((out / "loihi" / "report.json").read_text())}
    assert loihi["Pearson r of the sweep, loihi-emulated vs native"]["ours_mean"] > 0.95
    ab = [loihi[f"CPG_AB alone, A+B ({b})"]["ours_mean"] for b in ("native", "loihi-emulated")]
    assert abs(ab[1] - ab[0]) < 0.1 * ab[0]
    assert "| CPG_AB frequency (A+B), 2.2 nA | 11.6 |" in report
    assert "| quantity | paper | band | ours | n | rhythm | verdict | note |" in report
    printed = capsys.readouterr().out
    assert "paper" in printed
    # A number of the paper that no band reads is never 'ok': it says 'no band' with ours minus the paper's
    for line in printed.splitlines():
        if "range of the mean sweep curve" in line:
            assert line.startswith("no band") and "ours - paper" in line


def test_a_row_without_a_band_is_never_ok():
    from scpg.experiments.reproduce import _row

    banded = _row("x", "frequency", 15.0, (14.0, 16.0), [15.2, 15.4])
    missed = _row("x", "frequency", 15.0, (14.0, 16.0), [18.0])
    number = _row("x", "range", 15.04, None, [6.52], check=lambda m: m > 0)     # the check passes ...
    words = _row("x", "rises", "rises", None, [2.0], check=lambda m: m > 0)
    broken = _row("x", "rises", "rises", None, [-1.0], check=lambda m: m > 0)
    assert (banded.verdict, missed.verdict) == ("ok", "MISS")
    assert number.verdict == "no band" and number.distance == pytest.approx(6.52 - 15.04)   # ... and is no 'ok'
    assert (words.verdict, broken.verdict) == ("holds", "FAILS") and words.distance is None
    assert number.to_json()["verdict"] == "no band"


def test_unknown_experiment_lists_the_known_ones(tmp_path, capsys):
    assert main(["reproduce", "walk", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "experiment = 'walk' is unknown" in err and "population-size" in err and "all" in err


def test_unreachable_scheduler_fails_fast(tmp_path, capsys):

    assert main(["reproduce", "cpg-ab", "--quick", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)]) == 2
    assert not list((tmp_path / "chunks").glob("*.json"))       # failed before any work (the connect timeout is 5 s)
    assert "scheduler = 'tcp://127.0.0.1:9' is unreachable" in capsys.readouterr().err


def test_a_folder_from_another_configuration_is_refused(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["reproduce", "steps", "--quick", "--scheduler", "inline", "--no-progress", "--out", str(out)]) == 0
    assert main(["reproduce", "ramp", "--quick", "--scheduler", "inline", "--no-progress", "--out", str(out)]) == 2
    assert "was written by a different configuration" in capsys.readouterr().err


def test_seed_base_runs_an_experiment_on_other_seeds(tmp_path, capsys):
    """``--seed 500``: consecutive seeds from 500 (never those of the calibration), and each report row
    says which fraction of its runs kept a healthy rhythm, measured from the table's rows."""
    out = tmp_path / "sweep"
    assert main(["reproduce", "sweep", "--quick", "--seed", "500", "--scheduler", "inline", "--no-progress",
                 "--out", str(out)]) == 0
    assert "rhythm" in capsys.readouterr().out
    table = rows(out / "table.csv")
    assert sorted({int(r["seed"]) for r in table}) == [500, 501, 502]
    config = json.loads((out / "config.json").read_text())
    assert config["seed_base"] == 500 and config["jobs"][0]["seeds"] == [500, 501, 502]
    report = json.loads((out / "report.json").read_text())
    first = [r for r in table if float(r["ref_rate_hz"]) == 0.0]
    expected = sum(r["rhythm_healthy"] == "True" for r in first) / len(first)
    assert report[0]["healthy_fraction"] == pytest.approx(expected)
    assert all(r["healthy_fraction"] is not None for r in report)


def _worker_settings() -> dict:
    import os

    import dask

    return {"profile": dask.config.get("distributed.worker.profile.enabled"),
            **{k: os.environ.get(k) for k in ("NUMBA_NUM_THREADS", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")}}


def test_the_embedded_cluster_workers_run_without_the_costs_a_study_does_not_need():
    """Measured: the workers' sampling profiler (6 % of a chunk's Python) and the nanny's 64 KiB trim threshold
    (synapse arrays faulted in anew each chunk) slowed every study; each worker is one numba thread."""
    from scpg.studies import EMBEDDED_WORKER_CONFIG, close, connect

    client = connect("local", 1)
    try:
        got = client.submit(_worker_settings, pure=False).result()
    finally:
        close(client, "local")
    assert got == {"profile": False, "NUMBA_NUM_THREADS": "1",
                   "MALLOC_MMAP_THRESHOLD_": str(EMBEDDED_WORKER_CONFIG[
                       "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_"]),
                   "MALLOC_TRIM_THRESHOLD_": str(EMBEDDED_WORKER_CONFIG[
                       "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"])}

"""The command line only parses: fast start, choices and defaults from the registries, the JSON contract."""

import json
import subprocess
import sys

import pytest

from scpg.cli import main


def imported_by(argv: list[str]) -> set[str]:
    """Modules loaded by ``scpg ARGV`` (run in a fresh interpreter)."""
    code = ("import sys; from scpg.cli import main\n"
            "try:\n    main(%r)\nexcept SystemExit:\n    pass\n"
            "print(','.join(sorted(sys.modules)), file=sys.stderr)" % argv)
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stderr
    return set(err.strip().splitlines()[-1].split(","))


def test_top_level_help_loads_no_numerics():
    mods = imported_by(["--help"])
    assert not {"numpy", "scipy", "numba", "matplotlib", "brian2", "mujoco"} & mods


def test_run_help_loads_no_scipy_numba_or_matplotlib():
    mods = imported_by(["run", "--help"])
    assert "scpg.backends.registry" in mods
    assert not {"scipy", "numba", "matplotlib", "brian2", "mujoco", "scpg.analysis.summary"} & mods


def test_a_short_run_loads_no_scipy_or_matplotlib_and_with_the_build_no_numba(tmp_path):
    """A 5 s ``scpg run --no-plot`` measures with numpy alone (SciPy's import was most of its wall time);
    where ``make`` built the run path ahead of time (scpg.aot), it does not import numba either."""
    from scpg import jit

    mods = imported_by(["run", "--no-plot", "--duration-ms", "5000", "--out", str(tmp_path / "r")])
    assert (tmp_path / "r" / "summary.json").exists()
    assert not {"scipy", "matplotlib", "brian2", "mujoco", "dask"} & mods
    # Nor what only a study or a threaded batch needs (logging and a thread pool), nor numpy's masked arrays.
    assert not {"scpg.studies", "logging", "concurrent.futures", "numpy.ma"} & mods
    if jit.record() is not None:
        assert "numba" not in mods and "llvmlite" not in mods


def test_help_lists_what_the_registries_hold(capsys):
    from scpg.backends.registry import available_backends, backends_with
    from scpg.model.presets import PRESETS
    from scpg.robot.config import DEFAULT_VALUES

    for argv, names in ((["run", "--help"], available_backends() + list(PRESETS)),
                        (["robot", "--help"], backends_with(streams=True)),
                        (["robot-adapt", "--help"], ["payload 0,1,2,4", "slope 0,-10,10"])):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        for name in names:
            assert name in text, (argv, name)
    assert DEFAULT_VALUES["payload"] == (0.0, 1.0, 2.0, 4.0)


def test_isolate_ab_is_preset_cpg_ab(tmp_path, capsys):
    args = ["run", "--duration-ms", "600", "--seed", "4", "--no-plot", "--json"]
    assert main(args + ["--isolate-ab", "--out", str(tmp_path / "a")]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(args + ["--preset", "cpg-ab", "--out", str(tmp_path / "b")]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["provenance"]["network"] == b["provenance"]["network"]
    assert (tmp_path / "a" / "spikes.npz").read_bytes() == (tmp_path / "b" / "spikes.npz").read_bytes()
    assert main(args + ["--isolate-ab", "--preset", "paper-v1", "--out", str(tmp_path / "c")]) == 0
    assert set(json.loads(capsys.readouterr().out)["rate_hz"]) == {"A", "B"}
    assert main(args + ["--isolate-ab", "--config", str(tmp_path / "a" / "config.toml"),
                        "--out", str(tmp_path / "d")]) == 2
    assert "--isolate-ab and --config are exclusive" in capsys.readouterr().err


def test_summary_json_keeps_its_keys(tmp_path, capsys):
    """The keys users script against: measurements, rhythm health, segments and the backend's record."""
    assert main(["run", "--duration-ms", "1500", "--no-plot", "--json", "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("backend", "seed", "duration_ms", "dt_ms", "analysis_start_ms", "rate_hz", "population_frequency_hz",
                "burst_frequency_hz", "wall_time_s", "frequency_hz", "interval_frequency_hz", "alternation",
                "rhythm", "segments", "ab_rate_correlation", "spectral_peak_hz", "provenance", "backend_info"):
        assert key in s, key
    assert set(s["rhythm"]) == {"healthy", "alternation", "longest_gap_ms", "longest_burst_ms", "tonic", "silent"}
    assert set(s["segments"][0]) == {"start_ms", "stop_ms", "ref_rate_hz", "frequency_hz", "interval_frequency_hz"}
    info = s["backend_info"]
    assert info["kernel"] in ("numba", "numpy") and info["package"] == "scpg" and info["version"]
    assert info["timings"]["total_s"] >= info["timings"]["run_s"] > 0
    assert s["provenance"]["kernel"] == info["kernel"]


def test_spikes_are_written_plain_by_default_and_compressed_on_request(tmp_path):
    import numpy as np

    from scpg.results import SpikeData

    args = ["run", "--duration-ms", "2000", "--seed", "2", "--no-plot"]
    assert main(args + ["--out", str(tmp_path / "plain")]) == 0
    assert main(args + ["--compress-spikes", "--out", str(tmp_path / "zip")]) == 0
    plain, packed = tmp_path / "plain" / "spikes.npz", tmp_path / "zip" / "spikes.npz"
    a, b = SpikeData.load(plain), SpikeData.load(packed)
    assert np.array_equal(a.times_ms, b.times_ms) and np.array_equal(a.senders, b.senders)
    assert a.slices == b.slices and a.duration_ms == b.duration_ms == 2000.0 and len(a.times_ms) > 1000
    assert packed.stat().st_size < plain.stat().st_size
    with np.load(plain) as raw:          # the keys users read: unchanged
        assert {"times_ms", "senders", "populations", "slices", "duration_ms"} <= set(raw.files)


@pytest.mark.parametrize("command, records", [("robot", ["WalkConfig"]), ("live", ["LiveConfig", "SampleFormat"])])
def test_every_config_field_has_a_flag_and_its_default(command, records):
    """The robot and live commands' flags are built from their records' fields: each field has one, and
    parsing no flags gives the record's defaults (the robot's video aside: the command line films)."""
    from dataclasses import MISSING, fields

    from scpg.cli import _parser
    from scpg.flags import flag_name
    from scpg.robot import config
    from scpg.robot.hardware import live

    argv = [command] + (["--serial", "/dev/null"] if command == "live" else [])
    args = _parser(command).parse_args(argv)
    for name in records:
        cls = getattr(config, name, None) or getattr(live, name)
        for f in fields(cls):
            if f.name == "sample_format":
                continue
            assert "cli" in f.metadata, f"{name}.{f.name} has no flag"
            assert hasattr(args, f.name), (name, f.name, flag_name(f))
            expected = True if (command, f.name) == ("robot", "video") else (
                "/dev/null" if f.name == "port" else f.default if f.default is not MISSING else None)
            assert getattr(args, f.name) == expected, (name, f.name)


def test_a_record_field_without_a_flag_is_refused():
    import argparse
    from dataclasses import dataclass, field

    from scpg.flags import add_options, option

    @dataclass
    class Half:
        b: float = field(default=2.0, metadata=option("has one"))
        a: float = 1.0

    with pytest.raises(TypeError, match="Half.a has no flag"):
        add_options(argparse.ArgumentParser(), Half)


@pytest.mark.parametrize("argv", [["run", "--sensor-voltage", "nan"], ["robot", "--model", "dog"],
                                  ["robot", "--speed", "9"], ["reproduce", "nope"], ["calibrate", "--trials", "0"],
                                  ["compare", "--seeds", "0"]])
def test_a_refused_value_loads_no_scipy_mujoco_or_plotting(argv, tmp_path):
    """A bad value is refused before the heavy imports: what a refused command loads is what its check needs
    (this is why it answers in a fraction of a second; the time itself is not asserted)."""
    out = ["--out", str(tmp_path / ("c.json" if argv[0] == "calibrate" else "o"))]
    mods = imported_by(argv + out)
    assert not {"scipy", "matplotlib", "mujoco", "gymnasium", "brian2", "dask"} & mods, argv


def test_a_builtin_backend_loads_without_reading_the_installed_entry_points(monkeypatch):
    """Reading every installed package's entry points costs about 0.1 s; ``scpg run`` on a built-in engine
    does not pay it (listing the backends, e.g. for --help, still does)."""
    import importlib.metadata as md

    from scpg.backends import registry

    registry.REGISTRY.clear_cache()

    def refuse(**kw):
        raise AssertionError("entry points were read")

    monkeypatch.setattr(md, "entry_points", refuse)
    assert registry.backend_spec("native").name == "native"
    registry.REGISTRY.clear_cache()


def test_listing_the_backends_loads_no_numba():
    """Every engine module declares its spec without its simulator: the integer engines' kernels live apart
    (numba's import also imports SciPy: about a second of `scpg robot`'s start before they did)."""
    code = ("import sys; from scpg.backends.registry import backends_with, capabilities\n"
            "names = backends_with(streams=True); [capabilities(n) for n in names]\n"
            "print(','.join(sorted(sys.modules)), file=sys.stderr)")
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stderr
    mods = set(err.strip().splitlines()[-1].split(","))
    assert "scpg.backends.loihi_emulated" in mods and "scpg.backends.spinnaker_emulated" in mods
    assert not {"numba", "scipy", "brian2", "nest"} & mods

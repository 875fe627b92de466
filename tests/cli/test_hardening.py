"""Finished work is never lost or mixed: folder claims, locks, corrupt chunks, bad schedulers, stale files."""

import json
import subprocess
import sys

import pytest
from tests.waiting import wait_until

from scpg.cli import main

QUICK = ["--quick", "--scheduler", "inline", "--no-progress"]


def test_a_claim_without_finished_chunks_is_taken_over(tmp_path, capsys):
    """A study that failed before its first chunk (bad scheduler, say) leaves manifest.json only;
    another study may then use the folder, as nothing was computed there."""
    out = tmp_path / "x"
    assert main(["reproduce", "steps", "--quick", "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)]) == 2
    assert (out / "manifest.json").exists() and not list((out / "chunks").glob("*.json"))
    assert main(["reproduce", "ramp", *QUICK, "--out", str(out)]) == 0
    assert json.loads((out / "manifest.json").read_text())["study"] == "ramp"


def test_a_folder_in_use_by_a_live_process_is_refused_and_a_stale_lock_taken_over(tmp_path, capsys):
    out = tmp_path / "x"
    out.mkdir()
    # a live process that holds the folder's lock and waits on its stdin (no clock): it runs until it is killed
    holder = subprocess.Popen([sys.executable, "-c", "import sys; from scpg.outputs import FolderLock\n"
                               f"with FolderLock({str(out)!r}):\n    print('held', flush=True); sys.stdin.read()"],
                              stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"in use by process {holder.pid}" in err[0]
    finally:
        holder.kill()          # killed: no exit handler runs, the kernel drops its lock, its file stays
        holder.wait()
    assert (out / ".lock").exists()
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0  # the holder is dead: the file is no writer
    assert not (out / ".lock").exists()


def test_a_corrupt_chunk_is_computed_again_and_said_so(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0
    table = (out / "table.csv").read_text()
    chunk = sorted((out / "chunks").glob("*.json"))[0]
    chunk.write_text(chunk.read_text()[:20])   # truncated, as by a full disk
    capsys.readouterr()
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0
    assert f"chunk {chunk} is empty or corrupt" in capsys.readouterr().err
    assert (out / "table.csv").read_text() == table


def test_a_malformed_scheduler_is_one_line(tmp_path, capsys):
    assert main(["reproduce", "steps", "--quick", "--scheduler", "foo", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scheduler = 'foo' is not allowed" in err[0]


def test_a_run_without_a_plot_leaves_no_older_plot_behind(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--duration-ms", "300", "--out", str(out)]) == 0
    assert (out / "raster.png").exists()
    assert main(["run", "--duration-ms", "300", "--no-plot", "--out", str(out)]) == 0
    assert not (out / "raster.png").exists() and (out / "summary.json").exists()


def test_a_binary_stimulus_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "stim.csv"
    path.write_bytes(bytes(range(256)) * 4)
    assert main(["run", "--stimulus", str(path), "--duration-ms", "100", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not text" in err[0] and "stim.csv" in err[0]


def test_a_stimulus_finer_than_the_time_step_is_refused_before_simulating(tmp_path, capsys):
    """30 000 rows at 10 us took 77 s for 0.3 s of simulation and gave 30 000 empty segments."""
    path = tmp_path / "fine.csv"
    rows = "\n".join(f"{k * 0.01:.2f},{(k % 5):d}" for k in range(30_000))
    path.write_text("time_ms,voltage_v\n" + rows + "\n")
    assert main(["run", "--stimulus", str(path), "--duration-ms", "300", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stimulus.times_ms[1]" in err[0] and "dt = 1 ms" in err[0]


def test_an_empty_or_binary_config_is_refused(tmp_path, capsys):
    for name, content in (("empty.toml", b""), ("comments.toml", b"# nothing\n"), ("bin.toml", bytes(range(256)))):
        path = tmp_path / name
        path.write_bytes(content)
        assert main(["run", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0], err


@pytest.mark.parametrize("toml, needle", [
    ('run = "x"', "run = 'x' is not a table; allowed: a [run] table"),
    ("network = 5", "network = 5 is not a table; allowed: a [network] table"),
    ("[network]\npreset = 'paper'\nprojections = 3", "network.projections = 3 is not an array"),
    ("[network]\npopulations = [1]", "network.populations[0] = 1 is not a table"),
    ("[run]\nduration_ms = true", "run.duration_ms = True is not a number; allowed: (0, 1e+08]"),
    ("[network]\n[[network.populations]]\nname = 'A'\nsize = 4\n[[network.projections]]\npre = 'A'\npost = 'A'\n"
     "probability = 0.5\nweight = 1.0\nreceptor = 'excitatory'\nallow_self_connections = 'no'",
     "allow_self_connections = 'no' is not a boolean; allowed: true, false"),
])
def test_a_config_of_the_wrong_kind_is_one_line_naming_the_field(toml, needle, tmp_path, capsys):
    """A section that is not a table, a list that is not an array of tables, a boolean where a number goes and a
    string where a boolean goes: each one line, exit 2 (a section that was a string was a traceback, true ran 1 ms,
    and 'no' allowed self-connections)."""
    path = tmp_path / "c.toml"
    path.write_text(toml + "\n")
    assert main(["run", "--config", str(path), "--duration-ms", "100", "--no-plot", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and needle in err, err


def test_messages_name_what_the_user_typed(tmp_path, capsys):
    cases = [
        (["run", "--sensor-voltage", "nan"], ["--sensor-voltage", "nan", "[0, 5] V"]),
        (["run", "--population-size", "0"], ["--population-size", "[1, 1000000]"]),
        (["run", "--seed", "99999999999999999999"], ["seed", "9223372036854775807"]),
        # a stimulus for a network without Ref was taken and reported, and changed nothing
        (["run", "--preset", "cpg-ab", "--ref-rate", "100"], ["--ref-rate = 100.0 has no effect", "preset 'paper'"]),
        (["run", "--sensor-mapping="], ["--sensor-mapping", "kind = ''", "'linear'"]),   # was read as linear
        (["robot-adapt", "--values="], ["values = '' has an empty item"]),               # ran the defaults
    ]
    for argv, needles in cases:
        assert main(argv + ["--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and all(n in err for n in needles), err
    with pytest.raises(SystemExit) as stop:       # an empty --out wrote into the current folder
        main(["run", "--duration-ms", "100", "--no-plot", "--out", ""])
    assert stop.value.code == 2 and "--out = '' is empty" in capsys.readouterr().err
    for flag in ("--config", "--stimulus"):          # a folder given for a file was said not to exist
        folder = tmp_path / f"folder{'.toml' if flag == '--config' else '.csv'}"
        folder.mkdir(exist_ok=True)
        assert main(["run", flag, str(folder), "--out", str(tmp_path / "o")]) == 2
        assert f"= {str(folder)!r} is a folder; allowed: a file" in capsys.readouterr().err
    path = tmp_path / "hh_params.toml"        # an unknown cell type with parameters: the type is what is wrong
    path.write_text('[network]\n[[network.populations]]\nname = "A"\nsize = 10\ncell_type = "HH"\n'
                    '[network.populations.parameters]\ntau_m = 20.0\n')
    assert main(["run", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "'HH' is an unknown cell type" in capsys.readouterr().err
    path = tmp_path / "hh.toml"
    path.write_text('[network]\n[[network.populations]]\nname = "A"\nsize = 10\ncell_type = "HH_cond_exp"\n')
    assert main(["run", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "'HH_cond_exp' is an unknown cell type" in capsys.readouterr().err


def test_a_scheduler_without_workers_times_out_with_one_line(tmp_path, capsys, monkeypatch):
    from dask.distributed import LocalCluster

    monkeypatch.setenv("SCPG_WORKER_TIMEOUT_S", "2")
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        assert main(["reproduce", "steps", "--quick", "--no-progress", "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "has no workers; waiting up to 2 s" in err
    last = err.strip().splitlines()[-1]
    assert "has no workers after 2 s" in last and "SCPG_WORKER_TIMEOUT_S" in last


def test_a_run_whose_spikes_cannot_fit_is_refused_before_simulating(tmp_path, capsys, monkeypatch):
    """--duration-ms 1e8 grew to 3.4 GB in 12 s before; the estimate (100 Hz per cell, 12 bytes a spike)
    refuses it at once. With a 0.01 GiB limit, 30 s of the 450-cell network (0.015 GiB) is refused too."""
    import time

    t0 = time.monotonic()
    assert main(["run", "--duration-ms", "1e8", "--out", str(tmp_path / "o")]) == 2
    assert time.monotonic() - t0 < 5.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GiB of spikes" in err[0] and "duration_ms = 1e+08" in err[0]
    monkeypatch.setenv("SCPG_MEMORY_LIMIT_GB", "0.01")
    assert main(["run", "--duration-ms", "30000", "--out", str(tmp_path / "o")]) == 2
    assert "GiB of spikes" in capsys.readouterr().err


def test_a_scheduler_killed_mid_run_is_one_line_and_loses_nothing(tmp_path):
    """Before: 64 lines and 3 tracebacks. Now one line: how many chunks are safe, and how to resume."""
    import socket
    from pathlib import Path

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    addr = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).parent / "dask")
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             **quiet)
    work = subprocess.Popen([dask, "worker", addr, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], **quiet)
    out = tmp_path / "pop"
    try:
        # The worker registers first (an event, not a sleep): on a loaded machine the study could otherwise
        # find the scheduler without workers and say so on a line of its own.
        from dask.distributed import Client

        with Client(addr, timeout="60s") as probe:
            probe.wait_for_workers(1, timeout=120)
        run = subprocess.Popen([sys.executable, "-m", "scpg", "reproduce", "population-size", "--quick",
                                "--no-progress", "--scheduler", addr, "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_until(lambda: list((out / "chunks").glob("*.json")) or run.poll() is not None, 300, "a first chunk")
        sched.kill()
        _, err = run.communicate(timeout=120)
    finally:
        for p in (sched, work):
            p.kill()
            p.wait()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert run.returncode == 2
    assert len(lines) == 1 and "nothing finished is lost" in lines[0] and "rerun the same command" in lines[0], lines
    assert list((out / "chunks").glob("*.json"))


def test_a_truncated_manifest_is_named(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 0
    (out / "manifest.json").write_text('{"study": "st')
    assert main(["reproduce", "steps", *QUICK, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{out / 'manifest.json'} is unreadable" in err[0]


def test_a_nan_voltage_says_not_a_number_everywhere(tmp_path, capsys):
    for argv in (["robot", "--open-loop-voltage", "nan", "--duration-s", "1", "--no-video"],
                 ["run", "--sensor-voltage", "nan"]):
        assert main(argv + ["--out", str(tmp_path / "o")]) == 2
        assert "is not a number" in capsys.readouterr().err

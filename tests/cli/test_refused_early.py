"""What cannot work is refused before any work, in one line naming the value and the allowed range."""

from __future__ import annotations

import pytest

from scpg.cli import main


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("value, says", [("inf", "is not finite"), ("nan", "is not a number"),
                                         ("1e30", "is out of range"), ("-1", "is out of range"),
                                         ("lots", "is not a number")])
def test_the_memory_limit_is_validated_like_any_option(value, says, monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("SCPG_MEMORY_LIMIT_GB", value)
    assert main(["run", "--duration-ms", "100", "--no-plot", "--out", str(tmp_path)]) == 2
    line = one_line(capsys)
    assert "SCPG_MEMORY_LIMIT_GB" in line and says in line and "allowed: (0," in line and "GiB" in line


def test_a_walk_that_would_not_fit_in_memory_is_refused_before_it_starts(tmp_path, capsys):
    pytest.importorskip("mujoco")
    assert main(["robot", "--duration-s", "86400", "--out", str(tmp_path)]) == 2
    line = one_line(capsys)
    assert "duration_s = 86400 would hold about" in line and "GiB" in line and "a shorter walk, or no video" in line
    assert not list(tmp_path.iterdir()) or not (tmp_path / "summary.json").exists()


def test_a_huge_stimulus_file_is_refused_before_it_is_read(tmp_path, capsys):
    from scpg.sensors.schedule import MAX_CSV_BYTES

    path = tmp_path / "big.csv"
    with open(path, "wb") as fh:            # sparse: the size is declared, nothing is written
        fh.truncate(MAX_CSV_BYTES + 1)
    assert main(["run", "--stimulus", str(path), "--out", str(tmp_path / "o")]) == 2
    line = one_line(capsys)
    assert "big.csv" in line and "MiB; allowed: at most 24 MiB" in line


def test_a_time_step_too_fine_for_loihis_decays_is_refused(tmp_path, capsys):
    cfg = tmp_path / "fine.toml"
    cfg.write_text('[network]\npreset = "paper"\ndt = 0.001\n')
    assert main(["run", "--backend", "loihi-emulated", "--config", str(cfg), "--duration-ms", "10",
                 "--out", str(tmp_path / "o")]) == 2
    line = one_line(capsys)
    assert "dt = 0.001 ms is too fine for loihi-emulated" in line and "allowed: dt >=" in line


def test_a_delay_shorter_than_the_time_step_is_refused(tmp_path, capsys):
    cfg = tmp_path / "coarse.toml"
    cfg.write_text('[network]\npreset = "paper"\ndt = 10.0\n')
    assert main(["run", "--config", str(cfg), "--duration-ms", "1000", "--out", str(tmp_path / "o")]) == 2
    line = one_line(capsys)
    assert "delay = 1 ms is shorter than dt = 10 ms; allowed: delays >= dt" in line


@pytest.mark.parametrize("argv, says", [
    (["robot-feedback", "--tune-seeds", "1.5"], "tune_seeds = '1.5': 1.5 is not an integer"),
    (["robot-feedback", "--tune-seeds", "1,1"], "tune_seeds = '1,1' names 1 twice"),
    (["robot-feedback", "--voltages", "0,0,0"], "voltages = '0,0,0' names 0 twice"),
    (["robot-feedback", "--conditions", ","], "conditions = ',' has an empty item"),
    (["robot-adapt", "--values", "0,,1"], "values = '0,,1' has an empty item"),
    (["run", "--format", ",,,"], "format = ',,,' has an empty item"),
    (["run", "--format", "nwb,nwb"], "format = 'nwb,nwb' names nwb twice"),
])
def test_a_list_flag_refuses_empty_duplicate_and_non_integer_items_before_any_file(argv, says, tmp_path, capsys):
    out = tmp_path / "new" / "out"
    assert main([*argv, "--out", str(out)]) == 2
    assert says in one_line(capsys)
    assert not out.exists()                 # refused before any work: not even an empty folder is left


def test_a_csv_field_past_csvs_limit_and_a_toml_nested_thousands_deep_are_one_line(tmp_path, capsys):
    big = tmp_path / "big.csv"
    big.write_text('time_ms,voltage_v\n0,"' + "x" * 200_000 + '"\n')
    assert main(["run", "--stimulus", str(big), "--out", str(tmp_path / "a")]) == 2
    assert "big.csv:2: not a CSV row (field larger than field limit" in one_line(capsys)
    deep = tmp_path / "deep.toml"
    deep.write_text('[network]\npreset = "paper"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", "--config", str(deep), "--out", str(tmp_path / "b")]) == 2
    assert "deep.toml: nested too deep" in one_line(capsys)


def test_compare_names_the_time_that_is_not_a_number_before_any_file(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--agreement-ms", "nan", "--out", str(out)]) == 2
    assert "agreement_ms = nan is not a number" in one_line(capsys)
    assert not out.exists()                       # no empty sweep.csv left behind


def test_a_dynamixel_port_that_is_a_regular_file_names_the_port_and_the_cause(tmp_path, capsys):
    pytest.importorskip("dynamixel_sdk")
    pytest.importorskip("serial")
    fake = tmp_path / "not-a-port"
    fake.write_text("")
    assert main(["live", "--serial", "/dev/ptmx", "--model", "hexapod", "--dynamixel", str(fake),
                 "--duration-s", "0.1"]) == 2
    line = one_line(capsys)
    assert f"dynamixel port = '{fake}' cannot be opened (SerialException" in line and "allowed: a serial device" in line

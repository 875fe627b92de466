"""``scpg compare``: agreement and the Ref sweep, written to disk, from the command line."""

import csv
import importlib.util
import json

import pytest

from scpg.cli import main

pytestmark = pytest.mark.skipif(importlib.util.find_spec("brian2") is None,
                                reason="brian2 is not installed (pip install 'scpg[brian2]')")


def test_compare_native_and_brian2(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "--backends", "native,brian2", "--rates", "0,90,180", "--seeds", "2", "--seed", "3",
               "--duration-ms", "1500", "--agreement-ms", "500", "--out", str(out)])
    assert rc == 0
    record = json.loads((out / "compare.json").read_text())
    assert record["agreement"]["brian2"]["identical"]
    # Identical spikes give identical frequencies, hence r = 1; the bar is 0.95.
    assert record["sweep"]["pearson_r"]["brian2"] >= 0.95
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == 2 * 3 * 2
    native = {(r["ref_rate_hz"], r["seed"]): r["frequency_hz"] for r in rows if r["backend"] == "native"}
    brian = {(r["ref_rate_hz"], r["seed"]): r["frequency_hz"] for r in rows if r["backend"] == "brian2"}
    assert native == brian
    assert (out / "sweep.png").stat().st_size > 10_000
    assert "Pearson r vs native" in (out / "table.md").read_text()
    assert "identical until 500 ms" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--backends", "native"], "at least two backends"),
    (["--backends", "native,warp-drive"], "backend = 'warp-drive' is unknown"),
    (["--rates", "0:x:1"], "rates = '0:x:1' is not allowed"),
    (["--rates", "0,2000"], "rates = 2000"),
    (["--rates", "0:10:0"], "rates step = 0.0"),              # a zero step: named, not the generic message
    (["--rates", "nan:10:1"], "rates start = nan"),
    (["--rates", "0:1000:1e-9"], "at most 10000"),            # a range that would be 10^12 rates: refused at once
    (["--rates", "0,,20"], "rates = '0,,20' has an empty item"),   # was read as 0,20
    (["--rates", "0,20,20"], "names 20 twice"),                # was swept twice, and compare.json said [0, 20]
    (["--rates", "20,20.0"], "names a rate twice"),
])
def test_compare_bad_input(tmp_path, capsys, argv, message):
    assert main(["compare", "--out", str(tmp_path), *argv]) == 2
    assert message in capsys.readouterr().err

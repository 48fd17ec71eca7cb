"""``auvctl reproduce``: the paper's cases with every column, beside the paper's numbers."""

from __future__ import annotations

import json

import pytest

from auvctl import paper
from auvctl.cli import main
from auvctl.report import paper_summary
from auvctl.reproduce import run_cases


def test_table4_columns_and_ratios(capsys, tmp_path):
    code = main(["reproduce", "--cases", "helical-d2", "--json", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    runs = json.loads(out)["runs"]
    assert [(r["controller"], r["iteration"]) for r in runs] == [
        ("ismc", 0), ("diarc", 0), ("larc", 0), ("larc", 1), ("larc", 2)]
    assert all(r["case"] == "helical-d2" and r["paper_table"] == "table4" for r in runs)
    total = {(r["controller"], r["iteration"]): r["metrics"]["total_mae"] for r in runs}
    assert total[("larc", 0)] == pytest.approx(total[("diarc", 0)], abs=1e-12)
    assert total[("larc", 2)] < total[("larc", 1)] < total[("diarc", 0)]
    assert runs[3]["paper"]["total_mae"] == paper.paper_tables()["table4"]["LARC-1"]["total_mae"]
    text = (tmp_path / "summary.txt").read_text()
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "LARC-2/LARC-1" in text and (tmp_path / "helical-d2" / "config.json").is_file()


def test_summary_fits_100_columns_and_names_cases():
    cases = run_cases(("ismc", "diarc", "larc"), ("combined-d1",), duration=120.0, iterations=1)
    text = paper_summary(cases)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "combined-d1 (—)" in text          # 120 s is not the paper's case: no table
    with pytest.raises(ValueError, match="helical-1"):
        run_cases(("ismc",), ("helical-1",))


def test_unknown_case_is_exit_2(capsys):
    assert main(["reproduce", "--cases", "helical-1"]) == 2
    err = capsys.readouterr()[1]
    assert err.startswith("auvctl reproduce: error: --cases: helical-1: ")

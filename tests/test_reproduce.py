"""``auvctl reproduce``: the paper's cases with every column, beside the paper's numbers;
its output folder and ``auvctl plot DIR``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvctl import files, paper
from auvctl.cli import main
from auvctl.report import paper_summary, table_doc, tables_markdown
from auvctl.reproduce import LOG_EVERY, run_cases

METRIC_KEYS = {"mae", "mse", "total_mae", "total_mse", "position_mae", "angle_mae",
               "position_mse", "angle_mse"}
AXES = {"x", "y", "z", "theta", "psi"}


def assert_subtotals(m):
    """position = x + y + z and angle = θ + ψ of the same record, and their sum the total."""
    for kind in ("mae", "mse"):
        v = m[kind]
        assert m[f"position_{kind}"] == pytest.approx(v["x"] + v["y"] + v["z"], rel=1e-12)
        assert m[f"angle_{kind}"] == pytest.approx(v["theta"] + v["psi"], rel=1e-12)
        assert m[f"position_{kind}"] + m[f"angle_{kind}"] == pytest.approx(
            m[f"total_{kind}"], abs=2e-4)          # the paper's totals are rounded


@pytest.fixture(scope="module")
def table4(tmp_path_factory):
    """One ``auvctl reproduce --cases helical-d2 --json --out DIR`` (no certificate)."""
    out = tmp_path_factory.mktemp("repro") / "out"
    import contextlib
    import io
    buf_out, buf_err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
        code = main(["reproduce", "--cases", "helical-d2", "--json", "--out", str(out),
                     "--no-certificate", "--quiet"])
    assert code == 0, buf_err.getvalue()
    return out, json.loads(buf_out.getvalue())


def test_table4_columns_and_runs(table4):
    out, doc = table4
    runs = doc["runs"]
    assert [(r["controller"], r["iteration"]) for r in runs] == [
        ("ismc", 0), ("diarc", 0), ("larc", 0), ("larc", 1), ("larc", 2)]
    assert all(r["case"] == "helical-d2" and r["paper_table"] == "table4" for r in runs)
    total = {(r["controller"], r["iteration"]): r["metrics"]["total_mae"] for r in runs}
    assert total[("larc", 0)] == pytest.approx(total[("diarc", 0)], abs=1e-12)
    assert total[("larc", 2)] < total[("larc", 1)] < total[("diarc", 0)]
    assert runs[3]["paper"]["total_mae"] == paper.paper_tables()["table4"]["LARC-1"]["total_mae"]
    text = (out / "summary.txt").read_text()
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "LARC-2/LARC-1" in text and (out / "helical-d2" / "config.json").is_file()


def test_tables_json_shape_and_ratios(table4):
    out, doc = table4
    tables = json.loads((out / "tables.json").read_text())
    assert tables == doc["tables"]
    assert list(tables) == ["table4", "protocols", "ablation"]
    t4 = tables["table4"]
    assert set(t4) == {"ours", "paper", "ratios"}
    cols = ["LARC-2", "LARC-1", "DIARC", "ISMC"]
    assert list(t4["ours"]) == cols and list(t4["paper"]) == cols
    for side in ("ours", "paper"):
        for m in t4[side].values():
            assert set(m) == METRIC_KEYS and set(m["mae"]) == AXES == set(m["mse"])
            assert_subtotals(m)
            assert list(m)[2:5] == ["total_mae", "position_mae", "angle_mae"]
    assert t4["paper"] == {c: paper.paper_tables()["table4"][c] for c in cols}
    runs = {(r["controller"], r["iteration"]): r["metrics"] for r in doc["runs"]}
    assert t4["ours"]["LARC-1"] == runs[("larc", 1)] and t4["ours"]["ISMC"] == runs[("ismc", 0)]
    names = {"LARC/DIARC": ("LARC-1", "DIARC"), "LARC/ISMC": ("LARC-1", "ISMC"),
             "DIARC/ISMC": ("DIARC", "ISMC"), "LARC-2/LARC-1": ("LARC-2", "LARC-1")}
    for side in ("ours", "paper"):
        r = t4["ratios"][side]
        assert set(r) == {f"{k}{s}" for k in names
                          for s in ("", "_mse", "_position_mae", "_angle_mae")}
        for k, (a, b) in names.items():       # each side from its own table
            assert r[k] == pytest.approx(t4[side][a]["total_mae"] / t4[side][b]["total_mae"],
                                         rel=1e-12)
            assert r[f"{k}_mse"] == pytest.approx(
                t4[side][a]["total_mse"] / t4[side][b]["total_mse"], rel=1e-12)
            for sub in ("position_mae", "angle_mae"):
                assert r[f"{k}_{sub}"] == pytest.approx(
                    t4[side][a][sub] / t4[side][b][sub], rel=1e-12)
    assert t4["ratios"]["paper"]["LARC-2/LARC-1"] == pytest.approx(1.0766 / 1.5504)
    md = (out / "tables.md").read_text()
    assert max(len(line) for line in md.splitlines()) <= 100
    assert "## Table 4" in md and "| LARC-2/LARC-1" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| Position MAE [m]"))
    cells = [c.strip() for c in row.strip("|").split("|")][1:]     # LARC-2, paper, LARC-1, …
    assert cells[1] == f"{t4['paper']['LARC-2']['position_mae']:.4f}" == "0.1051"
    assert cells[4] == f"{t4['ours']['DIARC']['position_mae']:.4f}"
    summary = (out / "summary.txt").read_text()
    assert "pos [m]" in summary.splitlines()[0] and "ang [deg]" in summary.splitlines()[0]


def test_case_folder_and_size(table4):
    out, _ = table4
    folder = out / "helical-d2"
    names = {p.name for p in folder.iterdir()}
    assert {"fig15_trajectory_3d.png", "fig16_position_errors.png", "fig17_angle_errors.png",
            "fig18_control_inputs.png", "learning_curve.png", "timeseries.nc",
            "metrics.json", "config.json"} <= names
    ds = files.read_dataset(folder / "timeseries.nc")
    assert dict(ds.sizes)["time"] == len(range(0, 100_000, LOG_EVERY))
    assert ds.attrs["log_every"] == LOG_EVERY and ds.attrs["paper_table"] == "table4"
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    assert size < 7e6                         # one case, decimated: ~5 MB (was ~140 MB)


def test_plot_dir_redraws_without_simulating(table4, monkeypatch, capsys):
    out, _ = table4
    import auvctl.learning.driver
    import auvctl.reproduce
    import auvctl.simulator

    def boom(*a, **k):
        raise AssertionError("auvctl plot must not simulate")

    for mod in (auvctl.simulator, auvctl.reproduce, auvctl.learning.driver):
        monkeypatch.setattr(mod, "simulate", boom)
    pngs = sorted((out / "helical-d2").glob("*.png"))
    for p in pngs:
        p.unlink()
    assert main(["plot", str(out)]) == 0, capsys.readouterr().err
    again = sorted((out / "helical-d2").glob("*.png"))
    assert [p.name for p in again] == [p.name for p in pngs]
    assert all(p.stat().st_size > 10_000 for p in again)
    assert main(["plot", str(out / "nowhere")]) == 2
    assert "auvctl plot: error: DIR: " in capsys.readouterr().err


def test_certificate_round_trip(tmp_path):
    from auvctl.frequency import Certificate

    om = np.geomspace(1e-3, 300.0, 7)
    curves = {("diarc", "helix"): np.linspace(0.1, 0.7, 28).reshape(7, 4)}
    lc = {("diarc", "helix"): (np.arange(42) * (1 + 0.5j)).reshape(2, 7, 3)}
    entries = [{"controller": "diarc", "trim": "helix", "axis": "along", "sup": 0.7,
                "omega_peak": 1.0, "draw": "nominal", "at_omega0": 0.2, "gain": 0.5}]
    cert = Certificate(gains=(0.5, 0.5, 0.5), cutoff_hz=0.1, order=2, dt=0.01,
                       scenario="helical-d1", draws=["nominal", "corner"], omega=om,
                       entries=entries, curves=curves, lc=lc)
    path = files.write_netcdf(tmp_path / "c.nc", files.certificate_layout(cert))
    back = files.read_certificate(path)                       # netCDF4 alone
    via_xr = files.certificate_from_dataset(files.read_dataset(path))
    np.testing.assert_array_equal(via_xr.lc[("diarc", "helix")], lc[("diarc", "helix")])
    np.testing.assert_array_equal(back.lc[("diarc", "helix")], lc[("diarc", "helix")])
    np.testing.assert_array_equal(back.curves[("diarc", "helix")], curves[("diarc", "helix")])
    assert back.sup == 0.7 and back.gains == (0.5, 0.5, 0.5) and back.draws == cert.draws
    figs = files.certificate_figures(back)
    assert set(figs) == {"ilc_certificate_bound", "ilc_certificate_nyquist"}


def test_summary_fits_100_columns_and_names_cases():
    cases = run_cases(("ismc", "diarc", "larc"), ("combined-d1",), duration=120.0, iterations=2)
    text = paper_summary(cases)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "combined-d1 (—)" in text          # 120 s is not the paper's case: no table
    # Tables 1–3 carry LARC-2 beside the paper's LARC (= LARC-1), with no paper value for it
    key, doc = table_doc("combined-d1", cases[0][1])
    assert key == "table1" and list(doc["ours"]) == ["LARC-2", "LARC", "DIARC", "ISMC"]
    trials = {r.iteration: r.metrics for r in cases[0][1] if r.controller == "larc"}
    assert doc["ours"]["LARC-2"] == trials[2].to_dict()
    assert doc["ours"]["LARC"] == trials[1].to_dict()
    assert doc["paper"]["LARC-2"] is None and doc["paper"]["LARC"]["total_mae"] == 1.4208
    ours = doc["ratios"]["ours"]
    assert ours["LARC-2/LARC-1"] == pytest.approx(trials[2].total_mae / trials[1].total_mae)
    assert "LARC-2/LARC-1" not in doc["ratios"]["paper"]
    md = tables_markdown({key: doc})
    assert max(len(line) for line in md.splitlines()) <= 100
    header = next(ln for ln in md.splitlines() if ln.startswith("| Index"))
    assert [c.strip() for c in header.strip("|").split("|")][1::2] == list(doc["ours"])
    assert "LARC-2" in text and "LARC-2/LARC-1" in text
    with pytest.raises(ValueError, match="helical-1"):
        run_cases(("ismc",), ("helical-1",))


def test_unknown_case_is_exit_2(capsys):
    assert main(["reproduce", "--cases", "helical-1"]) == 2
    err = capsys.readouterr()[1]
    assert err.startswith("auvctl reproduce: error: --cases: helical-1: ")


def test_protocol_rows_and_ablation(table4):
    """The protocol rows reuse the paper's runs where they are the same laws, and the
    ablation's first row is the paper's DIARC."""
    from auvctl.protocols import ABLATION, PROTOCOLS
    out, doc = table4
    tables = json.loads((out / "tables.json").read_text())
    total = {r["controller"]: r["metrics"]["total_mae"] for r in doc["runs"]
             if r["iteration"] == 0}
    prot = tables["protocols"]
    assert list(prot) == list(PROTOCOLS)
    rows = {name: p["cases"]["helical-d2"] for name, p in prot.items()}
    assert rows["paper"]["ismc"] == total["ismc"] and rows["paper"]["diarc"] == total["diarc"]
    assert rows["matched"]["ismc"] == rows["matched_gain"]["ismc"] != total["ismc"]
    assert rows["matched"]["diarc"] == rows["matched_flow"]["diarc"] != total["diarc"]
    for r in rows.values():
        assert r["diarc_over_ismc"] == pytest.approx(r["diarc"] / r["ismc"], rel=1e-12)
    abl = tables["ablation"]["helical-d2"]
    assert list(abl) == list(ABLATION) and abl["paper gains"] == total["diarc"]
    assert abl["adaptation off"] > 2 * abl["paper gains"]      # the surge channel needs it
    assert "## DIARC ablation" in (out / "tables.md").read_text()

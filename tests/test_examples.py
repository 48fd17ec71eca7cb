"""Smoke tests: the example scripts run against the installed package on short horizons,
and each asserts what its script shows (a number that falls, a file that holds what it
should). The longer ones are marked slow."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(script, *args, cwd):
    return subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_tune_kinematics_smoke(tmp_path):
    p = run("tune_kinematics.py", "--smoke", "--duration", "110", "--out", str(tmp_path),
            cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    best = json.loads(p.stdout)
    assert set(best["best"]) == {"k1", "k2", "k3", "delta_y", "delta_z"}
    assert best["best"]["k2"] in (5.0, 8.0)
    rows = json.loads((tmp_path / "tuning.json").read_text())["rows"]
    assert len(rows) == 2 and all(set(r["total_mae"]) == {"ismc", "diarc"} for r in rows)


def test_tune_kinematics_rejects_short_duration(tmp_path):
    p = run("tune_kinematics.py", "--duration", "50", cwd=tmp_path)
    assert p.returncode == 2 and "--duration" in p.stderr


@pytest.mark.slow
def test_custom_vehicle_smoke(tmp_path):
    p = run("custom_vehicle.py", "--duration", "110", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "ismc: total MAE" in p.stdout and "diarc: total MAE" in p.stdout
    files = {f.name for f in (tmp_path / "o").iterdir()}
    assert {"config.json", "metrics.json", "trajectory_3d.png", "timeseries.nc"} <= files
    assert not [f for f in files if f.endswith(".npz")]
    cfg = json.loads((tmp_path / "o" / "config.json").read_text())
    assert cfg["scenario"]["true_params"]["m11"] == 215.0 * 1.2
    # the saved config re-runs the custom vehicle exactly (issue: --config could not)
    p2 = subprocess.run([sys.executable, "-m", "auvctl.cli", "simulate", "--config",
                         str(tmp_path / "o" / "config.json"), "--json"],
                        capture_output=True, text=True, cwd=tmp_path)
    assert p2.returncode == 0, p2.stderr
    saved = json.loads((tmp_path / "o" / "metrics.json").read_text())
    rerun = json.loads(p2.stdout)
    assert [r["metrics"] for r in rerun["runs"]] == [r["metrics"] for r in saved["runs"]]


@pytest.mark.slow
def test_diarc_evidence_quick(tmp_path):
    p = run("diarc_evidence.py", "--quick", "--workers", "1", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rows = {line[:24].strip(): float(line[24:].split()[0]) for line in p.stdout.splitlines()
            if line.startswith(("ismc ", "diarc"))}
    assert set(rows) == {"ismc", "diarc (paper gains)", "diarc, adaptation off",
                         "diarc, converging LS", "diarc, rho_M = 1e5", "diarc, tau_f = 1 s",
                         "diarc, d_cmax x 10"}
    # the fixed-model law lags by metres without its adaptation (README, "Results")
    assert rows["diarc, adaptation off"] > 2 * rows["diarc (paper gains)"]
    assert "3. Same Monte Carlo with k2 = k3 = 3" in p.stdout


def test_larc_learning_smoke(tmp_path):
    p = run("larc_learning.py", "--iterations", "1", "--duration", "150", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    # by default under out/ of the current folder (gitignored), not beside the sources
    assert [q.name for q in tmp_path.iterdir()] == ["out"]
    doc = json.loads((tmp_path / "out" / "larc_learning" / "learning.json").read_text())
    assert set(doc["cases"]) == {"combined-d1", "combined-d2", "helical-d1", "helical-d2"}
    assert doc["config"]["gains"] == [0.4, 0.4, 0.3] and doc["base"] == "diarc"
    for case, row in doc["cases"].items():
        totals = [t["total_mae"] for t in row["trials"]]
        assert [t["iteration"] for t in row["trials"]] == [0, 1]
        assert totals[1] < 0.8 * totals[0], case               # one trial of Eq. 4 helps


@pytest.mark.slow
def test_larc_nonrepeating_smoke(tmp_path):
    p = run("larc_nonrepeating.py", "--iterations", "1", "--duration", "150", "--out",
            str(tmp_path / "n"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc = json.loads((tmp_path / "n" / "nonrepeating.json").read_text())
    assert set(doc) == {"helical-d1", "combined-d2", "own-path, d1", "own-path, own current"}
    rows = doc["helical-d1"]
    assert rows["repeating"][1] < rows["repeating"][0]      # learning helps when it repeats
    assert all(len(v) == 2 for v in rows.values())


@pytest.mark.slow
def test_ilc_convergence_analysis_quick(tmp_path):
    script = Path(__file__).resolve().parents[1] / "analysis" / "ilc_convergence.py"
    p = subprocess.run([sys.executable, str(script), "--quick", "--out", str(tmp_path / "a")],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    cert = json.loads((tmp_path / "a" / "certificate.json").read_text())["certificate"]
    assert cert["holds"] is True and 0 < cert["sup"] < 1


@pytest.mark.slow
def test_kinematics_map_quick_resumes(tmp_path):
    """The map's smoke grid: a row per point with both laws' totals and ratios; a second run
    finds them all in its journal and simulates nothing."""
    script = Path(__file__).resolve().parents[1] / "analysis" / "kinematics_map.py"
    cmd = [sys.executable, str(script), "--quick", "--workers", "1", "--out", str(tmp_path / "m")]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(x) for x in (tmp_path / "m" / "map.json").read_text().splitlines()]
    assert sorted((r["k23"], r["delta"]) for r in rows) == [(4, 1), (4, 5), (8, 1), (8, 5)]
    for r in rows:
        t = r["totals"]
        if not any(r["lost"].values()):
            assert r["mean_ratio"] == pytest.approx(t["helical-d1/diarc"] / t["helical-d1/ismc"])
    assert (tmp_path / "m" / "map.png").stat().st_size > 10_000
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert again.returncode == 0 and "for 0 new points" in again.stdout


def test_montecarlo_startup_quick(tmp_path):
    p = run("montecarlo_startup.py", "--quick", "--workers", "1", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rows = {}                     # controller, blend, median, p95, worst, errors, diverged
    for line in p.stdout.splitlines():
        parts = line.split()
        if len(parts) == 7 and parts[1] in ("on", "off") and parts[6].isdigit():
            rows[(parts[0], parts[1])] = int(parts[6])
    assert {c for c, _ in rows} == {"ISMC", "DIARC", "LARC-1", "LARC-2"}
    # with the start-up blend no sample diverges; without it DIARC does on this seed
    assert all(n == 0 for (c, blend), n in rows.items() if blend == "on")
    assert rows[("DIARC", "off")] >= 1


@pytest.mark.slow
def test_own_vehicle_smoke(tmp_path):
    p = run("own_vehicle.py", "--duration", "110", "--iterations", "1", "--out",
            str(tmp_path / "o"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "φ = -u*r" in p.stdout and "θ = Nur" in p.stdout      # the derived extra term
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert set(summary) == {"paper_with_yaw_lift", "remus100"}
    for name, row in summary.items():
        assert len(row["larc"]) == 2 and row["larc"][0] == row["diarc"]   # trial 0 is DIARC
        cfg = json.loads((tmp_path / "o" / name / "config.json").read_text())
        assert cfg["spec"]["model"].endswith(f"{name}.py")
        names = {f.name for f in (tmp_path / "o" / name).iterdir()}
        assert "timeseries.nc" in names and not [f for f in names if f.endswith(".npz")]

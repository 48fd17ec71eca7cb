"""The measured model error (auvctl.measured) and ilc-check/ilc-design --data.

The estimator is checked on trials made by a known linear map (so the answer is known
exactly), the CLI on bad folders (one line, exit 2), and the issue's counter-example end to
end: from the trials of a DIARC helical-d1 learning run, L = 1.9 is refused, the default
0.4/0.4/0.3 accepted, and 3 refused with or without data.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from auvctl import frequency as fr
from auvctl import measured
from auvctl.cli import main
from auvctl.errors import FieldError

T = np.arange(0, 1000.0, 0.25)
# one line per axis at distinct frequencies plus one line all axes share (coupled inputs)
LINES = ((0.094, 0.02), (0.15, 0.01), (0.283, 0.015))
C_MODEL = np.array([[0.9, 0.3, 0.0], [-0.2, 0.8, 0.1], [0.0, 0.05, 0.95]])


def _shift(scale: float) -> np.ndarray:
    u = np.zeros((T.size, 3))
    for a in range(3):
        w, amp = LINES[a]
        u[:, a] = amp * np.sin(w * T + a) + 0.01 * np.sin(0.2 * T)     # 0.2: shared line
    return scale * u


def _learning(C_true: np.ndarray, n: int = 3, nonfinite: bool = False):
    """Learning trials through a static map: e_j = C_true·U_j + d (d repeats)."""
    d = 0.05 * np.sin(0.05 * T)[:, None] * np.ones(3)
    inputs = [_shift(1 - 0.5 ** j) for j in range(n + 1)]      # U_0 = 0, learning converges
    trials = [SimpleNamespace(t=T, errors=inputs[j] @ C_true.T + d, iteration=j)
              for j in range(n)]
    if nonfinite:
        trials[1].errors[10, 1] = np.nan
    return SimpleNamespace(trials=trials, inputs=inputs[:n], feedforward=inputs[n],
                           base="diarc")


def _model(omega):
    return np.broadcast_to(C_MODEL, (len(omega), 3, 3)).astype(complex)


def test_exact_model_measures_no_error_even_with_coupling():
    me = measured.model_error(measured.record(_learning(C_MODEL), 3), _model, "helix")
    assert me.rho.max() < 1e-9 and me.rho_coupled < 1e-9
    # a per-axis ratio Δe_i/ΔU_i would be biased by the coupling at the shared line
    k = int(np.argmin(np.abs(me.omega - 0.2)))
    assert me.excited[0, k].all()
    assert np.allclose(me.C_data[0, k], np.diag(C_MODEL), atol=1e-9)


def test_relative_error_of_the_diagonal_is_measured():
    true = C_MODEL.copy()
    true[np.diag_indices(3)] *= np.array([1.2, 0.7, 1.1])
    me = measured.model_error(measured.record(_learning(true), 3), _model, "helix")
    assert np.allclose(me.rho, [0.2, 0.3, 0.1], rtol=1e-6)
    assert me.drift is not None and me.drift < 1e-9        # a static map does not change
    # contraction of the learned change 0.5 per trial, at the strongest line of each axis
    for row in me.contraction:
        assert row is not None
        assert all(abs(c["ratio"] - 0.5) < 1e-9 for c in row)
    assert me.frd().frdata.shape[:2] == (3, 3)


def test_data_bound_matches_numpy():
    """|Q|(|1 − L C_ii| + L ρ |C_ii|) and σ̄(Q(I − CL)) + |Q| σ̄(L) ρ_c σ̄(C), by hand."""
    om = np.geomspace(1e-3, 10, 40)
    rng = np.random.default_rng(3)
    C = (rng.normal(size=(om.size, 3, 3)) + 1j * rng.normal(size=(om.size, 3, 3))) * 0.3 \
        + np.eye(3)
    L, rho, rho_c = (0.4, 0.4, 0.3), np.array([0.1, 0.2, 0.3]), 0.25
    got = fr.data_bounds(fr.control_frd(C, om), fr.q_system(0.15, 2, 0.05), L, om, rho, rho_c)
    q = fr.q_gain(om, 0.15, 2, 0.05)
    d = np.diagonal(C, axis1=1, axis2=2)
    want_axis = q[:, None] * (np.abs(1 - np.array(L) * d) + np.array(L) * rho * np.abs(d))
    M = q[:, None, None] * (np.eye(3) - C @ np.diag(L))
    want_c = np.linalg.norm(M, 2, axis=(1, 2)) + q * max(L) * rho_c * np.linalg.norm(
        C, 2, axis=(1, 2))
    assert np.allclose(got[:, :3], want_axis, rtol=1e-9)
    assert np.allclose(got[:, 3], want_c, rtol=1e-9)


@pytest.mark.parametrize("make, why", [
    (lambda: measured.record(_learning(C_MODEL, n=1), 2), "2 are needed"),
    (lambda: measured.record(_learning(C_MODEL, nonfinite=True), 2), "non-finite"),
    (lambda: measured.record(_learning(C_MODEL), 1), "at least 2"),
])
def test_bad_records_are_refused(make, why):
    with pytest.raises(FieldError, match=why):
        make()


def test_trials_that_learned_nothing_measure_nothing():
    lrn = _learning(C_MODEL)
    lrn.inputs[1] = lrn.inputs[0]
    with pytest.raises(FieldError, match="nothing was learned"):
        measured.model_error(measured.record(lrn, 2), _model)


def test_trials_not_consecutive_are_refused():
    lrn = _learning(C_MODEL)
    lrn.trials[1].iteration = 5
    with pytest.raises(FieldError, match="consecutive"):
        measured.record(lrn, 2)


def _cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def diarc_run(tmp_path_factory):
    """A DIARC helical-d1 learning run with the serial law's default design, as saved."""
    out = tmp_path_factory.mktemp("larc") / "run"
    assert main(["simulate", "--controller", "larc", "--iterations", "2", "--out", str(out),
                 "--quiet"]) == 0
    return out


def test_bad_data_folders_exit_2_in_one_line(capsys, tmp_path, diarc_run):
    plain = tmp_path / "plain"
    assert main(["simulate", "--controller", "diarc", "--duration", "20", "--out", str(plain),
                 "--quiet"]) == 0
    capsys.readouterr()
    cases = [
        (["--data", tmp_path / "missing"], "is not a folder"),
        (["--data", tmp_path], "holds no config.json"),
        (["--data", plain], "holds no learning trials"),
        (["--data", diarc_run, "--data-trials", "1"], "--data-trials"),
        (["--data", diarc_run, "--data-trials", "7"], "3 learning trial(s)"),
        (["--data", diarc_run, "--trajectory", "combined"], "another loop"),
        (["--data", diarc_run, "--base", "ismc"], "another loop"),
    ]
    for extra, why in cases:
        code, out, err = _cli(capsys, "ilc-check", *extra)
        assert code == 2, (extra, err)
        assert err.count("\n") == 1 and "Traceback" not in err and why in err, (extra, err)
        assert "--data" in err


@pytest.mark.slow
def test_done_when_counter_example(capsys, diarc_run, tmp_path):
    """The issue's "Done when": with data, 1.9 exits 1 and 0.4/0.4/0.3 exits 0; 3 exits 1
    with or without data; the saved certificate carries the measured error."""
    code, out, _ = _cli(capsys, "ilc-check", "--ilc-gains", "1.9,1.9,1.9", "--data", diarc_run,
                        "--out", tmp_path / "c19")
    assert code == 1 and "measured" in out and "FAILS" in out
    for stem in ("bound", "nyquist", "sigma", "loops", "bode"):
        assert (tmp_path / "c19" / f"ilc_certificate_{stem}.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "c19" / "certificate.json").read_text())
    assert saved["model_error"]["base"] == "diarc" and saved["sup_data"] > 1 > saved[
        "sup_model"]
    assert _cli(capsys, "ilc-check", "--ilc-gains", "0.4,0.4,0.3", "--data", diarc_run)[0] == 0
    assert _cli(capsys, "ilc-check", "--ilc-gains", "3,3,3", "--data", diarc_run)[0] == 1
    assert _cli(capsys, "ilc-check", "--ilc-gains", "3,3,3", "--base", "diarc")[0] == 1
    # belief only, 1.9 passes: the counter-example that motivated the data term
    assert _cli(capsys, "ilc-check", "--ilc-gains", "1.9,1.9,1.9", "--base", "diarc")[0] == 0


@pytest.mark.slow
def test_design_with_data_prints_both_bounds(capsys, diarc_run):
    code, out, _ = _cli(capsys, "ilc-design", "--data", diarc_run)
    assert code == 0
    assert "bound without the model error" in out and "with the measured model error" in out
    assert "measured per-trial contraction" in out


def test_monotone_ratio_matches_iterating_the_recursion():
    rng = np.random.default_rng(7)
    nk, n = 25, 4
    q = rng.uniform(0, 1, nk)
    lc = rng.normal(1, 0.4, (n, nk, 3)) + 1j * rng.normal(0, 0.4, (n, nk, 3))
    W = rng.uniform(0, 1, (nk, 3))
    got, at = fr.monotone_ratio(q, lc, W, trials=6, floor=0.0)
    e0 = np.ones((n, nk, 3), dtype=complex)
    e, norms = e0, [np.sqrt((np.abs(e0) ** 2 * W).sum(axis=1))]
    for _ in range(6):               # e_{j+1} = Q(1 − LC) e_j + (1 − Q) e_0, iterated
        e = q[None, :, None] * (1 - lc) * e + (1 - q)[None, :, None] * e0
        norms.append(np.sqrt((np.abs(e) ** 2 * W).sum(axis=1)))
    ratios = np.array(norms[1:]) / np.array(norms[:-1])
    assert np.allclose(got, ratios.max(axis=0), rtol=1e-12)
    assert np.array_equal(at, ratios.argmax(axis=0) + 1)


def test_monotone_check_sees_the_overshoot_the_contraction_bound_misses():
    """Q = 0.5 at the line, L·C = 1.9: |Q(1 − LC)| = 0.45 contracts, yet e_1 = 0.05 d and
    e_2 = 0.4775 d — the error passes its fixed point and grows ×9.55."""
    r, j = fr.monotone_ratio(np.array([0.5]), np.full((1, 1, 3), 1.9 + 0j),
                             np.ones((1, 3)), trials=5, floor=0.0)
    assert np.allclose(r, 0.4775 / 0.05) and np.all(j == 2)


def test_grid_table_counts_verdicts_against_simulation(tmp_path):
    """analysis/certificate_grid.py's table: acceptances, rises and refusals counted per
    case and base from the rows (the simulations themselves are the script's job)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).parents[1] / "analysis" / "certificate_grid.py"
    spec = importlib.util.spec_from_file_location("certificate_grid", path)
    grid = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(grid)

    def row(L, conv, belief, data):
        return {"case": ["helical", "1"], "base": "diarc", "L": L, "cutoff_hz": 0.15,
                "converges": conv, "holds_belief": belief, "holds_data": data,
                "sup_belief": 0.9 if belief else 1.2, "sup_data": 0.9 if data else 1.3,
                "max_ratio": 0.8 if conv else 1.2}
    rows = [row("1", True, True, True), row("1.9", False, True, False),
            row("3", False, False, False), row("1.5", True, True, False)]
    line = grid.table(rows).splitlines()[2]
    assert line == ("| helical-d1 | diarc | 4 | 2 | 3 (1 rising) | 1 | 0 | 1 of 2 |")
    assert grid.detail(rows).count("\n") == 1 + len(rows)
    grid.figure(rows, tmp_path / "grid.png")
    assert (tmp_path / "grid.png").stat().st_size > 10_000
    assert len(grid.tasks(quick=False)) == 120


def test_python_control_figures_draw_the_certified_map():
    """The σ plot (control.singular_values_plot) peaks at the coupled row's sup, the Bode
    plot (control.bode_plot) at the per-axis rows' sup, for the worst candidate's map."""
    import matplotlib
    matplotlib.use("Agg")
    from auvctl import plots
    c = fr.certify(controllers=("ismc",), trims=("helix",), n_random=0)
    fig = plots.singular_values(c)
    top = max(float(np.max(ln.get_ydata())) for ln in fig.axes[0].get_lines()
              if ln.get_label().startswith("ismc"))
    coupled = c.entry("ismc", "helix", "coupled")["sup"]
    assert top == pytest.approx(coupled, rel=1e-9)
    fig = plots.loop_bode(c)
    mag = max(float(np.max(ln.get_ydata())) for ln in fig.axes[0].get_lines()
              if ln.get_label() in fr.AXES)
    worst_label = c.maps[("ismc", "helix")][0]
    per_axis = max(e["sup"] for e in c.entries if e["check"] == "contraction"
                   and e["axis"] != "coupled" and e["draw"] == worst_label)
    assert mag == pytest.approx(per_axis, rel=1e-9)
    fig = plots.loop_nyquist(c)
    assert len([ln for ln in fig.axes[0].get_lines() if ln.get_label() in fr.AXES]) == 3

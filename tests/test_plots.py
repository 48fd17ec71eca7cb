"""Figures from results: the right axes and lines, no pyplot side effects."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from auvctl import Scenario, learn, plots, simulate  # noqa: E402
from auvctl.params import lumped  # noqa: E402


@pytest.fixture(scope="module")
def case():
    scenario = Scenario.paper("helical", 1, "paper", duration=110.0, dt=0.05)
    kw = {"path": "vm"} if "path" in inspect.signature(simulate).parameters else {}
    results = [simulate(scenario, c, **kw) for c in ("ismc", "diarc")]
    return scenario, results


@pytest.fixture(autouse=True)
def _close_figures(monkeypatch):
    def no_show(*a, **k):
        raise AssertionError("plots must never call plt.show()")

    monkeypatch.setattr(plt, "show", no_show)
    yield
    plt.close("all")


def test_importing_plots_does_not_import_pyplot():
    code = "import sys, auvctl.plots; print('matplotlib.pyplot' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


def test_trajectory_3d(case):
    scenario, results = case
    fig = plots.trajectory_3d(results, scenario.trajectory)
    assert isinstance(fig, Figure)
    ax, tube, dist = fig.axes                         # 3-D view, error tube, tube radius
    assert len(ax.lines) == 1 + len(results)          # reference + one per controller
    # the tube: (y_e, z_e) in cm for t >= 100 s, one line per controller (+ the centre mark)
    r = results[1]
    mask = r.t >= 100.0 - 1e-9
    np.testing.assert_allclose(tube.lines[1].get_xdata(), 100 * r.errors[mask, 1])
    np.testing.assert_allclose(tube.lines[1].get_ydata(), 100 * r.errors[mask, 2])
    assert tube.yaxis_inverted()
    assert any(abs(ln.get_xdata()[0] - 100.0) < 1e-12 for ln in dist.lines)   # 100-s line
    # a reference array (as read back from a file) draws the same reference line
    ref = scenario.trajectory.position(results[0].t)
    fig2 = plots.trajectory_3d(results, ref)
    np.testing.assert_allclose(fig2.axes[0].lines[0].get_data_3d()[2][:-1],
                               ax.lines[0].get_data_3d()[2][:-1])
    with pytest.raises(ValueError, match="shape"):
        plots.trajectory_3d(results, ref[:-1])
    assert ax.zaxis_inverted()                        # z is down
    labels = [ln.get_label() for ln in ax.lines]
    assert labels == ["reference", "ISMC", "DIARC"]
    assert "helical" in fig.get_suptitle()
    assert ax.get_zlabel().startswith("z [m]")
    # reference drawn from the original trajectory
    x, y, z = ax.lines[0].get_data_3d()
    np.testing.assert_allclose(z[0], scenario.trajectory.position(0.0)[2])
    # a Scenario works in place of the trajectory
    assert isinstance(plots.trajectory_3d(results[0], scenario), Figure)


def test_position_errors(case):
    _, results = case
    fig = plots.position_errors(results)
    assert len(fig.axes) == 6                 # 3 metrics-window panels, then 3 start-up ones
    for ax in fig.axes[:3]:
        assert len(ax.lines) == 2
        for ln in ax.lines:
            assert np.min(ln.get_xdata()) >= 100.0 - 1e-9
    for ax in fig.axes[3:]:                   # start-up: from t = 0, the 100-s line marked
        assert min(np.min(ln.get_xdata()) for ln in ax.lines) == 0.0
        assert any(np.all(np.asarray(ln.get_xdata()) == 100.0) for ln in ax.lines)
    assert len(plots.position_errors(results, startup=False).axes) == 3
    assert fig.axes[0].get_ylabel().endswith("[m]")
    assert fig.axes[-1].get_xlabel() == "t [s]"
    assert "helical" in fig.get_suptitle()


def test_angle_errors_in_degrees(case):
    _, results = case
    fig = plots.angle_errors(results)
    assert len(fig.axes) == 4
    for ax in fig.axes[:2]:
        assert len(ax.lines) == 2
        assert "[deg]" in ax.get_ylabel()
        for ln in ax.lines:
            y = np.asarray(ln.get_ydata(), dtype=float)
            assert np.nanmax(np.abs(y)) <= 180.0
    # θ_e line equals the result's error in degrees (up to wrap breaks)
    y = np.asarray(fig.axes[0].lines[0].get_ydata(), dtype=float)
    r = results[0]
    mask = r.t >= 100.0 - 1e-9
    ref = np.degrees(r.errors[mask, 3])
    ok = np.isfinite(y)
    np.testing.assert_allclose(y[ok], ((ref + 180) % 360 - 180)[: len(y)][ok], atol=1e-9)


def test_control_inputs_with_limit_lines(case):
    scenario, results = case
    fig = plots.control_inputs(results[1], scenario.limits)
    assert len(fig.axes) == 3
    tm = scenario.limits.tau_max
    expected = ((0.0, tm[0]), (-tm[1], tm[1]), (-tm[2], tm[2]))
    for ax, bounds in zip(fig.axes, expected, strict=True):
        assert len(ax.lines) == 3                          # input + two limit lines
        limit_lines = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        assert sorted(ln.get_ydata()[0] for ln in limit_lines) == list(bounds)
    assert fig.axes[0].get_ylabel().endswith("[N]")
    assert fig.axes[1].get_ylabel().endswith("[N·m]")
    assert "DIARC" in fig.get_suptitle()
    # the limits default to the ones recorded with the result
    assert len(plots.control_inputs(results[0]).axes) == 3


def test_parameter_estimates(case):
    scenario, results = case
    fig = plots.parameter_estimates(results[1], scenario)
    assert len(fig.axes) == 14
    truth = [v for th in lumped(scenario.true_params) for v in th]
    lo, hi = scenario.belief.theta_bounds()
    lo, hi = np.concatenate(lo), np.concatenate(hi)
    for k, ax in enumerate(fig.axes):
        assert len(ax.lines) == 4                          # estimate, true, two bounds
        i, j = (0, k) if k < 5 else ((1, k - 5) if k < 10 else (2, k - 10))
        assert f"theta_{{{i + 1}{j + 1}}}" in ax.get_title()
        consts = sorted(ln.get_ydata()[0] for ln in ax.lines[1:])
        np.testing.assert_allclose(consts, sorted([truth[k], lo[k], hi[k]]))
        est = ax.lines[0].get_ydata()
        assert np.all(est >= lo[k] - 1e-6) and np.all(est <= hi[k] + 1e-6)
    assert "m_{33}-m_{11}" in fig.axes[5].get_title()
    assert "z_G W-z_B B" in fig.axes[8].get_title()
    # the recorded scenario works as the source of truth and bounds
    assert len(plots.parameter_estimates(results[1]).axes) == 14
    with pytest.raises(ValueError, match="parameter estimates"):
        plots.parameter_estimates(results[0], scenario)   # ISMC has no θ̂


def test_given_axes_and_figure_are_used(case):
    _, results = case
    fig, axes = plt.subplots(3, 1)
    assert plots.position_errors(results, ax=axes) is fig
    fig2 = plt.figure()
    assert plots.angle_errors(results, fig=fig2) is fig2 and len(fig2.axes) == 4
    with pytest.raises(ValueError, match="3 Axes"):
        plots.position_errors(results, ax=axes[:2])
    ax3 = plt.figure().add_subplot(projection="3d")
    assert plots.trajectory_3d(results, case[0].trajectory, ax=ax3) is ax3.figure
    with pytest.raises(ValueError, match="3-D"):
        plots.trajectory_3d(results, case[0].trajectory, ax=axes[0])


def test_long_series_are_decimated(case):
    _, results = case
    fig = plots.control_inputs(results[0], max_points=100)
    n = len(results[0].t)
    assert len(fig.axes[0].lines[0].get_xdata()) == len(range(0, n, int(np.ceil(n / 100))))
    assert len(fig.axes[0].lines[0].get_xdata()) <= 100


def test_standard_figures(case):
    scenario, results = case
    figs = plots.standard_figures(results, scenario)
    assert set(figs) == {"trajectory_3d", "position_errors", "angle_errors",
                         "control_inputs", "parameter_estimates_diarc"}
    assert [ln.get_label() for ln in figs["control_inputs"].axes[0].lines[:2]] == [
        "ISMC", "DIARC"]
    assert all(isinstance(f, Figure) for f in figs.values())


def test_bad_arguments(case):
    scenario, results = case
    with pytest.raises(ValueError, match="empty"):
        plots.position_errors([])
    with pytest.raises(ValueError, match="SimResult"):
        plots.angle_errors([1, 2])
    with pytest.raises(ValueError, match="reference"):
        plots.control_inputs(results, scenario.limits, reference="LARC-7")
    with pytest.raises(ValueError, match="zoom"):
        plots.control_inputs(results, zoom=-1.0)
    with pytest.raises(ValueError, match="6"):
        plots.control_inputs(results, ax=plt.subplots(2, 1)[1])


def test_paper_figures_numbering_and_columns(case):
    scenario, results = case
    assert plots.paper_figure_numbers("helical-d2") == {
        "trajectory_3d": 15, "position_errors": 16, "angle_errors": 17, "control_inputs": 18}
    assert plots.paper_figure_numbers("combined-d1")["trajectory_3d"] == 3
    import dataclasses
    larc = [dataclasses.replace(results[1], controller="larc", iteration=k) for k in (0, 1, 2)]
    runs = results + larc
    shown, pair = plots.paper_runs(runs, "helical-d2")           # Table 4: LARC-1 and LARC-2
    assert [(r.controller, r.iteration) for r in shown] == [
        ("ismc", 0), ("diarc", 0), ("larc", 1), ("larc", 2)]
    assert [(r.controller, r.iteration) for r in pair] == [("larc", 1), ("larc", 2)]
    shown, pair = plots.paper_runs(runs, "helical-d1")           # Table 3: LARC = LARC-1
    assert [(r.controller, r.iteration) for r in shown][-1] == ("larc", 1)
    assert [r.controller for r in pair] == ["larc", "diarc"]
    figs = plots.paper_figures(runs, scenario, case="helical-d1", learning=larc)
    assert set(figs) == {"fig11_trajectory_3d", "fig12_position_errors", "fig13_angle_errors",
                         "fig14_control_inputs", "learning_curve"}
    ci = figs["fig14_control_inputs"]                 # every shown run overlaid, + differences
    assert len(ci.axes) == 6
    assert [ln.get_label() for ln in ci.axes[0].lines[:3]] == ["ISMC", "DIARC", "LARC-1"]
    assert "minus DIARC" in ci.axes[3].get_title()
    colours = {ln.get_label(): ln.get_color() for ln in figs["fig12_position_errors"].axes[0].lines}
    assert len(set(colours.values())) == len(colours)           # every column its own colour


def test_learning_curve_from_trials(case):
    _, results = case
    import dataclasses
    trials = [dataclasses.replace(results[1], controller="larc", iteration=k) for k in (0, 1)]
    fig = plots.learning_curve(trials, reference={"ISMC": 1.0}, paper={1: 0.5})
    (ax,) = fig.axes
    np.testing.assert_allclose(ax.lines[0].get_ydata(),
                               [r.metrics.total_mae for r in trials])
    labels = [ln.get_label() for ln in ax.lines]
    assert "ISMC (total)" in labels and "paper, total" in labels


# ------------------------------------------------------------------ issue 17: figures


@pytest.fixture(scope="module")
def learned(case):
    scenario, _ = case
    return learn(scenario, iterations=2, name="larc", path="vm")


def test_control_inputs_overlay_inset_and_differences(case, learned):
    scenario, results = case
    runs = results + learned.trials[1:]                     # ISMC, DIARC, LARC-1, LARC-2
    labels = ["ISMC", "DIARC", "LARC-1", "LARC-2"]
    fig = plots.control_inputs(runs, scenario.limits)
    assert len(fig.axes) == 6                                # 3 channels, 3 difference panels
    tm = scenario.limits.tau_max
    limits = ((0.0, tm[0]), (-tm[1], tm[1]), (-tm[2], tm[2]))
    units = ("[N]", "[N·m]", "[N·m]")
    for j, ax in enumerate(fig.axes[:3]):
        data = ax.lines[:len(runs)]                          # one line per controller
        assert [ln.get_label() for ln in data] == labels
        for ln, r in zip(data, runs, strict=True):
            np.testing.assert_array_equal(ln.get_ydata(), r.tau[:, j])
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        assert sorted(ln.get_ydata()[0] for ln in dashed) == list(limits[j])
        assert ax.get_ylabel().endswith(units[j])
        (inset,) = ax.child_axes                             # the start-up zoom
        assert inset.get_xlim() == (0.0, plots.STARTUP_ZOOM)
        inset_data = [ln for ln in inset.lines if ln.get_linestyle() == "-"]
        assert len(inset_data) == len(runs)
        assert max(np.max(ln.get_xdata()) for ln in inset_data) <= plots.STARTUP_ZOOM
        assert len([ln for ln in inset.lines if ln.get_linestyle() == "--"]) == 2
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == labels + ["input limits (Assumption 2)"]
    # differences: each run minus the learning base DIARC (the default reference)
    ref = runs[1].tau
    for j, ax in enumerate(fig.axes[3:]):
        diffs = [ln for ln in ax.lines if ln.get_label().endswith("− DIARC")]
        assert [ln.get_label() for ln in diffs] == [f"{lab} − DIARC" for lab in labels
                                                    if lab != "DIARC"]
        for ln, r in zip(diffs, [runs[0], runs[2], runs[3]], strict=True):
            np.testing.assert_allclose(ln.get_ydata(), r.tau[:, j] - ref[:, j], atol=0)
        assert ax.get_ylabel() == rf"$\Delta\tau_{j + 1}$ {units[j]}"
    assert np.max(np.abs(fig.axes[3].lines[1].get_ydata())) > 0   # LARC-1 ≠ DIARC
    # another reference by label; the function the panels draw from
    t, d, name = plots.input_differences(runs, reference="ismc")
    assert name == "ISMC" and list(d) == labels[1:]
    np.testing.assert_array_equal(d["LARC-2"], runs[3].tau - runs[0].tau)
    fig2 = plots.control_inputs(runs, reference=0, zoom=None)
    assert not fig2.axes[0].child_axes
    assert "minus ISMC" in fig2.axes[3].get_title()


def _synthetic_certificate(gains, scenario):
    """The package's certificate (auvctl.frequency.certificate) of two beliefs of a
    first-order diagonal closed loop C_ii = 1/(1 + jω/a_i): cheap, and exactly what a real
    certificate holds."""
    from auvctl import frequency
    w = frequency.default_grid(scenario.dt, n=120)
    a = np.array([[0.5, 0.8, 0.3], [0.7, 1.1, 0.4]])              # (draw, axis), rad/s
    C = np.zeros((2, w.size, 3, 3), dtype=complex)
    for i in range(3):
        C[:, :, i, i] = 1.0 / (1.0 + 1j * w[None, :] / a[:, None, i])
    C[:, :, 0, 1] = 0.05 / (1.0 + 1j * w[None, :])               # a little coupling
    resp = {("diarc", trim): {"omega": w, "labels": ["scenario", "corner"], "C": C * k}
            for trim, k in (("straight", 1.0), ("helix", 0.9))}
    return frequency.certificate(resp, gains, 0.15, 2, scenario)


@pytest.mark.parametrize("gains", [(0.4, 0.4, 0.3), (2.5, 0.4, 0.3)])
def test_certificate_figures_plot_what_is_bounded(case, gains):
    from auvctl import frequency
    scenario, _ = case
    cert = _synthetic_certificate(gains, scenario)
    assert cert.holds == (gains[0] < 1)                      # 2.5 overshoots: it fails
    np.testing.assert_allclose(plots.q_weight(cert),          # Q's weighting, as certified
                               frequency.q_gain(cert.omega, 0.15, 2, scenario.dt), rtol=1e-12)
    fig = cert.plot("ilc_certificate_bound")
    tops = []
    for ax, trim in zip(fig.axes, ("straight", "helix"), strict=True):
        curves = ax.lines[:4]                                 # along, cross, vertical, coupled
        top = max(float(np.max(ln.get_ydata())) for ln in curves)
        sup = max(e["sup"] for e in cert.entries if e["trim"] == trim)
        assert top == pytest.approx(sup, rel=1e-12)
        q_line = ax.lines[4]
        assert q_line.get_label().startswith("|Q|")
        np.testing.assert_allclose(q_line.get_ydata(), plots.q_weight(cert))
        bound = [ln for ln in ax.lines if ln.get_label().startswith("bound 1")]
        assert len(bound) == 1 and bound[0].get_ydata()[0] == 1.0
        omega0 = [ln for ln in ax.lines if ln.get_label().startswith("ω0 = 0.3 rad/s")]
        cutoff = [ln for ln in ax.lines if ln.get_label().startswith("Q cutoff")]
        assert omega0[0].get_xdata()[0] == 0.3
        assert cutoff[0].get_xdata()[0] == pytest.approx(2 * np.pi * 0.15)
        assert ax.get_ylabel().endswith("[-]") and ax.get_xlabel() == "ω [rad/s]"
        tops.append(top)
    assert max(tops) == pytest.approx(cert.sup, rel=1e-12)
    assert (max(tops) < 1.0) == cert.holds
    # Nyquist with Q's weighting: |1 − z| is the per-axis bound, inside the disc when it holds
    nfig = cert.plot("ilc_certificate_nyquist")
    (ax,) = nfig.axes
    curves = [ln for ln in ax.lines if ln.get_label().endswith("every belief")
              or (ln.get_label().startswith("_") and ln.get_linestyle() == "-"
                  and ln.get_color() != "r")]
    assert len(curves) == 3 * 2                               # 3 axes × 2 beliefs
    radius = max(float(np.max(np.abs(1 - (np.asarray(ln.get_xdata())
                                          + 1j * np.asarray(ln.get_ydata())))))
                 for ln in curves)
    per_axis = max(e["sup"] for e in cert.entries
                   if e["trim"] == "helix" and e["axis"] != "coupled")
    assert radius == pytest.approx(per_axis, rel=1e-12)
    assert (radius < 1.0) == cert.holds
    raw = plots.nyquist_disc(cert, weighted=False)            # the old view: L·C without Q
    assert "without Q" in raw.axes[0].get_title()


_UNIT = re.compile(r"\[[^\]]+\]")
_COUNTS = ("iteration", "trial")                               # counts carry no unit


def _labels(fig):
    for ax in fig.axes:
        for a in (ax, *ax.child_axes):
            for lab in (a.get_xlabel(), a.get_ylabel(),
                        a.get_zlabel() if hasattr(a, "get_zlabel") else ""):
                if lab:
                    yield lab


def test_every_axis_label_has_a_bracketed_unit(case, learned):
    scenario, results = case
    cert = _synthetic_certificate((0.4, 0.4, 0.3), scenario)
    figs = [*plots.standard_figures(results + learned.trials[1:], scenario).values(),
            learned.plot("learning_curve"), learned.plot("learned_signals"),
            cert.plot("ilc_certificate_bound"), cert.plot("ilc_certificate_nyquist")]
    seen = 0
    for fig in figs:
        for lab in _labels(fig):
            seen += 1
            assert _UNIT.search(lab) or lab.startswith(_COUNTS), lab
            assert not re.search(r"\((m|s|°|deg|rad/s|N|N·m)\)", lab), lab
    assert seen > 30
    signals = learned.plot("learned_signals")
    names = [a.get_ylabel() for a in signals.axes]
    for name, word, sym in zip(names, ("along", "cross", "vertical"), "she", strict=True):
        assert f"U_{{{word}}}" in name and f"${sym}$ [m]" in name and f"({word}" in name


def test_plot_kinds_are_the_figure_file_stems(case, learned):
    from auvctl import files
    scenario, results = case
    stems = plots.standard_figures(results, scenario)
    sim_kinds = {s.rsplit("_", 1)[0] if s.startswith("parameter_estimates") else s
                 for s in stems}
    assert sim_kinds == set(plots.PLOT_KINDS["SimResult"])
    for kind in sim_kinds:
        assert isinstance(results[1].plot(kind), Figure)
    assert {"learning_curve", "learned_signals"} <= set(plots.PLOT_KINDS["ILCResult"])
    fig = learned.plot("learned_signals")
    assert len(fig.axes) == 3 and len(fig.axes[0].lines) == len(learned.inputs) + 1
    ci = learned.plot("control_inputs")                      # every trial, minus LARC-0
    assert [ln.get_label() for ln in ci.axes[0].lines[:3]] == ["LARC-0", "LARC-1", "LARC-2"]
    assert "minus LARC-0" in ci.axes[3].get_title()
    cert = _synthetic_certificate((0.4, 0.4, 0.3), scenario)
    assert set(files.certificate_figures(cert)) == set(plots.PLOT_KINDS["Certificate"])
    for kind in plots.PLOT_KINDS["Certificate"]:
        assert isinstance(cert.plot(kind), Figure)
    # the kinds of 0.3 still draw the same figure, with a warning naming the new kind
    with pytest.warns(DeprecationWarning, match=r'use ILCResult\.plot\("learned_signals"\)'):
        old = learned.plot("signals")
    assert [a.get_ylabel() for a in old.axes] == [a.get_ylabel() for a in fig.axes]
    with pytest.warns(DeprecationWarning, match="ilc_certificate_nyquist"):
        cert.plot("nyquist")
    with pytest.raises(ValueError, match="learned_signals"):
        learned.plot("signal")
    with pytest.raises(ValueError, match="kind"):
        results[0].plot("learned_signals")

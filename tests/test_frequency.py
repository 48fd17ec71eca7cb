"""Frequency-domain design and certificate of the serial ILC (auvctl.frequency)."""

import warnings

import control
import numpy as np
import pytest
from scipy import signal

from auvctl import Scenario, simulate
from auvctl import frequency as fq

warnings.simplefilter("ignore", FutureWarning)


@pytest.fixture(scope="module")
def small_cert():
    return fq.certify(controllers=("ismc",), trims=("straight", "helix"), n_random=0)


def test_q_gain_matches_sosfiltfilt_on_a_sine():
    dt, fc, order = 0.01, 0.15, 2
    t = np.arange(0, 600, dt)
    for w in (0.3, 0.9, 2.0):
        x = np.sin(w * t)
        y = signal.sosfiltfilt(fq.q_sos(fc, order, dt), x)
        m = (t > 100) & (t < 500)
        gain = np.abs(fq.phasor(t[m], y[m, None], w, t0=t[m][0])[0])
        gain /= np.abs(fq.phasor(t[m], x[m, None], w, t0=t[m][0])[0])
        assert gain == pytest.approx(fq.q_gain(w, fc, order, dt)[0], abs=2e-3)


def test_linearization_matches_small_signal_simulation():
    sc = Scenario.paper("helical", disturbance=None)
    lin = fq.linearize("helix", "ismc", sc, operating="trim")
    trim = fq.trim_scenario("helix", sc, duration=900.0)
    t = np.arange(trim.n_steps) * trim.dt
    w0, amp = fq.OMEGA_DIST, 0.05
    u = fq.shift_signal(t, 1, [w0 / (2 * np.pi)], [amp], [0.0])
    u[t < 150] = 0.0
    base = simulate(trim, "ismc")
    exc = simulate(trim, "ismc", ilc=u)
    y = exc.errors[:, :3] - base.errors[:, :3]
    meas = fq.phasor(t, y, w0, t0=250.0) / fq.phasor(t, u[:, :3], w0, t0=250.0)[1]
    pred = lin.response([w0])[0][:, 1]
    assert np.abs(meas - pred).max() < 0.02
    assert abs(pred[1]) == pytest.approx(abs(meas[1]), rel=0.02)
    assert np.angle(pred[1]) == pytest.approx(np.angle(meas[1]), abs=0.02)


def test_python_control_objects():
    lin = fq.linearize("straight", "ismc")
    sys = lin.ss()
    assert isinstance(sys, control.StateSpace)
    assert sys.dt == pytest.approx(0.01)
    assert (sys.ninputs, sys.noutputs) == (9, 3)
    assert np.all(np.abs(lin.poles()) <= 1 + 1e-9)
    w = np.array([0.1, 0.3, 1.0])
    frd = lin.frd(w)
    assert isinstance(frd, control.FrequencyResponseData)
    # the 9-input state space at e^{jω dt} agrees with response()'s G0 block
    G = np.asarray(sys(np.exp(1j * 0.3 * sys.dt)))
    H = lin.response([0.3])[0]
    G1 = G[:, 3:6]
    assert np.allclose(G[:, 0:3] + 0.3j * G1 + (0.3j) ** 2 * G[:, 6:9], H, atol=1e-9)


def test_certificate_fields_and_order(small_cert):
    c = small_cert
    d = c.to_dict()
    for key in ("gains", "cutoff_hz", "order", "holds", "sup", "margin", "entries", "draws"):
        assert key in d
    assert c.holds and c.margin == pytest.approx(1 - c.sup)
    assert len(c.entries) == 2 * 4
    e = c.entry("ismc", "helix", "cross")
    assert 0 < e["sup"] < 1 and e["omega_peak"] > 0 and e["draw"] in c.draws
    # the coupled bound is never below the per-axis ones
    for trim in ("straight", "helix"):
        coupled = c.entry("ismc", trim, "coupled")["sup"]
        assert all(coupled >= c.entry("ismc", trim, a)["sup"] - 1e-9 for a in fq.AXES)
    assert "HOLDS" in c.format()
    # 9 beliefs: the scenario's, the exact model, the 8 class corners
    assert len(c.draws) == 10


def test_certificate_can_fail():
    kw = dict(controllers=("ismc",), trims=("straight", "helix"), n_random=0)
    low, high = fq.certify(cutoff_hz=0.15, order=2, **kw), fq.certify(cutoff_hz=2.0, order=4,
                                                                       **kw)
    assert low.holds and not high.holds and high.sup > low.sup
    big = fq.certify(gains=(2.5, 2.5, 2.5), **kw)
    assert not big.holds
    assert "DOES NOT HOLD" in big.format()


def test_uncertainty_set_corners():
    from auvctl import AUVParams
    true = AUVParams.nominal()
    draws = fq.uncertainty_set(true, n_random=2, seed=3)
    assert len(draws) == 1 + 8 + 2
    vals = {d.label: d.belief.params for d in draws}
    assert vals["inertia+ rotational+ hydro+"].m11 == pytest.approx(0.9 * true.m11)
    assert vals["inertia- rotational+ hydro-"].Nr == pytest.approx(1.3 * true.Nr)
    for d in draws:        # the truth is inside every belief's bounds
        assert np.all(np.asarray(d.belief.lo) <= true.to_vector())
        assert np.all(true.to_vector() <= np.asarray(d.belief.hi))


def test_predicted_vs_measured_contraction_ismc():
    m = fq.measured_contraction(controller="ismc", iterations=3)
    for pr, me in zip(m["predicted"], m["measured"], strict=True):
        for a in range(3):
            assert fq.agreement(pr[a], me[a]), (a, pr, me)
    pc = fq.predicted_contraction(controller="ismc")
    assert set(pc["per_axis"]) == set(fq.AXES)
    assert all(0.5 < v < 0.8 for v in pc["per_axis"].values())


def test_plots_return_figures(small_cert):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvctl import plots as pf
    for fig in (pf.convergence_bound(small_cert), pf.nyquist_disc(small_cert)):
        assert isinstance(fig, plt.Figure)
        plt.close(fig)


# --- named python-control signals and short reprs (issue 17, item 8) ---------------------

def test_python_control_signals_are_named():
    lin = fq.linearize("straight", "ismc")
    sys_ = lin.ss()
    assert sys_.input_labels == ["U_along", "U_cross", "U_vertical",
                                 "U_dot_along", "U_dot_cross", "U_dot_vertical",
                                 "U_ddot_along", "U_ddot_cross", "U_ddot_vertical"]
    assert sys_.output_labels == ["x_e_along", "y_e_cross", "z_e_vertical"]
    # the names select the blocks response() combines: U_cross -> y_e_cross is G_0[1, 1]
    w = 0.3
    G = np.asarray(sys_(np.exp(1j * w * sys_.dt)))
    H = lin.response([w])[0]
    cols = [sys_.input_labels.index(f"U{d}_cross") for d in ("", "_dot", "_ddot")]
    row = sys_.output_labels.index("y_e_cross")
    assert H[1, 1] == pytest.approx(G[row, cols[0]] + 1j * w * G[row, cols[1]]
                                    + (1j * w) ** 2 * G[row, cols[2]], abs=1e-9)
    frd = lin.frd(np.array([0.1, w]))
    assert frd.input_labels == ["U_along", "U_cross", "U_vertical"]
    assert frd.output_labels == ["x_e_along", "y_e_cross", "z_e_vertical"]
    text = repr(lin)
    assert len(text) <= 300 and "ismc" in text and "straight" in text
    assert f"A {lin.A.shape[0]}x{lin.A.shape[1]}" in text and "B" in text


def test_certificate_repr_is_short_and_says_the_verdict(small_cert):
    text = repr(small_cert)
    worst = max(small_cert.entries, key=lambda e: e["sup"])
    assert len(text) <= 300 and "\n" not in text
    assert text.startswith("Certificate(holds: sup ") and f"{small_cert.sup:.4f}" in text
    assert f"{worst['trim']}/{worst['axis']}" in text and small_cert.scenario in text

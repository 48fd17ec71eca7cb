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
    lin = fq.linearize("helix", "ismc", sc, operating="trim")        # plant = the belief
    trim = fq.trim_scenario("helix", fq.model_scenario(sc), duration=900.0)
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
    # per trim: 4 contraction rows (3 axes + coupled) and 3 monotone rows (per axis)
    assert len(c.entries) == 2 * (4 + 3)
    for trim in ("straight", "helix"):
        for a in fq.AXES:
            m = c.entry("ismc", trim, a, "monotone")
            assert 0 < m["sup"] < 1 and 1 <= m["trial"] <= c.horizon
    e = c.entry("ismc", "helix", "cross")
    assert 0 < e["sup"] < 1 and e["omega_peak"] > 0 and e["draw"] in c.draws
    # the coupled bound is never below the per-axis ones
    for trim in ("straight", "helix"):
        coupled = c.entry("ismc", trim, "coupled")["sup"]
        assert all(coupled >= c.entry("ismc", trim, a)["sup"] - 1e-9 for a in fq.AXES)
    assert "HOLDS" in c.format()
    # 9 candidate plants: the belief itself ("exact") and the 8 class corners around it
    assert len(c.draws) == 9 and c.draws[0] == "exact"


def test_certificate_can_fail():
    kw = dict(controllers=("ismc",), trims=("straight", "helix"), n_random=0)
    low, high = fq.certify(cutoff_hz=0.15, order=2, **kw), fq.certify(cutoff_hz=2.0, order=4,
                                                                       **kw)
    assert low.holds and not high.holds and high.sup > low.sup
    big = fq.certify(gains=(2.5, 2.5, 2.5), **kw)
    assert not big.holds
    assert "DOES NOT HOLD" in big.format()


def test_uncertainty_set_is_centred_on_the_belief():
    from auvctl import AUVParams
    true = AUVParams.nominal()
    belief = Scenario.paper("helical").belief                 # belief = true·(1 − δ_max)
    draws = fq.uncertainty_set(belief, n_random=2, seed=3)
    assert len(draws) == 1 + 8 + 2
    plants = {d.label: d.plant for d in draws}
    assert plants["exact"] == belief.params
    # plant = belief/(1 − δ): the (+, +, +) corner is the paper's plant behind its belief
    np.testing.assert_allclose(plants["inertia+ rotational+ hydro+"].to_vector(),
                               true.to_vector(), rtol=1e-14)
    assert plants["inertia- rotational+ hydro-"].m11 == pytest.approx(belief.params.m11 / 1.1)
    assert plants["inertia- rotational+ hydro-"].Nr == pytest.approx(belief.params.Nr / 1.3)
    for d in draws:        # every candidate plant is inside the belief's declared bounds
        assert np.all(np.asarray(belief.lo) <= d.plant.to_vector())
        assert np.all(d.plant.to_vector() <= np.asarray(belief.hi))
    assert fq.uncertainty_set(belief.params, 2, 3) == draws   # the params alone suffice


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


# --- python-control does the computation (issue 19, item 2) -------------------------------

def _numpy_C(lin, omega):
    """Independent evaluation: one complex Schur form A = Z T Zᴴ and a triangular solve per
    frequency, X_k = (zI − A)⁻¹B_k, C = Cm(X_0 + jω X_1 + (jω)² X_2); also the normwise
    scale Σ ω^k ‖X_k‖ and κ(zI − A) a backward-stable solve's error is relative to."""
    from scipy import linalg
    T, Z = linalg.schur(lin.A, output="complex")
    ZB = Z.conj().T @ lin.B
    n = lin.A.shape[0]
    out, scale, kappa = [], [], []
    for w in omega:
        z, s = np.exp(1j * w * lin.dt), 1j * w
        X = Z @ linalg.solve_triangular(z * np.eye(n) - T, ZB)
        out.append(sum(s ** k * X[:3, 3 * k:3 * k + 3] for k in range(3)))
        scale.append(sum(abs(s) ** k * np.linalg.norm(X[:, 3 * k:3 * k + 3], 2)
                         for k in range(3)))
        kappa.append(np.linalg.cond(z * np.eye(n) - lin.A))
    return np.array(out), np.array(scale), np.array(kappa)


@pytest.mark.parametrize("controller", ["ismc", "diarc"])
def test_C_by_python_control_matches_an_independent_numpy_evaluation(controller):
    lin = fq.linearize("straight", controller)
    omega = fq.default_grid(lin.dt, n=100)               # 1e-3 rad/s (z ≈ 1) to Nyquist
    frd = lin.frd(omega)
    assert isinstance(frd, control.FrequencyResponseData)
    with fq._one_blas_thread():          # 113-state SVDs: multithreaded BLAS thrashes here
        H, scale, kappa = _numpy_C(lin, omega)
    err = np.abs(np.transpose(frd.frdata, (2, 0, 1)) - H).max(axis=(1, 2)) / scale
    # 1e-9 relative; where zI − A is near-singular (A has unit eigenvalues: near z = 1)
    # the allowance grows with its condition number
    tol = np.maximum(1e-9, 10 * kappa * np.finfo(float).eps)
    assert np.all(err <= tol), (err / tol).max()
    assert kappa[0] > 1e7                                 # the grid does reach z ≈ 1
    # response() is the FRD's data, in the caller's order
    np.testing.assert_array_equal(lin.response(omega[::-1])[::-1],
                                  np.transpose(frd.frdata, (2, 0, 1)))


def test_derivative_stack_is_the_shift_with_its_derivatives():
    w = np.array([0.1, 2.0])
    S = fq.derivative_stack(w)
    assert isinstance(S, control.FrequencyResponseData) and (S.noutputs, S.ninputs) == (9, 3)
    assert S.output_labels == list(fq.INPUT_NAMES) and S.input_labels == list(fq.SHIFT_NAMES)
    np.testing.assert_array_equal(S.frdata[4, 1], 1j * w)             # U_dot_cross
    np.testing.assert_array_equal(S.frdata[8, 2], (1j * w) ** 2)      # U_ddot_vertical
    assert S.frdata[3, 0, 0] == 0.1j and S.frdata[3, 1, 0] == 0


@pytest.mark.parametrize("order", [1, 2, 4])
def test_q_system_is_the_filter_times_its_adjoint(order):
    dt, fc = 0.01, 0.15
    w = fq.default_grid(dt)
    factors = fq.q_system(fc, order, dt)
    assert all(isinstance(f, control.TransferFunction) and f.dt == dt for f in factors)
    q0, adj = factors[0], factors[1]
    assert np.all(np.abs(q0.poles()) < 1) and np.all(np.abs(adj.poles()) > 1)   # mirrored
    p0 = q0.poles()[np.abs(q0.poles()) > 1e-12]          # a first-order section has z = 0
    np.testing.assert_allclose(np.sort_complex(1 / adj.poles()), np.sort_complex(p0),
                               rtol=1e-12)
    q = fq.q_frd(fc, order, dt, w).frdata[0, 0]
    assert np.abs(q.imag).max() < 1e-11                                 # zero phase
    np.testing.assert_allclose(q.real, fq.q_gain(w, fc, order, dt), rtol=0, atol=1e-11)


def test_bounds_are_the_error_recursion_Q_times_I_minus_C_L():
    """σ̄(Q(I − C L)), not I − L C: with a dynamic L the two differ."""
    rng = np.random.default_rng(1)
    w = np.array([0.05, 0.3, 1.0, 3.0])
    C = rng.normal(size=(2, w.size, 3, 3)) + 1j * rng.normal(size=(2, w.size, 3, 3))
    L = 0.3 * (rng.normal(size=(w.size, 3, 3)) + 1j * rng.normal(size=(w.size, 3, 3)))
    Q = fq.q_system(0.15, 2, 0.01)
    q = fq.q_gain(w, 0.15, 2, 0.01)[:, None, None]
    b = fq.bounds(C, Q, L, w)
    M = q * (np.eye(3) - C @ L)
    np.testing.assert_allclose(b[..., :3], np.abs(np.diagonal(M, axis1=-2, axis2=-1)),
                               rtol=1e-10)
    np.testing.assert_allclose(b[..., 3], np.linalg.svd(M, compute_uv=False)[..., 0],
                               rtol=1e-10)
    wrong = np.linalg.svd(q * (np.eye(3) - L @ C), compute_uv=False)[..., 0]
    assert np.abs(b[..., 3] - wrong).max() > 1e-2
    # FRDs in, the same numbers out; static gains are diag L
    frds = [control.frd(np.transpose(c, (1, 2, 0)), w) for c in C]
    np.testing.assert_array_equal(fq.bounds(frds, Q, L, w), b)
    g = (0.4, 0.5, 0.3)
    np.testing.assert_allclose(fq.bounds(C, Q, g, w),
                               fq.bounds(C, Q, np.broadcast_to(np.diag(g), L.shape), w),
                               rtol=1e-14)


def test_certificate_is_computed_on_python_control_objects(small_cert):
    resp = fq.responses(controllers=("ismc",), trims=("straight", "helix"), n_random=0)
    r = resp[("ismc", "straight")]
    assert all(isinstance(f, control.FrequencyResponseData) for f in r["frd"])
    b = fq.bound_response(r["frd"][0], fq.q_system(0.15, 2, 0.01), fq.l_system(
        small_cert.gains), r["omega"])
    e = small_cert.entry("ismc", "straight", "coupled")
    assert e["sup"] >= b[:, 3].max() - 1e-15
    assert isinstance(fq.l_system((0.4, 0.4, 0.3)), control.StateSpace)


def test_workers_give_the_same_certificate_for_a_model_file():
    """Linearisations in forked processes: the same numbers as in this one, also for a
    vehicle from a model file (whose functions pickle cannot carry to a worker)."""
    from pathlib import Path

    from auvctl.spec import RunSpec
    model = Path(__file__).resolve().parents[1] / "examples" / "models" / "remus100.py"
    sc = RunSpec(model=str(model)).build().scenario
    kw = dict(controllers=("ismc",), trims=("straight", "helix"), n_random=0)
    fq._RESP_CACHE.clear()
    two = fq.certify(sc, workers=2, **kw)
    fq._RESP_CACHE.clear()
    one = fq.certify(sc, workers=1, **kw)
    assert [e["sup"] for e in two.entries] == [e["sup"] for e in one.entries]
    assert all(np.array_equal(two.curves[k], one.curves[k]) for k in one.curves)

"""Dynamics laws: DIARC's fixed-model reduction, P4 of Eq. 26, ISMC's gain rule, adaptation."""

import casadi as ca
import numpy as np
import pytest

from auvctl import DIARC, ISMC, DIARCGains, ISMCGains, Scenario, simulate
from auvctl.controllers.base import LawContext, robust_bound
from auvctl.controllers.diarc import BLOCKS
from auvctl.errors import FieldError
from auvctl.params import AUVParams, lumped, make_belief

RNG = np.random.default_rng(3)
BELIEF = make_belief(AUVParams.nominal(), "paper")
LO, HI = BELIEF.theta_bounds()
TH_B = [np.array(t, float) for t in lumped(BELIEF.params)]


def numeric_context(rng):
    state = np.r_[rng.normal(0, 5, 3), rng.normal(0, 0.2, 2), 1.5 + rng.normal(0, 0.2),
                  rng.normal(0, 0.1, 4)]
    phi = tuple(ca.DM(rng.normal(0, 1, n)) for n in (5, 5, 4))
    return LawContext(t=ca.DM(10.0), state=ca.DM(state), e=ca.DM(rng.normal(0, 0.3, 3)),
                      nu_d=ca.DM(rng.normal(0, 1, 3)), nu_d_dot=ca.DM(rng.normal(0, 1, 3)),
                      phi=phi, theta_belief=tuple(ca.DM(t) for t in TH_B),
                      theta_lo=tuple(ca.DM(x) for x in LO), theta_hi=tuple(ca.DM(x) for x in HI),
                      dt=0.01)


def test_diarc_without_adaptation_is_the_fixed_model_law():
    g = DIARCGains(adapt=False)
    law = DIARC(g)
    c0 = ca.DM(law.initial_state(BELIEF))
    for _ in range(20):
        ctx = numeric_context(RNG)
        tau = np.array(law.control(ctx, c0)).ravel()
        e = np.array(ctx.e).ravel()
        for i in range(3):
            phi = np.array(ctx.phi[i]).ravel()
            h = np.abs(phi) @ np.abs(HI[i] - LO[i]) + g.D_max[i] + g.dc_max[i]
            expect = -g.k[i] * e[i] - phi @ TH_B[i] - h ** 2 * e[i] / (4 * g.eps[i])
            assert tau[i] == pytest.approx(expect, rel=1e-12, abs=1e-9)
        c1 = np.array(law.update(ctx, c0, ca.DM([100.0, 1.0, -1.0]))).ravel()
        assert np.array_equal(c1[:14], np.array(c0).ravel()[:14])       # θ̂ frozen
        a, b = BLOCKS["d_hat"]
        assert np.all(c1[a:b] == 0.0)                                    # d̂ stays 0


def test_property_p4_holds_for_sampled_errors():
    """e(U_s2 − φᵀθ̃ − d̂ + D) ≤ ε (Eq. 26) for θ̂, θ in Ω_θ, |D| ≤ D_max, |d̂| ≤ d_max."""
    g = DIARCGains()
    for _ in range(2000):
        i = RNG.integers(3)
        n = len(LO[i])
        phi = RNG.normal(0, RNG.choice([0.1, 1, 10]), n)
        theta = RNG.uniform(LO[i], HI[i])
        theta_hat = RNG.uniform(LO[i], HI[i])
        D = RNG.uniform(-g.D_max[i], g.D_max[i])
        d_hat = RNG.uniform(-g.dc_max[i], g.dc_max[i])
        e = RNG.normal(0, RNG.choice([0.01, 1, 100]))
        h = float(robust_bound(ca.DM(phi), ca.DM(LO[i]), ca.DM(HI[i]), g.D_max[i], g.dc_max[i]))
        u_s2 = -h ** 2 * e / (4 * g.eps[i])
        lhs = e * (u_s2 - phi @ (theta_hat - theta) - d_hat + D)
        assert lhs <= g.eps[i] * (1 + 1e-12)
        assert e * u_s2 <= 0                                              # P5


def test_ismc_gain_rule_and_boundary_layer():
    d = DIARCGains()
    g = ISMCGains.from_diarc(d)
    assert g.k == d.k and g.eps == d.eps and g.D_max == d.D_max and g.dc_max == d.dc_max
    law = ISMC(g)
    ctx = numeric_context(RNG)
    c = ca.DM.zeros(7)          # not started: S = e + 0 − e = 0 → only the model terms act
    tau = np.array(law.control(ctx, c)).ravel()
    e = np.array(ctx.e).ravel()
    for i in range(3):
        phi = np.array(ctx.phi[i]).ravel()
        inertia = TH_B[i][-1]
        assert tau[i] == pytest.approx(-phi @ TH_B[i] - inertia * g.lam * e[i], rel=1e-12)
    # started, small S inside the layer: switching term = −h² S / (4ε)
    c = ca.DM(np.r_[np.zeros(3), np.array(ctx.e).ravel() - 1e-4, 1.0])
    tau = np.array(law.control(ctx, c)).ravel()
    for i in range(3):
        phi = np.array(ctx.phi[i]).ravel()
        h = np.abs(phi) @ np.abs(HI[i] - LO[i]) + g.D_max[i] + g.dc_max[i]
        S = 1e-4
        expect = (-phi @ TH_B[i] - TH_B[i][-1] * g.lam * e[i] - g.k[i] * S
                  - h ** 2 * S / (4 * g.eps[i]))
        assert tau[i] == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize("make,owner,field,value,why", [
    (lambda: DIARCGains(k=(2.0, -1.0, 3.0)), "DIARCGains", "k", (2.0, -1.0, 3.0), "each > 0"),
    (lambda: DIARCGains(tau_f=float("nan")), "DIARCGains", "tau_f", None, "> 0"),
    (lambda: ISMCGains(lam=0.0), "ISMCGains", "lam", 0.0, "> 0"),
    (lambda: DIARCGains(eps=(1.0, 2.0)), "DIARCGains", "eps", (1.0, 2.0),
     "must be 3 finite numbers (surge, pitch, yaw)"),
    (lambda: DIARCGains(nu_norm=(10.0, 0.0, 10.0)), "DIARCGains", "nu_norm", (10.0, 0.0, 10.0),
     "each > 0"),
    (lambda: DIARCGains(D_max=(1.0, -1.0, 0.0)), "DIARCGains", "D_max", (1.0, -1.0, 0.0),
     "each >= 0"),
    (lambda: ISMCGains(k=5.0), "ISMCGains", "k", 5.0, "3 finite numbers"),
    (lambda: DIARCGains(adapt=1), "DIARCGains", "adapt", 1, "True or False"),
])
def test_gain_validation_names_the_field(make, owner, field, value, why):
    with pytest.raises(FieldError) as err:
        make()
    e = err.value
    assert (e.owner, e.field) == (owner, field)
    assert value is None or e.value == value
    assert why in e.why and f"{owner}.{field}: " in str(e)


def test_gains_accept_zero_where_allowed_and_arrays():
    g = DIARCGains(dc_max=(0.0, 0.0, 0.0), alpha=(0, 0, 0), k=np.array([2.0, 90.0, 12.5]))
    assert g.k == (2.0, 90.0, 12.5) and all(type(v) is float for v in g.k)
    assert g.alpha == (0.0, 0.0, 0.0)
    assert ISMCGains(D_max=(0, 0, 0)).D_max == (0.0, 0.0, 0.0)


def test_gains_record_names_nu_norm():
    g = DIARCGains(nu_norm=(1.0, 2.0, 3.0))
    rec = DIARC(g).to_dict()["gains"]
    assert rec["nu_norm"] == (1.0, 2.0, 3.0) and "nu" not in rec


def test_estimates_move_toward_truth_without_disturbance():
    """Helical dive, no disturbance: the surge drag estimates approach the truth."""
    sc = Scenario.paper("helical", disturbance=None, duration=150.0)
    r = simulate(sc, "diarc")
    true = np.concatenate([np.array(t, float) for t in lumped(sc.true_params)])
    hat = np.hstack([r.internals[f"theta_hat{i}"] for i in (1, 2, 3)])
    err0 = np.abs(hat[0] - true) / true
    err1 = np.abs(hat[-1] - true) / true
    assert err1[2] < 0.2 * err0[2] and err1[3] < 0.2 * err0[3]       # Xu, Xu|u|
    assert np.sum(err1) < 0.8 * np.sum(err0)
    lo = np.concatenate(LO)
    hi = np.concatenate(HI)
    assert np.all(hat >= lo - 1e-9) and np.all(hat <= hi + 1e-9)        # P1 along the run

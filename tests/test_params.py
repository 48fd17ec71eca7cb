"""Vehicle parameters, lumped parameters (Eq. 21), the controller's belief and its bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auvctl.params import (
    FIELDS,
    HYDRO,
    AUVParams,
    Deviation,
    ParamSymbols,
    lumped,
    make_belief,
)

# docs/paper.md, "The nominal vehicle": Pettersen & Egeland 1999 as used by later papers.
NOMINAL = dict(m11=215.0, m22=265.0, m33=265.0, m55=80.0, m66=80.0,
               Xu=70.0, Xuu=100.0, Yv=100.0, Yvv=200.0, Zw=100.0, Zww=200.0,
               Mq=50.0, Mqq=100.0, Nr=50.0, Nrr=100.0, restoring=36.26)

# Paper, Section 4: 10 % on m11, m22, m33; 30 % on m55, m66 and the hydrodynamic coefficients.
PAPER_DELTA = {**{f: 0.10 for f in ("m11", "m22", "m33")},
               **{f: 0.30 for f in ("m55", "m66") + HYDRO}, "restoring": 0.0}


def _expected_lumped(p: dict):
    """Eq. 21 written out from the paper."""
    th1 = [p["m22"], p["m33"], p["Xu"], p["Xuu"], p["m11"]]
    th2 = [p["m33"] - p["m11"], p["Mq"], p["Mqq"], p["restoring"], p["m55"]]
    th3 = [p["m22"] - p["m11"], p["Nr"], p["Nrr"], p["m66"]]
    return th1, th2, th3


positive = st.floats(min_value=1e-2, max_value=1e4, allow_nan=False, allow_infinity=False)
params_strategy = st.fixed_dictionaries({f: positive for f in FIELDS})


# --------------------------------------------------------------------------- nominal values
def test_nominal_values():
    p = AUVParams.nominal()
    for name, value in NOMINAL.items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-12), name
    assert p.restoring == pytest.approx(0.02 * 1813.0, rel=1e-12)
    assert set(FIELDS) == set(NOMINAL)
    np.testing.assert_array_equal(p.to_vector(), [NOMINAL[f] for f in FIELDS])


def test_vector_round_trip():
    p = AUVParams.nominal()
    assert AUVParams.from_vector(p.to_vector()) == p
    with pytest.raises(ValueError):
        AUVParams.from_vector(np.ones(len(FIELDS) - 1))


def test_scaled():
    p = AUVParams.nominal().scaled({"m11": 2.0, "Nr": 0.5})
    assert p.m11 == 430.0 and p.Nr == 25.0 and p.m22 == 265.0
    with pytest.raises(ValueError, match="m77"):
        AUVParams.nominal().scaled({"m77": 1.0})


# --------------------------------------------------------------------------- lumped (Eq. 21)
def test_lumped_nominal():
    th1, th2, th3 = lumped(AUVParams.nominal())
    assert th2[0] == pytest.approx(265.0 - 215.0)   # θ21 = m33 − m11
    assert th3[0] == pytest.approx(265.0 - 215.0)   # θ31 = m22 − m11
    assert th2[3] == pytest.approx(36.26)           # θ24 = zG·W − zB·B
    assert (th1[4], th2[4], th3[3]) == (215.0, 80.0, 80.0)   # Θ = [θ15, θ25, θ34]
    exp = _expected_lumped(NOMINAL)
    for got, want in zip((th1, th2, th3), exp, strict=True):
        np.testing.assert_allclose(np.asarray(got, float), want, rtol=1e-14)
    assert (len(th1), len(th2), len(th3)) == (5, 5, 4)


@given(params_strategy)
def test_lumped_random(values):
    p = AUVParams(**values)
    for src in (p, ParamSymbols(p.to_vector())):
        got = lumped(src)
        for g, want in zip(got, _expected_lumped(values), strict=True):
            np.testing.assert_allclose(np.asarray(g, float), want, rtol=1e-13, atol=1e-12)


# --------------------------------------------------------------------------- beliefs
def test_belief_paper_mode():
    true = AUVParams.nominal()
    b = make_belief(true, "paper")
    for f in FIELDS:
        assert getattr(b.params, f) == pytest.approx(getattr(true, f) * (1 - PAPER_DELTA[f]),
                                                     rel=1e-13), f
    # the controller underestimates inertia and damping; restoring is not deviated
    assert b.params.m11 < true.m11 and b.params.Nrr < true.Nrr
    assert b.params.restoring == true.restoring


def test_belief_none_mode():
    true = AUVParams.nominal()
    b = make_belief(true, "none")
    assert b.params == true


def _random_deltas(true: AUVParams, belief: AUVParams) -> dict:
    return {f: 1 - getattr(belief, f) / getattr(true, f) for f in FIELDS}


def test_belief_random_mode_reproducible_and_bounded():
    true = AUVParams.nominal()
    a = make_belief(true, "random", seed=7)
    b = make_belief(true, "random", seed=7)
    c = make_belief(true, "random", seed=8)
    assert a.params == b.params and a.lo == b.lo and a.hi == b.hi
    assert a.params != c.params
    da, dc = _random_deltas(true, a.params), _random_deltas(true, c.params)
    assert any(abs(da[f] - dc[f]) > 1e-6 for f in FIELDS)
    dev = Deviation()
    for d in (da, dc):
        for f in FIELDS:
            assert abs(d[f]) <= dev.max_for(f) + 1e-12, f
        assert d["restoring"] == 0.0
        # independent draws: not one δ for all fields
        assert len({round(d[f], 12) for f in FIELDS if f != "restoring"}) > 5


def test_belief_random_needs_seed_and_valid_mode():
    with pytest.raises(ValueError, match="seed"):
        make_belief(AUVParams.nominal(), "random")
    with pytest.raises(ValueError, match="mode"):
        make_belief(AUVParams.nominal(), "worst")


def _assert_contains(belief, true: AUVParams, rel=1e-12):
    """lumped(true) inside theta_bounds, up to ``rel`` (relative) for rounding.

    At |δ| = δ_max the truth lies exactly on a face (belief/(1 − δ_max) = true); in floating
    point the computed bound can fall one ulp short of it, hence the tolerance.
    """
    mins, maxs = belief.theta_bounds()
    for lo, hi, th in zip(mins, maxs, lumped(true), strict=True):
        th = np.asarray(th, float)
        tol = rel * np.maximum(np.abs(th), 1.0)
        assert np.all(lo <= hi)
        assert np.all(lo - tol <= th), (lo, th)
        assert np.all(th <= hi + tol), (hi, th)


def test_bounds_contain_truth_paper_and_random_modes():
    true = AUVParams.nominal()
    _assert_contains(make_belief(true, "paper"), true)
    _assert_contains(make_belief(true, "none"), true)
    for seed in range(20):
        _assert_contains(make_belief(true, "random", seed=seed), true)


unit = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)


@given(params_strategy, st.lists(unit, min_size=len(FIELDS), max_size=len(FIELDS)),
       st.floats(min_value=0.0, max_value=0.5), st.floats(min_value=0.0, max_value=0.6))
def test_bounds_contain_truth_for_any_deviation(values, fractions, dmax_in, dmax_rot):
    """belief = true × (1 − δ) with |δ| ≤ δ_max ⇒ lumped(true) ∈ theta_bounds (docs/paper.md)."""
    true = AUVParams(**values)
    dev = Deviation(inertia=dmax_in, rotational=dmax_rot)
    belief_values = {}
    for f, frac in zip(FIELDS, fractions, strict=True):
        delta = frac * dev.max_for(f)
        belief_values[f] = values[f] * (1 - delta)
    belief_params = AUVParams(**belief_values)
    # bounds centred on a given belief: make_belief with δ = 0 treats its input as the belief
    b = make_belief(belief_params, "none", deviation=dev)
    assert b.params == belief_params
    _assert_contains(b, true)


def test_theta21_range_is_interval_arithmetic():
    """θ21 = m33 − m11 spans [lo(m33) − hi(m11), hi(m33) − lo(m11)]."""
    b = make_belief(AUVParams.nominal(), "paper")
    lo = dict(zip(FIELDS, b.lo, strict=True))
    hi = dict(zip(FIELDS, b.hi, strict=True))
    mins, maxs = b.theta_bounds()
    assert mins[1][0] == pytest.approx(lo["m33"] - hi["m11"])
    assert maxs[1][0] == pytest.approx(hi["m33"] - lo["m11"])
    assert mins[2][0] == pytest.approx(lo["m22"] - hi["m11"])
    # primitive bounds are belief/(1 + δmax) … belief/(1 − δmax)
    bp = b.params
    assert lo["m11"] == pytest.approx(bp.m11 / 1.1) and hi["m11"] == pytest.approx(bp.m11 / 0.9)
    assert lo["Xu"] == pytest.approx(bp.Xu / 1.3) and hi["Xu"] == pytest.approx(bp.Xu / 0.7)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("field", ["m11", "m22", "m33", "m55", "m66"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_nonpositive_inertia_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        AUVParams(**{**NOMINAL, field: value})


@pytest.mark.parametrize("field", ["m11", "Xu", "Nrr", "restoring"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        AUVParams(**{**NOMINAL, field: value})


def test_non_finite_vector_rejected():
    vec = AUVParams.nominal().to_vector()
    vec[FIELDS.index("Zww")] = math.nan
    with pytest.raises(ValueError, match="Zww"):
        AUVParams.from_vector(vec)


def test_negative_drag_rejected_and_deviation_validated():
    with pytest.raises(ValueError, match="Yv"):
        AUVParams(**{**NOMINAL, "Yv": -1.0})
    with pytest.raises(ValueError, match="inertia"):
        Deviation(inertia=1.0)
    with pytest.raises(ValueError, match="rotational"):
        Deviation(rotational=math.nan)

"""The ILC certificate reads only what a user has (issue 19): the belief and the declared
disturbance model, never the true plant or the phases drawn for the true world."""

import warnings

import numpy as np
import pytest

from auvctl import Scenario
from auvctl import frequency as fq
from auvctl.learning import design, surrogate

warnings.simplefilter("ignore", FutureWarning)

KW = {"controllers": ("ismc",), "trims": ("straight",), "n_random": 1}
DESIGN_KW = {"base": "ismc", "trims": ("straight",), "n_random": 1, "gains": (0.5,),
             "cutoffs_hz": (0.1,), "orders": (2,)}


def _other_world(sc: Scenario) -> Scenario:
    """The same belief and disturbance model; another true plant and other phases."""
    true = sc.true_params.scaled({f: 1.2 for f in sc.vehicle.names})
    return sc.replace(true_params=true, disturbance=sc.disturbance.with_phase((0.7, -1.3)))


def _fresh(func, *args, **kw):
    # recompute from scratch: a shared cache entry would make the canary pass trivially
    fq._RESP_CACHE.clear()
    surrogate._LINS.clear()
    return func(*args, **kw)


@pytest.fixture(scope="module")
def worlds():
    sc = Scenario.paper("helical", disturbance=1)
    other = _other_world(sc)
    assert other.belief == sc.belief and other.true_params != sc.true_params
    assert other.disturbance.phase != sc.disturbance.phase
    return sc, other


def _same_certificate(a, b) -> None:
    assert a.draws == b.draws and np.array_equal(a.omega, b.omega)
    assert [e["draw"] for e in a.entries] == [e["draw"] for e in b.entries]
    for key in ("sup", "omega_peak", "at_omega0"):       # monotone rows: no ω (NaN)
        assert np.array_equal([e[key] for e in a.entries], [e[key] for e in b.entries],
                              equal_nan=True), key
    assert [e.get("trial") for e in a.entries] == [e.get("trial") for e in b.entries]
    assert {e.get("check") for e in a.entries} == {"contraction", "monotone"}
    assert a.curves.keys() == b.curves.keys()
    for k in a.curves:
        assert np.array_equal(a.curves[k], b.curves[k]) and np.array_equal(a.lc[k], b.lc[k])


def test_certificate_is_bit_identical_when_only_the_truth_changes(worlds):
    sc, other = worlds
    a, b = _fresh(fq.certify, sc, **KW), _fresh(fq.certify, other, **KW)
    _same_certificate(a, b)
    assert a.holds and 0.5 < a.sup < 1


def test_design_is_bit_identical_when_only_the_truth_changes(worlds):
    sc, other = worlds
    a, b = _fresh(design, sc, **DESIGN_KW), _fresh(design, other, **DESIGN_KW)
    _same_certificate(a.certificate, b.certificate)
    assert a.predicted == b.predicted and a.asymptotic == b.asymptotic
    assert [c["sup"] for c in a.candidates] == [c["sup"] for c in b.candidates]


def test_the_model_scenario_drops_the_truth(worlds):
    sc, other = worlds
    m, n = fq.model_scenario(sc), fq.model_scenario(other)
    assert m.true_params == sc.belief.params and m.belief == sc.belief
    assert n.disturbance.phase == (0.0, 0.0) and n.disturbance.func is sc.disturbance.func
    assert m.to_dict() == n.to_dict()                     # what the certificate caches on
    plant = fq.uncertainty_set(sc.belief)[3].plant
    assert fq.model_scenario(sc, plant).true_params == plant


def test_linearization_uses_the_given_plant_not_the_true_one(worlds):
    sc, other = worlds
    lin = fq.linearize("straight", "ismc", sc)
    assert np.array_equal(lin.A, fq.linearize("straight", "ismc", other).A)
    # and the plant argument is what moves it
    moved = fq.linearize("straight", "ismc", sc, plant=sc.true_params)
    assert not np.allclose(moved.A, lin.A)

"""Tunable: gains as inputs of the compiled loop, the same numbers as baked-in gains."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import auvctl
from auvctl import simulator
from auvctl.controllers import DIARC, ISMC, Tunable
from auvctl.errors import FieldError

SC = auvctl.Scenario.paper("helical", disturbance=1, duration=60.0)


def _baked(tl: Tunable):
    return type(tl.law)(tl.law.gains)


@pytest.mark.parametrize("law, names", [(DIARC(), ("k", "eps")), (ISMC(), ("k", "eps", "lam"))])
def test_same_numbers_as_baked_gains_on_one_loop(law, names):
    tl = Tunable(law, names)
    other = tl.with_values(tl.values() * np.linspace(0.7, 1.3, tl.n_inputs))
    for t in (tl, other):
        a, b = auvctl.simulate(SC, t), auvctl.simulate(SC, _baked(t))
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.tau, b.tau)
        assert a.info["controller"]["gains"] == b.info["controller"]["gains"]
    assert simulator.loop_for(SC, tl) is simulator.loop_for(SC, other)   # one compiled loop
    assert not np.array_equal(auvctl.simulate(SC, other).tau, auvctl.simulate(SC, tl).tau)


def test_values_round_trip_and_structure():
    tl = Tunable(ISMC(), ("lam", "k"))
    assert tl.n_inputs == 4 and tl.values().tolist() == [0.1, 2.0, 90.0, 12.5]
    t2 = tl.with_values([0.2, 1.0, 2.0, 3.0])
    assert t2.law.gains.lam == 0.2 and t2.law.gains.k == (1.0, 2.0, 3.0)
    assert t2.structure() == tl.structure() and t2.to_dict() != tl.to_dict()
    assert t2.structure()["gains"]["k"] == "input" and t2.to_dict()["tunable"] == ["lam", "k"]
    assert dataclasses.replace(t2.law.gains) == t2.law.gains


def test_world_grows_only_for_a_tunable_law():
    n = len(simulator.world_vector(SC))
    assert len(simulator.world_vector(SC, DIARC())) == n
    assert len(simulator.world_vector(SC, Tunable(DIARC(), ("k",)))) == n + 3


@pytest.mark.parametrize("names, why", [(("adapt",), "allowed"), (("nope",), "allowed"),
                                        ((), "allowed")])
def test_bad_names(names, why):
    with pytest.raises(FieldError) as exc:
        Tunable(DIARC(), names)
    assert exc.value.field == "names" and why in exc.value.why


def test_bad_values_and_nesting():
    tl = Tunable(DIARC(), ("k",))
    with pytest.raises(FieldError):
        tl.with_values([1.0, 2.0])
    with pytest.raises(FieldError):
        tl.with_values([1.0, -2.0, 3.0])          # the gains class still validates
    with pytest.raises(FieldError):
        Tunable(tl, ("k",))

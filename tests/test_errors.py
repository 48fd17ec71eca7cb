"""The one convention for bad input: the shared checkers of auvctl.errors, and the FieldError
that the core objects raise naming their field."""

import math
import pickle

import numpy as np
import pytest

from auvctl import AUVParams, KinematicsGains, Scenario
from auvctl.errors import (
    FieldError,
    check_bool,
    check_choice,
    check_int,
    check_number,
    check_sequence,
)
from auvctl.reference import Trajectory, helical
from auvctl.vehicle import ModelError

NOT_NUMBERS = [True, False, np.True_, "1.0", None, [1.0], 1 + 2j]
NOT_FINITE = [math.nan, math.inf, -math.inf, np.float64("nan"), 10 ** 400]


def _refused(call, value, field="f", owner="Owner"):
    with pytest.raises(FieldError) as err:
        call(value)
    e = err.value
    assert isinstance(e, ValueError)
    assert e.field == field and e.owner == owner
    assert e.value is value or (isinstance(value, float) and math.isnan(value)
                                and math.isnan(e.value))
    assert str(e).startswith(f"{owner}.{field}: {value!r}: ")
    return e


# ------------------------------------------------------------------------- FieldError
def test_field_error_message_and_attributes():
    e = FieldError("dt", 0.5, "allowed: 0 < dt <= 0.1 s", "Scenario")
    assert str(e) == "Scenario.dt: 0.5: allowed: 0 < dt <= 0.1 s"
    assert (e.field, e.value, e.why, e.owner) == ("dt", 0.5, "allowed: 0 < dt <= 0.1 s",
                                                  "Scenario")
    assert str(FieldError("dt", 0.5, "too big")) == "dt: 0.5: too big"


@pytest.mark.parametrize("exc", [FieldError("dt", 0.5, "too big", "Scenario"),
                                 FieldError("x", [1, 2], "bad"),
                                 ModelError("model.py", "cannot be imported")])
def test_field_error_pickles(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc)
    assert (back.field, back.value, back.why, back.owner) == (exc.field, exc.value, exc.why,
                                                              exc.owner)


# ------------------------------------------------------------------------- check_number
@pytest.mark.parametrize("value", NOT_NUMBERS + NOT_FINITE)
def test_check_number_rejects_non_numbers_and_non_finite(value):
    e = _refused(lambda v: check_number(v, "f", "Owner"), value)
    assert e.why.startswith("must be a finite number")


def test_check_number_says_not_a_bool():
    assert _refused(lambda v: check_number(v, "f", "Owner"), True).why.endswith(", not a bool")


@pytest.mark.parametrize("kw,bad,good,why", [
    ({"positive": True}, [0, 0.0, -1e-300, -5], [1e-300, 3, 2.5], "must be a finite number > 0"),
    ({"nonnegative": True}, [-1e-300, -1], [0, 0.0, 7], "must be a finite number >= 0"),
    ({"minimum": 2}, [1.999, -3], [2, 2.0, 9], "must be a finite number >= 2"),
    ({"maximum": 0.1}, [0.1000001, 1], [0.1, -4], "must be a finite number <= 0.1"),
    ({"below": 1}, [1, 1.0, 2], [0.999, -1], "must be a finite number < 1"),
    ({"minimum": 0, "below": 1}, [-0.1, 1.0], [0, 0.5], "must be a finite number in [0, 1)"),
    ({"positive": True, "maximum": 0.1}, [0, 0.2], [0.1, 0.01],
     "must be a finite number in (0, 0.1]"),
])
def test_check_number_bounds(kw, bad, good, why):
    for v in bad:
        assert _refused(lambda x: check_number(x, "f", "Owner", **kw), v).why == why
    for v in good:
        out = check_number(v, "f", "Owner", **kw)
        assert type(out) is float and out == v


def test_check_number_accepts_numpy_numbers_and_says_the_note():
    assert check_number(np.float32(0.5), "f") == 0.5
    assert check_number(np.int64(3), "f", positive=True) == 3.0
    e = _refused(lambda v: check_number(v, "T", "startup", positive=True, note="s"), -1.0,
                 field="T", owner="startup")
    assert e.why == "must be a finite number > 0 (s)"


def test_check_number_refuses_conflicting_bounds():
    with pytest.raises(TypeError):
        check_number(1.0, "f", positive=True, minimum=0)
    with pytest.raises(TypeError):
        check_number(1.0, "f", maximum=2, below=3)


# ------------------------------------------------------------------------- check_int
@pytest.mark.parametrize("value", [True, False, np.True_, 2.0, np.float64(2.0), "2", None,
                                   math.nan, math.inf])
def test_check_int_rejects_bools_floats_and_strings(value):
    assert _refused(lambda v: check_int(v, "f", "Owner"), value).why.startswith(
        "must be an integer")


def test_check_int_range_and_numpy_integers():
    e = _refused(lambda v: check_int(v, "f", "Owner", minimum=1), 0)
    assert e.why == "must be an integer >= 1"
    assert check_int(np.int32(4), "f", minimum=1) == 4
    assert type(check_int(np.int64(4), "f")) is int
    assert check_int(-7, "f") == -7


# ------------------------------------------------------------------------- check_choice
def test_check_choice():
    assert check_choice("paper", "mode", ("paper", "none"), "Owner") == "paper"
    assert check_choice(2, "number", (1, 2)) == 2
    assert check_choice(np.int64(1), "number", (1, 2)) == 1
    for bad in ("worst", None, 3, [1], math.nan):
        e = _refused(lambda v: check_choice(v, "f", ("paper", "none", 1), "Owner"), bad)
        assert e.why == "allowed: paper, none, 1"
    # True == 1, but a bool is a choice only where a bool is allowed
    _refused(lambda v: check_choice(v, "f", (1, 2), "Owner"), True)
    assert check_choice(True, "f", (True, False)) is True


# ------------------------------------------------------------------------- check_bool
def test_check_bool():
    assert check_bool(True, "adapt") is True
    assert check_bool(np.False_, "adapt") is False
    for bad in (1, 0, "true", None, math.nan, 1.0):
        assert _refused(lambda v: check_bool(v, "f", "Owner"), bad).why == (
            "must be True or False")


# ------------------------------------------------------------------------- check_sequence
@pytest.mark.parametrize("value", [(1.0, True, 2.0), (1.0, math.nan, 2.0), (1.0, math.inf, 2.0),
                                   (1.0, "2", 3.0), "abc", 1.0, None, {1.0, 2.0, 3.0},
                                   (1.0, 2.0), (1.0, 2.0, 3.0, 4.0), np.zeros(2)])
def test_check_sequence_rejects(value):
    e = _refused(lambda v: check_sequence(v, "f", 3, "Owner"), value)
    assert e.why.startswith("must be 3 finite numbers")


def test_check_sequence_bounds_and_what():
    e = _refused(lambda v: check_sequence(v, "k", 3, "Owner", positive=True,
                                          what="finite numbers (surge, pitch, yaw)"),
                 (1.0, 0.0, 2.0), field="k")
    assert e.why == "must be 3 finite numbers (surge, pitch, yaw), each > 0 (entry 1 is 0.0)"
    e = _refused(lambda v: check_sequence(v, "k", 3, "Owner", nonnegative=True), (1, -1, 0),
                 field="k")
    assert "each >= 0" in e.why
    assert check_sequence((0, 0.0, 0), "k", 3, nonnegative=True) == (0.0, 0.0, 0.0)


def test_check_sequence_accepts_lists_tuples_and_arrays():
    for good in ([1, 2.5, 3], (1, 2.5, 3), np.array([1.0, 2.5, 3.0]), np.array([[1], [2.5], [3]]),
                 (np.float32(1.0), np.int64(2) + 0.5, np.array(3.0))):
        out = check_sequence(good, "f", 3)
        assert out == (1.0, 2.5, 3.0) and all(type(v) is float for v in out)
    assert check_sequence((), "phase", None) == ()
    assert check_sequence([0.1, 0.2, 0.3, 0.4], "phase", None) == (0.1, 0.2, 0.3, 0.4)


# ------------------------------------------------------------------------- the core objects
NOMINAL = AUVParams.nominal().to_dict()


@pytest.mark.parametrize("changes,field", [
    ({"m11": 0.0}, "m11"), ({"m55": -1.0}, "m55"), ({"Xu": math.nan}, "Xu"),
    ({"Yv": -1.0}, "Yv"), ({"restoring": True}, "restoring"), ({"Nr": "25"}, "Nr"),
    ({"m77": 1.0}, "m77"),
])
def test_auvparams_names_the_field(changes, field):
    with pytest.raises(FieldError) as err:
        AUVParams(**{**NOMINAL, **changes})
    assert (err.value.owner, err.value.field) == ("AUVParams", field)


def test_auvparams_missing_field_and_vector():
    values = dict(NOMINAL)
    del values["m22"]
    with pytest.raises(FieldError) as err:
        AUVParams(**values)
    assert err.value.field == "m22" and "lacks m22" in err.value.why
    with pytest.raises(FieldError) as err:
        AUVParams.from_vector(np.ones(3))
    assert err.value.field == "vec" and "(got shape (3,))" in err.value.why
    with pytest.raises(FieldError) as err:
        AUVParams.nominal().scaled({"m77": 2.0})
    assert err.value.field == "m77"


@pytest.mark.parametrize("changes,field", [
    ({"k1": 0.0}, "k1"), ({"k2": -1}, "k2"), ({"k3": math.inf}, "k3"),
    ({"delta_y": math.nan}, "delta_y"), ({"delta_z": True}, "delta_z"), ({"k1": "4"}, "k1"),
])
def test_kinematics_gains_name_the_field(changes, field):
    _refused(lambda v: KinematicsGains(**{field: v}), changes[field], field=field,
             owner="KinematicsGains")


@pytest.fixture(scope="module")
def short_helical():
    return Scenario.paper("helical", 1, duration=2.0, dt=0.05)


@pytest.mark.parametrize("changes,field", [
    ({"dt": 0.0}, "dt"), ({"dt": math.nan}, "dt"), ({"dt": True}, "dt"), ({"dt": 0.5}, "dt"),
    ({"duration": -1.0}, "duration"), ({"duration": 0.01}, "duration"),
    ({"duration": 5000.0}, "duration"),
    ({"x0": (0.0,) * 9}, "x0"), ({"x0": (0.0,) * 9 + (math.nan,)}, "x0"),
    ({"x0": (0.0,) * 9 + ("1",)}, "x0"),
])
def test_scenario_names_the_field(short_helical, changes, field):
    with pytest.raises(FieldError) as err:
        short_helical.replace(**changes)
    assert (err.value.owner, err.value.field) == ("Scenario", field)


def test_scenario_constructors_name_the_field():
    with pytest.raises(FieldError) as err:
        Scenario.paper("spiral")
    assert (err.value.field, err.value.value) == ("trajectory", "spiral")
    with pytest.raises(FieldError) as err:
        Scenario.paper("helical", disturbance=3, duration=2.0)
    assert (err.value.field, err.value.value) == ("disturbance", 3)
    with pytest.raises(FieldError) as err:
        Scenario.paper("helical", deviation="worst", duration=2.0)
    assert (err.value.field, err.value.value) == ("mode", "worst")
    with pytest.raises(FieldError) as err:
        Scenario.for_trajectory(helical(10.0), initial=(1.0, 2.0))
    assert (err.value.owner, err.value.field) == ("Scenario", "initial")


def test_limits_name_the_field():
    from auvctl.scenarios import Limits
    for changes, field in (({"tau_max": (800.0, -1.0, 200.0)}, "tau_max"),
                           ({"tau_max": (800.0, 200.0)}, "tau_max"),
                           ({"pitch_max_deg": 90.0}, "pitch_max_deg"),
                           ({"u_max": 0.0}, "u_max")):
        with pytest.raises(FieldError) as err:
            Limits(**changes)
        assert (err.value.owner, err.value.field) == ("Limits", field)
    assert Limits(tau_max=[800, 200, 200]).tau_max == (800.0, 200.0, 200.0)


def test_trajectory_names_the_field():
    with pytest.raises(FieldError) as err:
        Trajectory(lambda t: (t, 0 * t, 0 * t), math.nan)
    assert (err.value.owner, err.value.field) == ("Trajectory", "duration")

    def boom(t):
        raise RuntimeError("boom")

    for func, why in ((boom, "'boom' (" + __file__ + ") raised RuntimeError: boom"),
                      (lambda t: (t, t), "must return (x_d, y_d, z_d), got tuple of length 2")):
        with pytest.raises(FieldError) as err:
            Trajectory(func, 10.0, name="mine")
        assert (err.value.owner, err.value.field, err.value.value) == (
            "Trajectory", "trajectory", "mine")
        assert why in err.value.why
    steep = Trajectory(lambda t: (t, 0 * t, 2 * t), 50.0, name="steep")
    with pytest.raises(FieldError, match="Assumption 1") as err:
        steep.check()
    assert (err.value.field, err.value.value) == ("trajectory", "steep")
    with pytest.raises(FieldError) as err:
        steep.check(dt=0.0)
    assert err.value.field == "dt"

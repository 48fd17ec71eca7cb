"""Metrics exactly as the paper's tables define them."""

import numpy as np
import pytest

from auvctl.metrics import (
    AXES,
    SUBTOTAL_KEYS,
    RunningMetrics,
    compute,
    subtotals,
    with_subtotals,
    wrap_deg,
)


def test_mae_mse_hand_example():
    t = np.array([99.0, 100.0, 101.0, 102.0])
    e = np.zeros((4, 5))
    e[:, 0] = [9.0, 0.1, -0.3, 0.2]                # x_e, m
    e[:, 4] = np.radians([50.0, 1.0, -2.0, 3.0])   # psi_e
    m = compute(t, e)
    assert m.mae["x"] == pytest.approx(0.2)
    assert m.mse["x"] == pytest.approx((0.01 + 0.09 + 0.04) / 3)
    assert m.mae["psi"] == pytest.approx(2.0)
    assert m.mse["psi"] == pytest.approx(14.0 / 3)
    assert m.total_mae == pytest.approx(sum(m.mae[a] for a in AXES))
    assert m.total_mse == pytest.approx(sum(m.mse[a] for a in AXES))


def test_paper_total_is_sum():
    # Table 1, LARC: 0.0209 + 0.0824 + 0.0371 + 0.8522 + 0.4282 = 1.4208 (docs/paper.md, "Metrics")
    assert 0.0209 + 0.0824 + 0.0371 + 0.8522 + 0.4282 == pytest.approx(1.4208)


def test_angles_wrapped_to_half_open_interval():
    a = wrap_deg(np.array([-180.0, 180.0, 190.0, -190.0, 540.0, 359.0]))
    assert np.allclose(a, [180.0, 180.0, -170.0, 170.0, 180.0, -1.0])
    t = np.array([100.0, 101.0])
    e = np.zeros((2, 5))
    e[:, 4] = np.radians([359.0, -361.0])
    assert compute(t, e).mae["psi"] == pytest.approx(1.0)


def test_no_samples_after_start_is_an_error():
    with pytest.raises(ValueError, match="no samples with t >= 100"):
        compute(np.array([0.0, 50.0]), np.zeros((2, 5)))


def _np_mean_metrics(t, e, t_start=100.0):
    """The whole-array definition: np.mean over t >= t_start of |e| and e² (angles in deg)."""
    m = t >= t_start - 1e-9
    x = e[m].copy()
    x[:, 3:5] = wrap_deg(np.degrees(x[:, 3:5]))
    return ([float(np.mean(np.abs(x[:, i]))) for i in range(5)],
            [float(np.mean(x[:, i] ** 2)) for i in range(5)])


def _errors(n, seed=0):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=(n, 5)) * [0.05, 0.3, 0.2, 0.02, 0.05]
    e[:, 4] += 2 * np.pi * rng.integers(-2, 3, n)        # some angles need the wrap
    return e


def test_compute_is_np_mean_bit_for_bit():
    t = np.arange(20_001) * 0.01
    e = _errors(len(t))
    mae, mse = _np_mean_metrics(t, e)
    m = compute(t, e)
    assert [m.mae[a] for a in AXES] == mae and [m.mse[a] for a in AXES] == mse


@pytest.mark.parametrize("block", [1, 7, 1000, 4096])
def test_running_metrics_in_blocks_match_the_whole_run(block):
    """Block by block (as the simulator does per chunk) = whole-array metrics to 1e-12;
    blocks before t_start add nothing."""
    t = np.arange(23_457) * 0.01
    e = _errors(len(t), seed=block)
    r = RunningMetrics()
    for k in range(0, len(t), block):
        r.add(t[k:k + block], e[k:k + block])
    got, want = r.result(), compute(t, e)
    assert r.count == int(np.sum(t >= 100.0 - 1e-9)) == 13_457
    for a in AXES:
        assert got.mae[a] == pytest.approx(want.mae[a], abs=1e-12, rel=0)
        assert got.mse[a] == pytest.approx(want.mse[a], abs=1e-12, rel=0)
    assert got.total_mae == pytest.approx(want.total_mae, abs=1e-12, rel=0)
    assert got.mae["psi"] > 1.0                              # degrees, wrapped


def test_running_sums_are_compensated():
    """Many blocks of 0.1 m: a plain running float sum drifts, the compensated one does not."""
    r, plain = RunningMetrics(t_start=0.0), 0.0
    e = np.full((1, 5), 0.1)
    for k in range(100_000):
        r.add(np.array([k * 0.01]), e)
        plain += 0.1
    assert r.result().mae["x"] == 0.1
    assert plain / 100_000 != 0.1                            # what compensation buys


def test_running_metrics_without_samples_is_an_error():
    r = RunningMetrics().add(np.array([0.0, 50.0]), np.zeros((2, 5)))
    with pytest.raises(ValueError, match="no samples with t >= 100.*ends at 50.00 s"):
        r.result()


def test_subtotals_are_the_sums_of_the_axes_in_their_units():
    rng = np.random.default_rng(3)
    t = np.arange(100.0, 150.0, 0.5)
    e = rng.normal(scale=[0.1, 0.2, 0.05, 0.01, 0.02], size=(len(t), 5))   # m, m, m, rad, rad
    m = compute(t, e)
    deg = np.degrees(e[:, 3:5])
    # position in m, angle in degrees (the units of the total)
    assert m.position_mae == pytest.approx(np.abs(e[:, :3]).mean(axis=0).sum(), rel=1e-12)
    assert m.angle_mae == pytest.approx(np.abs(deg).mean(axis=0).sum(), rel=1e-12)
    assert m.angle_mse == pytest.approx((deg ** 2).mean(axis=0).sum(), rel=1e-12)
    assert m.position_mae == m.mae["x"] + m.mae["y"] + m.mae["z"]          # identity
    assert m.angle_mae == m.mae["theta"] + m.mae["psi"]
    assert m.position_mse == m.mse["x"] + m.mse["y"] + m.mse["z"]
    assert m.angle_mse == m.mse["theta"] + m.mse["psi"]
    assert m.position_mae + m.angle_mae == pytest.approx(m.total_mae, rel=1e-14)
    assert m.position_mse + m.angle_mse == pytest.approx(m.total_mse, rel=1e-14)
    d = m.to_dict()
    assert list(d) == ["mae", "mse", "total_mae", "position_mae", "angle_mae", "total_mse",
                       "position_mse", "angle_mse"]
    assert [d[k] for k in SUBTOTAL_KEYS] == [m.position_mae, m.angle_mae, m.position_mse,
                                             m.angle_mse]


def test_subtotals_of_arrays_and_of_a_record_without_them():
    mae = {a: np.array([1.0, 2.0]) * (i + 1) for i, a in enumerate(AXES)}   # 1, 2, 3, 4, 5
    sub = subtotals(mae)
    assert set(sub) == {"position_mae", "angle_mae"}
    np.testing.assert_array_equal(sub["position_mae"], [6.0, 12.0])
    np.testing.assert_array_equal(sub["angle_mae"], [9.0, 18.0])
    old = {"mae": {a: float(i + 1) for i, a in enumerate(AXES)},
           "mse": {a: float(10 * (i + 1)) for i, a in enumerate(AXES)},
           "total_mae": 15.0, "total_mse": 150.0}
    new = with_subtotals(old)
    assert (new["position_mae"], new["angle_mae"]) == (6.0, 9.0)
    assert (new["position_mse"], new["angle_mse"]) == (60.0, 90.0)
    assert {k: new[k] for k in old} == old and with_subtotals(None) is None


def test_paper_subtotals_from_the_published_axes():
    from auvctl.paper import paper_tables
    col = paper_tables()["table3"]["DIARC"]       # 0.0328 + 0.1296 + 0.0538; 0.6349 + 1.2420
    assert (col["position_mae"], col["angle_mae"]) == (0.2162, 1.8769)
    for key, table in paper_tables().items():
        if key == "meta":
            continue
        for m in table.values():
            assert m["position_mae"] == pytest.approx(m["mae"]["x"] + m["mae"]["y"]
                                                      + m["mae"]["z"], abs=1e-12)
            assert m["position_mae"] + m["angle_mae"] == pytest.approx(m["total_mae"],
                                                                       abs=2e-4)

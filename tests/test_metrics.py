"""Metrics exactly as the paper's tables define them."""

import numpy as np
import pytest

from auvctl.metrics import AXES, compute, wrap_deg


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

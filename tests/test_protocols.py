"""auvctl.protocols and the DIARC/ISMC options they switch."""

from __future__ import annotations

import numpy as np
import pytest

import auvctl
from auvctl import DIARC, ISMC, DIARCGains, ISMCGains, loops
from auvctl.errors import FieldError
from auvctl.protocols import ablation_laws, protocol_laws


def test_matched_gain_equalises_the_effective_proportional_gain():
    laws = protocol_laws("matched_gain")
    res = loops.analyse(controllers=(laws["diarc"], laws["ismc"]), trims=("helix",))
    for ch in loops.CHANNELS:
        d = res.row("diarc", "helix", ch, "inner").gain
        s = res.row("ismc", "helix", ch, "inner").gain
        assert s == pytest.approx(d, rel=2e-3)


def test_protocol_laws_differ_only_where_stated():
    p, g, f, m = (protocol_laws(n) for n in ("paper", "matched_gain", "matched_flow",
                                             "matched"))
    assert p["ismc"].gains == ISMCGains() and p["diarc"].gains == DIARCGains()
    assert g["diarc"].gains == DIARCGains() and not g["ismc"].gains.lam_in_equivalent
    assert f["ismc"].gains == ISMCGains() and f["diarc"].gains.flow == "belief"
    assert m["ismc"].gains == g["ismc"].gains and m["diarc"].gains == f["diarc"].gains


def test_ablation_rows_switch_one_part_each():
    laws = ablation_laws()
    g = {k: v.gains for k, v in laws.items()}
    assert g["paper gains"] == DIARCGains()
    assert g["surge adaptation off"].adapt == (False, True, True)
    assert g["fast compensation off"].fast is False
    assert g["robust term off"].eps[0] > 1e9
    assert g["adaptation off"].adapt == (False, False, False)
    # one part at a time: only the fast-compensation row stops d̂
    assert [g[k].adapts_dc for k in g] == [True, True, True, True, True, False, True]


def _short(law, duration=60.0):
    sc = auvctl.Scenario.paper("helical", disturbance=1, duration=duration)
    return auvctl.simulate(sc, law)


def test_per_channel_adaptation_all_true_is_the_default():
    a = _short(DIARC(DIARCGains(adapt=(True, True, True))))
    b = _short(DIARC())
    np.testing.assert_array_equal(a.state, b.state)


def test_frozen_channel_keeps_its_estimate():
    r = _short(DIARC(DIARCGains(adapt=(True, False, True))))
    th = r.internals["theta_hat2"]
    np.testing.assert_array_equal(th, np.broadcast_to(th[0], th.shape))
    assert np.ptp(r.internals["theta_hat1"], axis=0).max() > 0     # surge still adapts
    assert np.ptp(r.internals["d_hat"][:, 1]) > 0                  # d̂ still adapts


def test_fast_off_keeps_d_hat_at_zero_and_changes_tau():
    r = _short(DIARC(DIARCGains(fast=False)))
    assert np.all(r.internals["d_hat"] == 0)
    assert not np.array_equal(r.tau, _short(DIARC()).tau)


@pytest.mark.parametrize("kwargs, field", [
    ({"adapt": (True, False)}, "adapt"), ({"adapt": (1, 1, 1)}, "adapt"),
    ({"fast": 0}, "fast"), ({"flow": "truth"}, "flow"),
])
def test_bad_diarc_options(kwargs, field):
    with pytest.raises(FieldError) as exc:
        DIARCGains(**kwargs)
    assert exc.value.field == field


def test_bad_ismc_option():
    with pytest.raises(FieldError) as exc:
        ISMCGains(lam_in_equivalent="no")
    assert exc.value.field == "lam_in_equivalent"


def test_ismc_without_the_lambda_term_is_another_law():
    a, b = _short(ISMC()), _short(ISMC(ISMCGains(lam_in_equivalent=False)))
    assert not np.array_equal(a.tau, b.tau)

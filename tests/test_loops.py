"""auvctl.loops and `auvctl loops`: the cascade as python-control sees it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import auvctl
from auvctl import DIARC, ISMC, DIARCGains, ISMCGains, loops
from auvctl.cli import main
from auvctl.frequency import default_scenario
from auvctl.params import AUVParams


@pytest.fixture(scope="module")
def helix():
    return loops.analyse(trims=("helix",))


def test_paper_gains_invert_the_cascade_on_every_channel(helix):
    for ch in loops.CHANNELS:
        assert helix.inner_over_outer(channel=ch) < 1.0
        for law in ("diarc", "ismc"):
            inner = helix.row(law, "helix", ch, "inner")
            kin = helix.row(law, "helix", ch, "kinematics")
            assert inner.bandwidth < kin.design_bandwidth
    assert any("cascade is inverted" in w for w in helix.warnings)


def test_ismc_effective_gain_exceeds_diarcs_by_inertia_times_lambda(helix):
    """ISMC's equivalent control holds −Θ_belief·λ·e: with the same k, ε, D_max, d_cmax its
    effective proportional gain is DIARC's plus Θ_i·λ (h_i differs only through φ at the two
    laws' slightly different trim states)."""
    lam = ISMCGains().lam
    for ch in loops.CHANNELS:
        d = helix.row("diarc", "helix", ch, "inner").gain
        s = helix.row("ismc", "helix", ch, "inner").gain
        assert s - d == pytest.approx(helix.inertia[ch] * lam, rel=2e-3)


def test_effective_gain_is_the_linear_gain_without_the_robust_term():
    res = loops.analyse(controllers=(DIARC(DIARCGains(eps=(1e12,) * 3)),), trims=("straight",))
    k = DIARCGains().k
    for i, ch in enumerate(loops.CHANNELS):
        assert res.row("diarc", "straight", ch, "inner").gain == pytest.approx(k[i], rel=1e-6)


def test_model_compensation_leaves_an_integrator():
    """ISMC with λ → 0 and no robust term: the belief compensation cancels the channel's
    damping, so the closed velocity loop is K/(Θ s + K): bandwidth K/Θ (to the hold's
    delay). (Broken at the plant input the loop also holds the compensation's positive
    feedback of the damping: its margins are those of the whole law, not of K/(Θ s).)"""
    law = ISMC(ISMCGains(lam=1e-6, eps=(1e12,) * 3))
    res = loops.analyse(controllers=(law,), trims=("straight",))
    for ch in loops.CHANNELS:
        r = res.row("ismc", "straight", ch, "inner")
        assert r.bandwidth == pytest.approx(r.design_bandwidth, rel=0.02)
        assert r.stable


def test_whole_loop_is_one_closed_loop_and_stable(helix):
    """The three actuators open the same closed loop: the loops are all stable as linearised,
    and the design bandwidth of the kinematics loop is about the law's own k (k1, k2, k3
    with the cross terms at the trim)."""
    kg = default_scenario().kinematics
    for law in ("diarc", "ismc"):
        for ch, k in zip(loops.CHANNELS, (kg.k1, kg.k2, kg.k3), strict=True):
            r = helix.row(law, "helix", ch, "kinematics")
            assert r.stable
            assert 0.9 * k < r.design_bandwidth < 1.3 * k
            assert 0.0 < r.phase_margin < 180.0


def test_disturbance_lines_are_the_papers():
    lines = loops.disturbance_lines(default_scenario())
    for ch in loops.CHANNELS:
        assert lines[ch] == pytest.approx([0.1, 0.3], abs=0.005)
    quiet = auvctl.Scenario.paper("helical", disturbance=None)
    assert loops.disturbance_lines(quiet) == {ch: [] for ch in loops.CHANNELS}


def test_uses_only_the_belief(helix):
    """Change the truth and the drawn phases, keep the belief: the same analysis."""
    sc = default_scenario()
    truth = AUVParams.from_vector(sc.true_params.to_vector() * 1.2, sc.vehicle)
    other = sc.replace(true_params=truth, disturbance=sc.disturbance.with_phase((1.0, 2.0)))
    res = loops.analyse(other, trims=("helix",))
    assert res.to_dict() | {"scenario": None} == helix.to_dict() | {"scenario": None}


def test_cli_json_and_figures(tmp_path, capsys):
    out = tmp_path / "loops"
    rc = main(["loops", "--trims", "helix", "--json", "--out", str(out), "--quiet"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert all(doc["channels"][ch]["inner_over_outer"] < 1 for ch in loops.CHANNELS)
    assert doc["warnings"]
    assert {r["loop"] for r in doc["loops"]} == {"inner", "kinematics"}
    for name in ("loops_bode.png", "loops_bode_actuator.png", "loops_step.png"):
        assert (out / name).stat().st_size > 10_000
    assert json.loads((out / "loops.json").read_text())["channels"] == doc["channels"]
    assert main(["loops", "--trims", "helix", "--strict", "--quiet"]) == 1


@pytest.mark.parametrize("argv, flag", [
    (["--trims", "sideways"], "--trims"),
    (["--controller", "larc"], "--controller"),
    (["--trims", ""], "--trims"),
])
def test_cli_bad_input(argv, flag, capsys):
    assert main(["loops", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"error: {flag}:" in err[0]


def test_rows_are_finite_numbers(helix):
    for r in helix.rows:
        assert np.isfinite([r.gain, r.bandwidth, r.design_bandwidth, r.crossover,
                            r.phase_margin]).all()
        assert r.gain_margin > 1.0


def test_own_vehicle_model(capsys):
    """A model file's vehicle and its own gains: the analysis is of that vehicle."""
    remus = Path(__file__).resolve().parents[1] / "examples" / "models" / "remus100.py"
    assert main(["loops", "--model", str(remus), "--trims", "helix",
                 "--controller", "diarc", "--json", "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    paper = default_scenario().belief.params
    assert doc["channels"]["yaw"]["believed_inertia"] < 0.5 * paper.m66
    assert doc["controllers"] == ["diarc"]
    assert doc["channels"]["yaw"]["inner_over_outer"] < 1


@pytest.mark.parametrize("law", ["diarc", "ismc"])
def test_opened_loop_closes_to_the_step(law):
    """Closing the loop opened at any actuator (w = the commanded τ_i) gives back the
    Jacobian of the unopened closed-loop step: L_i is a breaking of the toolbox's own loop."""
    from auvctl import controllers, frequency, simulator
    base = frequency.model_scenario(default_scenario())
    tk, zk, sc = frequency.operating_state("helix", base, law)
    lz = frequency._linearizer(sc, controllers.make(law))
    zr = np.asarray(lz.to_rel(zk, tk)).ravel()
    A0 = np.asarray(lz.jac(zr, tk, np.zeros(simulator.N_ILC), simulator.world_vector(sc))[0])
    for i in range(3):
        A, B, C, D = frequency.opened_loop(sc, controllers.make(law), i, tk, zk)
        closed = A + B @ np.linalg.solve(np.eye(1) - D, C)
        np.testing.assert_allclose(closed, A0, atol=1e-9 * max(1.0, np.abs(A0).max()))

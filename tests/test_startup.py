"""Start-up blend (auvctl.startup): zero adjusted error at t = 0, exact rates, off for paper
starts, and a smaller start-up demand from off the path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auvctl import startup
from auvctl.cli import main
from auvctl.paper import CASES
from auvctl.scenarios import PAPER_INITIAL, Scenario
from auvctl.simulator import ILC_ETA, ILC_ETA_DDOT, ILC_ETA_DOT, N_ILC, simulate

BASE = dict(trajectory="helical", disturbance=1, duration=120.0, dt=0.02)
OFFSET = (0.7, 0.8, 0.8)            # m, added to the paper's start: off the paper's case


@pytest.fixture(scope="module")
def off_path():
    sc = Scenario.paper(**BASE)
    x0 = tuple(v + d for v, d in zip(sc.x0[:3], OFFSET, strict=True)) + sc.x0[3:]
    return sc.replace(x0=x0)


@pytest.fixture(scope="module")
def blend(off_path):
    return startup.blend_input(off_path, 30.0)


def _eta1e0(eq, x0):
    """η_1e(0) of Eq. 5 from the numpy transcription of the reference (conftest)."""
    th, ps, _ = eq.angles(0.0)
    R = np.array([[math.cos(ps) * math.cos(th), -math.sin(ps), math.cos(ps) * math.sin(th)],
                  [math.sin(ps) * math.cos(th), math.cos(ps), math.sin(ps) * math.sin(th)],
                  [-math.sin(th), 0.0, math.cos(th)]])
    return R.T @ (np.asarray(x0[:3]) - eq.pos(0.0))


# ------------------------------------------------------------------ paper starts

@pytest.mark.parametrize("name", list(CASES))
def test_off_for_every_paper_case(name):
    traj, dist, _ = CASES[name]
    sc = Scenario.paper(traj, dist)
    assert not startup.applies(sc)
    assert startup.blend_input(sc) is None
    assert startup.blend_info(sc, 30.0) is None
    # trajectory and start are what count: a shorter run or other phases are still paper starts
    short = Scenario.paper(traj, dist, duration=120.0, dt=0.02)
    assert startup.blend_input(short.replace(name="x")) is None


def test_on_off_the_paper_start(off_path):
    assert startup.applies(off_path)
    assert startup.blend_info(off_path, 30.0) == 30.0
    assert startup.blend_info(off_path, None) is None
    # the paper's trajectory with the *other* trajectory's start is not a paper start
    x, y, z = PAPER_INITIAL["combined"]
    helical = Scenario.paper(**BASE)
    assert startup.applies(helical.replace(x0=(x, y, z) + helical.x0[3:]))


# ------------------------------------------------------------------ the blend itself

def test_initial_error_matches_eq5_and_the_simulator(off_path, eq36):
    e0 = startup.initial_path_error(off_path)
    assert np.allclose(e0, _eta1e0(eq36, off_path.x0), rtol=0, atol=1e-12)
    run = simulate(off_path, "ismc")
    assert np.allclose(run.errors[0, 0:3], e0, rtol=0, atol=1e-12)
    assert np.linalg.norm(e0) > 1.0           # the case really starts off the path


def test_adjusted_initial_error_is_zero(off_path, blend):
    assert blend.shape == (off_path.n_steps, N_ILC)
    e0 = startup.initial_path_error(off_path)
    assert abs(e0[0]) > 1.0                         # the start has an along-track error too
    assert np.array_equal(startup.blend_offset(off_path), [0.0, e0[1], e0[2]])
    assert np.array_equal(blend[0, ILC_ETA], [0.0, e0[1], e0[2]])
    assert np.array_equal(blend[0, ILC_ETA_DOT], np.zeros(3))
    assert np.array_equal(blend[0, ILC_ETA_DDOT], np.zeros(3))
    run = simulate(off_path, "diarc", ilc=blend)
    # cross-track and vertical: η_1e(0) − η_ILC(0) = 0, so θ_LOS(0) = ψ_LOS(0) = 0 (Eq. 13);
    # the along-track error is left to the surge law (never shifted, at any time)
    assert np.max(np.abs(run.errors[0, 1:3] - blend[0, 1:3])) < 1e-12
    assert np.all(blend[:, [0, 3, 6]] == 0.0)
    # gone by T: zero shift, rate and acceleration from t = 30 s on
    t = np.arange(off_path.n_steps) * off_path.dt
    assert np.all(blend[t >= 30.0] == 0.0)
    assert np.all(np.abs(blend[(t > 0) & (t < 30.0), 1:3]) > 0)


def test_rates_are_consistent_by_finite_differences(blend, off_path):
    dt = off_path.dt
    eta, eta_d, eta_dd = blend[:, ILC_ETA], blend[:, ILC_ETA_DOT], blend[:, ILC_ETA_DDOT]
    fd1 = (eta[2:] - eta[:-2]) / (2 * dt)
    fd2 = (eta_d[2:] - eta_d[:-2]) / (2 * dt)
    scale1, scale2 = np.max(np.abs(eta_d)), np.max(np.abs(eta_dd))
    # central differences: O(dt²) for η̇ (η is C³ inside); for η̈ O(dt) at t = 0 and T,
    # where the jerk of the quintic step jumps by 60/T³ (≈ 2e-3 of the peak at dt = 0.02 s)
    assert np.max(np.abs(fd1 - eta_d[1:-1])) < 1e-4 * scale1
    assert np.max(np.abs(fd2 - eta_dd[1:-1])) < 3e-3 * scale2
    inner = slice(5, int(round(29.0 / dt)))             # away from the jumps: O(dt²) again
    assert np.max(np.abs(fd2 - eta_dd[1:-1])[inner]) < 1e-4 * scale2
    assert scale1 > 0.01 and scale2 > 1e-4          # the rates are not trivially zero


def test_smooth_step_values():
    b, bd, bdd = startup.smooth_step(np.array([0.0, 15.0, 30.0, 45.0]), 30.0)
    assert np.allclose(b, [1.0, 0.5, 0.0, 0.0], atol=1e-15)
    assert bd[0] == 0 and bd[2] == 0 and bd[3] == 0
    assert bd[1] == pytest.approx(-30 * 0.25 * 0.25 / 30.0)      # −30 s²(1−s)²/T at s = ½
    assert bdd[0] == 0 and bdd[1] == 0 and bdd[2] == 0            # b̈ = 0 at 0, T/2, T
    with pytest.raises(ValueError, match="startup_time"):
        startup.smooth_step(1.0, 0.0)
    with pytest.raises(ValueError, match="startup_time"):
        startup.blend_input(Scenario.paper(**BASE), float("nan"))


# ------------------------------------------------------------------ what it does

@pytest.mark.parametrize("law", ["diarc", "ismc"])
def test_blend_reduces_the_start_up_peak(off_path, blend, law):
    """From off the path the kinematics law asks for several rad/s of pitch and yaw rate at
    u = 0.01 m/s; with the blend the demand is an order of magnitude smaller, and DIARC's
    pitch torque sits on its limit far less often."""
    k = int(round(30.0 / off_path.dt))
    plain = simulate(off_path, law)
    blended = simulate(off_path, law, ilc=blend)
    for col in (1, 2):                                   # q_d, r_d
        peak_plain = np.max(np.abs(plain.nu_d[:k, col]))
        peak_blend = np.max(np.abs(blended.nu_d[:k, col]))
        assert peak_blend < 0.3 * peak_plain, (col, peak_plain, peak_blend)
    # no speed demand beyond the vehicle's top speed (X_u u + X_uu u² = τ1max: 2.5 m/s): the
    # along-track error is not shifted (a reference shifted onto the vehicle but moving at U_d
    # while it starts at rest asked DIARC for u_d = 3.6 m/s here)
    p, tau1_max = off_path.true_params, off_path.limits.tau_max[0]
    top = (-p.Xu + math.sqrt(p.Xu ** 2 + 4 * p.Xuu * tau1_max)) / (2 * p.Xuu)
    assert np.max(blended.nu_d[:k, 0]) < top
    tau2_max = off_path.limits.tau_max[1]
    sat = [np.mean(np.abs(r.tau[:k, 1]) >= tau2_max) for r in (plain, blended)]
    assert sat[1] <= sat[0]
    assert blended.metrics.total_mae < 1.05 * plain.metrics.total_mae


def test_blend_does_not_drive_the_monte_carlo_sample_off_the_path():
    """``auvctl montecarlo`` seed 0, sample 13 (helical dive, Disturbance 1): DIARC stays on
    the path without the blend (max |η_1e| after 100 s ≈ 0.18 m). Shifting the along-track
    error too put the reference 1.2 m ahead at the path speed while the vehicle was at rest:
    u_d overshot to 3.35 m/s and the run left the path at t ≈ 24 s (101 m at t = 150 s).
    With the cross-track and vertical components only it behaves as without the blend."""
    from auvctl.montecarlo import classify, sample_draws, sample_scenario

    base = Scenario.paper("helical", 1, duration=150.0)       # the study's dt = 0.01 s
    scn = sample_scenario(base, sample_draws(0, 13, len(base.disturbance.phase)))
    blend = startup.blend_input(scn)
    assert blend is not None and np.allclose(startup.initial_path_error(scn),
                                             [1.242, -2.149, 0.223], atol=1e-3)
    runs = {on: simulate(scn, "diarc", ilc=blend if on else None) for on in (True, False)}
    got = {on: classify(r.t, r.errors) for on, r in runs.items()}
    assert got[False]["max_error"] < 0.3
    assert not got[True]["diverged"] and got[True]["max_error"] < 0.3
    assert abs(got[True]["max_error"] - got[False]["max_error"]) < 0.05
    # the blend asks for no more speed than the start without it
    assert np.max(runs[True].nu_d[:, 0]) <= np.max(runs[False].nu_d[:, 0]) + 0.1


# ------------------------------------------------------------------ command line

def test_simulate_cli_states_the_blend(capsys):
    argv = ["simulate", "--duration", "120", "--dt", "0.02", "--controller", "ismc",
            "--startup-blend", "--json", "--quiet"]
    assert main([*argv, "--initial", "2.7,-1.2,6.3"]) == 0
    on = json.loads(capsys.readouterr()[0])
    assert on["startup_blend"] == 30.0 and on["spec"]["startup_blend"] is True
    assert main(argv) == 0                           # the paper's start: not applied
    out, err = capsys.readouterr()
    paper = json.loads(out)
    assert paper["startup_blend"] is None
    assert any("not applied" in n for n in paper["notes"]) and "not applied" in err
    assert main(argv[:-3] + ["--quiet"]) == 0
    assert "start-up blend" not in capsys.readouterr()[0]
    assert main([*argv[:-2], "--quiet", "--initial", "2.7,-1.2,6.3"]) == 0
    assert ("start-up blend: the initial cross-track and vertical error is removed"
            in capsys.readouterr()[0])

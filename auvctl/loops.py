"""The cascade as python-control sees it (``auvctl loops``).

Every law on auvctl's shared kinematics law is a cascade per actuated channel (surge, pitch,
yaw). Around each trim of the certificate (straight leg, level turn, helix; the belief plant,
no disturbance: only what the vehicle knows) this module takes two loops apart:

* **inner** (velocity, ν_d held): the belief plant's channel Θ_i ν̇_i = f_i(ν) + τ_i,
  linearised by CasADi, closed by the dynamics law. The law is linearised whole — every term
  of ``law.control`` and every state of ``law.update`` that ν_i reaches (DIARC's model
  compensation, robust term, fast compensation d̂ and regression filters; ISMC's integral
  surface) — and its explicit-Euler update c⁺ = c + dt·f becomes ċ = f (continuous time,
  with the sample-and-hold's mean delay dt/2 as a first-order Padé approximant). Broken at
  the plant input: L_in = −K_ν·P; its closed loop T_in (ν_d,i → ν_i, with ν̇_d held) has
  the bandwidth at which the velocity loop rejects what the model misses.
* **kinematics** (the whole cascade at actuator i): the kinematics law (Eq. 11) regulates
  ξ_i — along-track x_e (k1), θ_e (k2), ψ_e (k3) — with gain k_ξ = −∂ν_d,i/∂ξ_i (CasADi at
  the trim: k1, k2, k3 with the LOS and cross terms there); ξ_i moves at ξ̇ = g_i ν_i (for
  θ_e, ψ_e net of α̇, β̇) and ν_d,i reads ν_i itself with κ_i = ∂ν_d,i/∂ν_i (the Lie
  derivatives of α, β: ≈ m11/m22 ≈ 0.81 in pitch and yaw for the paper's vehicle). With an
  ideal inner loop (ν = ν_d) that is a first-order loop of bandwidth k_ξ·g_i/(1 − κ_i): the
  **design** bandwidth of the outer loop. What it really is comes from the toolbox's own
  closed-loop step (discrete, every channel, coupling, feedforward ν̇_d and the LOS law in
  it) opened at actuator i: L_i = −∂τ_cmd,i/∂τ_i, its crossover and margins
  (``frequency.opened_loop``; python-control on its frequency response).

python-control does the systems (``control.ss``, ``minreal``, ``feedback``), the frequency
responses, the margins (``stability_margins``) and the bandwidths; CasADi the Jacobians. The
inner loop is continuous because python-control 0.10's ``bandwidth`` evaluates a discrete
system at z = jω (it fails on one).

The **effective proportional gain** of a law is −∂τ_i/∂e_i with everything else held (DIARC:
k_i + h_i²/(4ε_i); ISMC: k_i + Θ_i λ + h_i²/(4ε_i) inside its boundary layer); its velocity
bandwidth estimate is that gain over the believed inertia Θ_i.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import controllers as ctrl_mod
from . import frequency, model, simulator
from .caches import Cache
from .conventions import TRIMS
from .errors import FieldError
from .guidance import LieDerivative, kinematics_law
from .params import ParamSymbols, lumped
from .scenarios import Scenario

__all__ = ["CHANNELS", "LOOPS", "LoopRow", "LoopAnalysis", "analyse", "disturbance_lines"]

CHANNELS = ("surge", "pitch", "yaw")
LOOPS = ("inner", "kinematics")
ANGLE_INDEX = (None, 3, 4)         # θ, ψ in the plant state (surge: the along-track position)
RATIO_WARN = 1.0                   # inner bandwidth below the kinematics loop's: inverted
SEPARATION = 3.0                   # a cascade designer's usual inner/outer separation
PM_WARN = 30.0                     # deg: a loop with less phase margin is flagged
LINE_FLOOR = 0.05                  # a disturbance line: ≥ 5 % of the largest line's amplitude
MARGINAL = 1e-9                    # |λ| = 1: the laws' held states (ISMC's e(0), frozen Γ)


@dataclass
class LoopRow:
    """One loop of one channel at one trim for one law.

    ``gain``: inner — the effective proportional gain −∂τ_i/∂e_i (N per m/s, N·m per
    rad/s); kinematics — k_ξ (1/s). ``bandwidth`` (rad/s): inner — −3 dB of T_in;
    kinematics — the gain crossover of the whole loop opened at actuator i.
    ``design_bandwidth``: inner — gain/Θ_i; kinematics — k_ξ·g/(1 − κ) (an ideal inner
    loop). Margins of the loop broken at the actuator (``gain_margin`` a factor, inf when
    the phase never crosses −180°; ``crossover`` nan when |L| never crosses 1); ``stable``:
    the loop closed (inner: T_in; kinematics: the whole linearised closed loop, its held
    states at |λ| = 1 allowed). ``kappa``: the kinematics law's ∂ν_d,i/∂ν_i.
    """

    controller: str
    trim: str
    channel: str
    loop: str
    gain: float
    bandwidth: float
    design_bandwidth: float
    crossover: float
    gain_margin: float
    phase_margin: float
    stable: bool
    kappa: float = 0.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class LoopAnalysis:
    """What :func:`analyse` found: rows, the python-control systems behind them, the
    disturbance's lines and the warnings."""

    scenario: str
    rows: list
    systems: dict = field(repr=False)        # (controller, trim, channel, loop) -> (L, T)
    lines: dict                              # channel -> [rad/s, …]
    inertia: dict                            # channel -> believed Θ_i
    warnings: list
    dt: float = 0.01                         # the loop's sample time, s

    def row(self, controller, trim, channel, loop) -> LoopRow:
        for r in self.rows:
            if (r.controller, r.trim, r.channel, r.loop) == (controller, trim, channel, loop):
                return r
        raise KeyError((controller, trim, channel, loop))

    def controllers(self) -> tuple:
        return tuple(dict.fromkeys(r.controller for r in self.rows))

    def trims(self) -> tuple:
        return tuple(dict.fromkeys(r.trim for r in self.rows))

    def inner_over_outer(self, controller=None, channel=None) -> float:
        """The smallest ratio of the inner loop's bandwidth to the kinematics loop's design
        bandwidth over the trims (and laws unless ``controller``), for ``channel``."""
        vals = [self.row(c, t, channel, "inner").bandwidth
                / self.row(c, t, channel, "kinematics").design_bandwidth
                for c in ((controller,) if controller else self.controllers())
                for t in self.trims()]
        return float(min(vals))

    def effective_gains(self) -> dict:
        """{law: {channel: effective proportional gain}} (the first trim's; they differ
        across trims only through h_i's regressor)."""
        t0 = self.trims()[0]
        return {c: {ch: self.row(c, t0, ch, "inner").gain for ch in CHANNELS}
                for c in self.controllers()}

    def to_dict(self) -> dict:
        worst = {}
        for ch in CHANNELS:
            pairs = [(self.inner_over_outer(c, ch), c) for c in self.controllers()]
            ratio, law = min(pairs)
            worst[ch] = {"inner_over_outer": ratio, "worst_controller": law,
                         "by_controller": {c: r for r, c in pairs},
                         "disturbance_lines_rad_s": self.lines.get(ch, []),
                         "believed_inertia": self.inertia[ch]}
        return {"scenario": self.scenario, "controllers": list(self.controllers()),
                "trims": list(self.trims()), "channels": worst,
                "effective_gains": self.effective_gains(),
                "loops": [r.to_dict() for r in self.rows], "warnings": list(self.warnings)}

    def format(self) -> str:
        out = [f"The cascade, linearised at the trims ({', '.join(self.trims())}) on the "
               f"belief — {self.scenario}",
               f"{'law':6s} {'trim':9s} {'channel':7s} {'loop':10s} {'gain':>9s} "
               f"{'bw rad/s':>9s} {'design bw':>9s} {'wc rad/s':>9s} {'GM':>7s} "
               f"{'PM deg':>7s} stable"]
        for r in self.rows:
            gm = "inf" if not math.isfinite(r.gain_margin) else f"{r.gain_margin:7.2f}"
            out.append(f"{r.controller:6s} {r.trim:9s} {r.channel:7s} {r.loop:10s} "
                       f"{r.gain:9.4g} {r.bandwidth:9.4g} {r.design_bandwidth:9.4g} "
                       f"{r.crossover:9.4g} {gm:>7s} {r.phase_margin:7.1f} "
                       f"{'yes' if r.stable else 'NO'}")
        out.append("")
        for ch in CHANNELS:
            lines = ", ".join(f"{w:.3g}" for w in self.lines.get(ch, [])) or "none"
            gains = ", ".join(f"{c} {g[ch]:.4g}" for c, g in self.effective_gains().items())
            out.append(f"{ch:5s}: inner/outer bandwidth {self.inner_over_outer(channel=ch):.3g}"
                       f" (worst law and trim); effective P gain {gains}; Θ_belief "
                       f"{self.inertia[ch]:.4g}; disturbance lines {lines} rad/s")
        out += [""] + [f"warning: {w}" for w in self.warnings] if self.warnings else []
        return "\n".join(out)


# --------------------------------------------------------------------------------------------
# CasADi: the law and the kinematics law at an operating point
# --------------------------------------------------------------------------------------------
class _Jacobians:
    """Jacobians at a carried state z of one (scenario structure, law): the law's map from
    (ν, ν_d, c) to (τ, c⁺), its effective gain, the belief plant's channels and the
    kinematics law's feedback of the regulated errors."""

    def __init__(self, scenario: Scenario, law) -> None:
        vehicle = scenario.vehicle
        self.law = law = law.for_vehicle(vehicle)
        nz = simulator.Z_CONTROLLER.start + law.state_size()
        z, t = ca.SX.sym("z", nz), ca.SX.sym("t")
        layout = simulator.world_layout(len(scenario.disturbance.phase), vehicle)
        world = ca.SX.sym("world", layout["gains"].stop)
        x, tau_prev, c = z[simulator.Z_STATE], z[simulator.Z_TAU_PREV], z[simulator.Z_CONTROLLER]
        p_bel = ParamSymbols(world[layout["belief"]], vehicle)
        theta_belief = tuple(ca.vertcat(*th) for th in lumped(p_bel))
        ilc = ca.SX.sym("ilc", simulator.N_ILC)        # no learned shift: zero
        kin = kinematics_law(t, x, ilc, p_bel, tau_prev,
                             scenario.trajectory, scenario.kinematics,
                             model_theta=law.model_theta(c, theta_belief))
        # the dynamics law with ν_d, ν̇_d held (the inner loop's reference)
        nu_d, nu_d_dot = ca.SX.sym("nu_d", 3), ca.SX.sym("nu_d_dot", 3)
        ctx = simulator.law_context(scenario, t, x, nu_d, nu_d_dot, world)
        tau = law.control(ctx, c)
        c_next = law.update(ctx, c, simulator.saturate(tau, scenario.limits.tau_max))
        e = ca.SX.sym("e", 3)
        tau_e = law.control(dataclasses.replace(ctx, e=e), c)
        nu = ca.vertcat(*[x[j] for j in model.NU_INDEX])
        # the belief plant, D = 0, at the held τ (steady at a trim), and the rates of the
        # errors the kinematics law regulates along it (x_e, θ_e, ψ_e: with α̇, β̇)
        xdot = model.rhs(x, tau_prev, ca.DM.zeros(model.ND), p_bel)
        xi = ca.vertcat(kin["eta1e"][0], kin["theta_e"], kin["psi_e"])
        xi_dot = LieDerivative(t, x, ilc, xdot)(xi)
        angles = ca.vertcat(*[x[j] for j in ANGLE_INDEX[1:]])
        outs = {
            "dnud_dpos": ca.jacobian(kin["nu_d"][0], x[0:3]),
            "dnud_dnu": ca.jacobian(kin["nu_d"], nu),
            "dnud_dang": ca.jacobian(kin["nu_d"][1:3], angles),
            "A_c": ca.jacobian(c_next, c), "B_nu": ca.jacobian(c_next, nu),
            "B_nud": ca.jacobian(c_next, nu_d), "C_c": ca.jacobian(tau, c),
            "D_nu": ca.jacobian(tau, nu), "D_nud": ca.jacobian(tau, nu_d),
            "K_e": -ca.jacobian(tau_e, e),
            "a": ca.jacobian(ca.vertcat(*[xdot[j] for j in model.NU_INDEX]), nu),
            "b": ca.jacobian(ca.vertcat(*[xdot[j] for j in model.NU_INDEX]), tau_prev),
            "g": ca.jacobian(xi_dot, nu),
        }
        self.names = tuple(outs)
        self.kin = ca.Function("kin_op", [z, t, world, ilc], [kin["nu_d"], kin["nu_d_dot"]])
        self.fun = ca.Function("loops_jac", [z, t, world, ilc, nu_d, nu_d_dot, e],
                               list(outs.values()))

    def __call__(self, zk, tk, world) -> dict:
        ilc = np.zeros(simulator.N_ILC)
        nu_d, nu_d_dot = (np.asarray(v).ravel() for v in self.kin(zk, tk, world, ilc))
        e = np.asarray(simulator.velocity_errors(zk[simulator.Z_STATE], nu_d)).ravel()
        vals = self.fun(zk, tk, world, ilc, nu_d, nu_d_dot, e)
        return {n: np.atleast_2d(np.asarray(v, dtype=float)) for n, v in
                zip(self.names, vals, strict=True)}


_JACOBIANS = Cache("loop_jacobians", 16)


def _jacobians(scenario: Scenario, law) -> _Jacobians:
    return _JACOBIANS.get(simulator.loop_key(scenario, law), lambda: _Jacobians(scenario, law))


# --------------------------------------------------------------------------------------------
# python-control: the loops of one channel
# --------------------------------------------------------------------------------------------
def _hold(dt: float):
    """The sample-and-hold's mean delay dt/2 as a first-order Padé approximant."""
    import control
    num, den = control.pade(dt / 2, 1)
    return control.tf(num, den)


def _minreal(sys_):
    import control
    return control.minreal(sys_, tol=1e-9, verbose=False)


def _stable(T) -> bool:
    """No pole in the closed right half plane (beyond the same tolerance as :data:`MARGINAL`
    for the held states of the discrete loop)."""
    return bool(np.all(np.real(T.poles()) < MARGINAL))


def _bandwidth(T) -> float:
    import control
    return float(control.bandwidth(T))


def _controller(J: dict, i: int, dt: float):
    """The law's channel-i map [ν_i, ν_d,i] → τ_i as a continuous state space: its Euler
    update c⁺ = c + dt·f(c, ν) read as ċ = f (A = (A_d − I)/dt, B = B_d/dt)."""
    import control
    n = J["A_c"].shape[0]
    A = (J["A_c"] - np.eye(n)) / dt
    B = np.column_stack([J["B_nu"][:, i], J["B_nud"][:, i]]) / dt
    C = J["C_c"][i:i + 1, :]
    D = np.array([[J["D_nu"][i, i], J["D_nud"][i, i]]])
    if n == 0:
        return control.ss([], np.zeros((0, 2)), np.zeros((1, 0)), D)
    return _minreal(control.ss(A, B, C, D))


def _inner(J: dict, i: int, dt: float) -> tuple:
    """(gain, L_in, T_in, design bandwidth) of channel i's velocity loop, ν_d held."""
    import control
    plant = control.ss(_hold(dt)) * control.ss(J["a"][i, i], J["b"][i, i], 1.0, 0.0)
    K = _controller(J, i, dt)
    L_in = _minreal(-(_minreal(K[0, 0]) * plant))
    # one copy of K's states: ν_i fed back into K's first input
    T_in = _minreal(control.feedback(control.series(K, plant), np.array([[1.0], [0.0]]),
                                     sign=1)[0, 1])
    k_eff = float(J["K_e"][i, i])
    return k_eff, L_in, T_in, k_eff * J["b"][i, i]        # K/Θ_i


def _outer_gain(J: dict, i: int, trajectory, t: float) -> tuple:
    """(k_ξ, g_i, κ_i) of channel i's kinematics loop at the operating point."""
    if i == 0:       # a shift of η_1 along the path's tangent moves x_e alone
        th, ps, _ = trajectory.angles(t)
        tan = np.array([math.cos(ps) * math.cos(th), math.sin(ps) * math.cos(th),
                        -math.sin(th)])
        k_xi = -float(J["dnud_dpos"].ravel() @ tan)
    else:            # θ (ψ) moves θ_e (ψ_e) one to one
        k_xi = -float(J["dnud_dang"][i - 1, i - 1])
    return k_xi, float(J["g"][i, i]), float(J["dnud_dnu"][i, i])


def _opened(scenario, law, i: int, tk: float, zk, dt: float):
    """L_i = −(commanded τ_i per applied τ_i) of the whole closed loop opened at actuator i:
    a discrete ``control.StateSpace`` and its closed loop's spectral radius."""
    import control
    A, B, C, D = frequency.opened_loop(scenario, law, i, tk, zk)
    L = control.ss(A, B, -C, -D, dt)
    rho = float(np.max(np.abs(np.linalg.eigvals(A + B @ np.linalg.solve(
        np.eye(1) - D, C)))))
    return L, rho


def _frd_margins(L, dt: float) -> tuple:
    """(gain margin, phase margin in deg, gain-crossover rad/s) of the loop L, from its
    python-control frequency response up to the Nyquist frequency π/dt (the polynomial
    method misplaces crossings of these high-order loops)."""
    import control
    omega = np.logspace(-4, math.log10(0.99 * math.pi / dt), 3000)
    gm, pm, _, _, wgc, _ = control.stability_margins(control.frequency_response(L, omega))
    return (float(gm) if gm is not None else math.inf, float(pm), float(wgc))


# --------------------------------------------------------------------------------------------
# the disturbance's lines
# --------------------------------------------------------------------------------------------
def disturbance_lines(scenario: Scenario, speed: float = 1.5, span: float = 2000.0,
                      dt: float = 0.1) -> dict:
    """Frequencies (rad/s) of the declared disturbance's lines per actuated channel, on the
    straight trim (u = ``speed``, belief parameters, zero phases): the peaks of a
    periodogram (scipy.signal) of D over ``span`` seconds with ≥ 5 % of the largest line's
    amplitude. The user's disturbance model, never the drawn phases."""
    from scipy import signal
    d = frequency.model_scenario(scenario).disturbance
    t = np.arange(0.0, span, dt)
    ts = ca.SX.sym("t")
    nu = ca.DM([speed, 0.0, 0.0, 0.0, 0.0])
    f = ca.Function("D", [ts], [d.expr(ts, nu, scenario.belief.params)]).map(len(t))
    D = np.asarray(f(t[None, :])).T
    out = {}
    for ch, col in zip(CHANNELS, (0, 3, 4), strict=True):
        f, p = signal.periodogram(D[:, col], fs=1.0 / dt, window="hann", detrend="constant")
        amp = np.sqrt(p)
        if not np.any(amp > 1e-12):
            out[ch] = []
            continue
        peaks, _ = signal.find_peaks(amp, height=LINE_FLOOR * amp.max())
        out[ch] = [round(float(2 * math.pi * f[k]), 4) for k in peaks]
    return out


# --------------------------------------------------------------------------------------------
# the analysis
# --------------------------------------------------------------------------------------------
def analyse(scenario: Scenario | None = None, controllers=("diarc", "ismc"), trims=TRIMS,
            t_lin: float = frequency.TRIM_DURATION - 10.0) -> LoopAnalysis:
    """The inner and kinematics loops of each law and channel at each trim.

    Parameters
    ----------
    scenario : Scenario, optional
        Belief, bounds, gains, limits, dt and the disturbance model (default: the paper's
        helical dive, Disturbance 1). The trims run on the belief plant without a
        disturbance; the true plant and the drawn phases are never read.
    controllers : sequence of str or DynamicsLaw
    trims : sequence of str
        From ``straight``, ``turn``, ``helix``.
    t_lin : float
        Sample time (s) of the undisturbed trim run at which the loop is linearised.
    """
    scenario = scenario or frequency.default_scenario()
    bad = [t for t in trims if t not in TRIMS]
    if bad or not trims:
        raise FieldError("trims", ",".join(trims), f"allowed: {', '.join(TRIMS)}", "loops")
    laws = [ctrl_mod.make(c) for c in controllers]
    base = frequency.model_scenario(scenario)
    rows, systems, inertia = [], {}, {}
    for law in laws:
        for trim in trims:
            tk, zk, run_scen = frequency.operating_state(trim, base, law, t_lin)
            J = _jacobians(run_scen, law)(zk, tk, simulator.world_vector(run_scen))
            for i, ch in enumerate(CHANNELS):
                gain, L_in, T_in, design = _inner(J, i, scenario.dt)
                inertia[ch] = 1.0 / J["b"][i, i]
                k_xi, g, kappa = _outer_gain(J, i, run_scen.trajectory, tk)
                gm, pm, wc = _frd_margins(L_in, scenario.dt)
                rows.append(LoopRow(law.name, trim, ch, "inner", gain, _bandwidth(T_in),
                                    design, wc, gm, pm, _stable(T_in), kappa))
                L, rho = _opened(run_scen, law, i, tk, zk, scenario.dt)
                gm, pm, wc = _frd_margins(L, scenario.dt)
                rows.append(LoopRow(law.name, trim, ch, "kinematics", k_xi, wc,
                                    k_xi * g / (1.0 - kappa), wc, gm, pm, rho <= 1.0 + MARGINAL,
                                    kappa))
                systems[(law.name, trim, ch, "inner")] = (L_in, T_in)
                systems[(law.name, trim, ch, "kinematics")] = (L, None)
    lines = disturbance_lines(scenario)
    res = LoopAnalysis(scenario.name, rows, systems, lines, inertia, [], scenario.dt)
    res.warnings = _warnings(res)
    return res


def _warnings(res: LoopAnalysis) -> list:
    out = []
    for law in res.controllers():
        for ch in CHANNELS:
            ratio = res.inner_over_outer(law, ch)
            worst = min(res.trims(), key=lambda t: res.row(law, t, ch, "inner").bandwidth
                        / res.row(law, t, ch, "kinematics").design_bandwidth)
            inner = res.row(law, worst, ch, "inner").bandwidth
            outer = res.row(law, worst, ch, "kinematics").design_bandwidth
            if ratio < RATIO_WARN:
                out.append(f"{law} {ch}: the cascade is inverted: the inner velocity loop's "
                           f"bandwidth ({inner:.3g} rad/s) is below the kinematics loop's "
                           f"design bandwidth ({outer:.3g} rad/s; ratio {ratio:.3g}): the "
                           "velocity follows its command through the ν̇_d feedforward alone, "
                           "and what the model misses is corrected more slowly than the "
                           "kinematics law assumes")
            elif ratio < SEPARATION:
                out.append(f"{law} {ch}: inner/outer bandwidth ratio {ratio:.3g} is below "
                           f"{SEPARATION:g}: the loops are not separated")
            slow = [w for w in res.lines.get(ch, []) if w > inner]
            if slow:
                out.append(f"{law} {ch}: disturbance line(s) "
                           f"{', '.join(f'{w:.3g}' for w in slow)} rad/s above the inner "
                           f"loop's bandwidth ({inner:.3g} rad/s): rejected by the outer "
                           "loops, if at all")
        for r in res.rows:
            if r.controller == law and (not r.stable or r.phase_margin < PM_WARN):
                what = ("unstable as linearised" if not r.stable
                        else f"phase margin {r.phase_margin:.1f} deg < {PM_WARN:g}")
                out.append(f"{law} {r.trim} {r.channel} {r.loop} loop: {what}")
    return out

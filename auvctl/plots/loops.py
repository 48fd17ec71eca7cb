"""Figures of the cascade (:mod:`auvctl.loops`), drawn by python-control: the Bode plot of
each channel's inner velocity loop and of the whole loop opened at its actuator
(``control.bode_plot``), and the inner loops' step responses
(``control.step_response(...).plot()``), each against the kinematics loop's design bandwidth.
"""

from __future__ import annotations

import numpy as np

CHANNEL_STYLE = {"surge": "C0", "pitch": "C1", "yaw": "C2"}
LAW_STYLE = {"diarc": "-", "ismc": "--"}


def _pick(res, trim):
    return trim or res.trims()[-1]


def loops_bode(res, trim: str | None = None, loop: str = "inner", fig=None):
    """``control.bode_plot`` of L (the loop broken at the actuator) per law and channel at
    ``trim`` (default the last analysed); ``loop`` "inner" (ν_d held) or "kinematics" (the
    whole cascade opened at actuator i). Vertical marks: the kinematics loop's design
    bandwidth per channel (dotted) and the disturbance's lines (grey)."""
    import control
    import matplotlib.pyplot as plt
    trim = _pick(res, trim)
    if fig is None:
        fig = plt.figure(figsize=(8.4, 6.0))
    omega = np.logspace(-3, np.log10(0.9 * np.pi / res.dt), 600)   # to near π/dt
    axes = np.array([[fig.add_subplot(2, 1, 1)], [fig.add_subplot(2, 1, 2)]])
    for law in res.controllers():
        for ch in ("surge", "pitch", "yaw"):
            L, _ = res.systems[(law, trim, ch, loop)]
            control.bode_plot(L, omega, dB=True, deg=True, ax=axes,
                              title="", label=f"{law} {ch}", color=CHANNEL_STYLE[ch],
                              linestyle=LAW_STYLE.get(law, ":"))
    ax_m = axes[0, 0]
    ax_m.axhline(0.0, color="k", lw=0.8)
    for ch in ("surge", "pitch", "yaw"):
        w = res.row(res.controllers()[0], trim, ch, "kinematics").design_bandwidth
        ax_m.axvline(w, color=CHANNEL_STYLE[ch], ls=":", lw=1)
    for w in sorted({w for ws in res.lines.values() for w in ws}):
        ax_m.axvline(w, color="0.6", lw=0.8)
    ax_m.legend(fontsize=7, loc="lower left", ncol=2)
    what = ("inner velocity loops L_in = −K_ν·P (ν_d held)" if loop == "inner"
            else "whole loop opened at each actuator")
    ax_m.set_title(f"{what}, {trim} trim; dotted: kinematics design bandwidth, grey: "
                   "disturbance lines (python-control bode_plot)", fontsize=8)
    return fig


def loops_step(res, trim: str | None = None, fig=None, t_end: float = 60.0):
    """``control.step_response(T_in).plot()`` of each law's inner loops at ``trim``: the
    velocity's response to a unit step of ν_d,i, normalised by its DC gain; the
    time constant 1/(design bandwidth) of the kinematics loop marked (dotted)."""
    import control
    import matplotlib.pyplot as plt
    trim = _pick(res, trim)
    if fig is None:
        fig, axes = plt.subplots(1, 3, figsize=(10.0, 3.4), squeeze=False)
    else:
        axes = np.array([fig.subplots(1, 3)])
    t = np.linspace(0.0, t_end, 3001)
    for j, ch in enumerate(("surge", "pitch", "yaw")):
        ax = axes[0, j]
        for law in res.controllers():
            _, T = res.systems[(law, trim, ch, "inner")]
            Tn = T * (1.0 / float(np.real(T.dcgain())))
            resp = control.step_response(Tn, t)
            resp.plot(ax=np.array([[ax]]), color=CHANNEL_STYLE[ch],
                      linestyle=LAW_STYLE.get(law, ":"), label=law, title="")
        tau_kin = 1.0 / res.row(res.controllers()[0], trim, ch, "kinematics").design_bandwidth
        ax.axvline(tau_kin, color="k", ls=":", lw=1)
        ax.set_title(f"{ch}: ν/ν_d step (kinematics 1/bw = {tau_kin:.2f} s dotted)",
                     fontsize=8)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7)
    fig.suptitle(f"Inner velocity loops, {trim} trim (python-control step_response)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def loops_figures(res, trim: str | None = None) -> dict:
    """{stem: callable drawing it}: loops_bode (inner), loops_bode_actuator (the whole
    loop at each actuator), loops_step."""
    return {"loops_bode": lambda: loops_bode(res, trim, "inner"),
            "loops_bode_actuator": lambda: loops_bode(res, trim, "kinematics"),
            "loops_step": lambda: loops_step(res, trim)}

"""Figures of the serial ILC design and its convergence certificate (frequency domain): the
bound per trim and base law, the Nyquist disc, the worst candidate's trial map by
python-control (``control.singular_values_plot``, ``control.nyquist_plot``), model against
data, measured against predicted contraction.

The envelope over the candidate plants (:func:`convergence_bound`, :func:`nyquist_disc`) is
a maximum over arrays, which no python-control plot draws: those two are matplotlib over the
certificate's arrays (which a certificate read back from a file also has). The worst
candidate's map M = Q(I − C·L) is a ``control.FrequencyResponseData``, and python-control
draws it (:func:`singular_values`, :func:`loop_nyquist`; a live certificate only)."""

from __future__ import annotations

import warnings

import numpy as np

from ..conventions import OMEGA_DIST, PATH_AXES

AXIS_STYLE = {"along": "C0", "cross": "C1", "vertical": "C2", "coupled": "k"}
BOUND_LABEL = "|Q|·|1 − L·C| [-]"


def _grid_figure(fig, nrows, ncols, figsize):
    import matplotlib.pyplot as plt
    if fig is None:
        fig, _ = plt.subplots(nrows, ncols, figsize=figsize, squeeze=False)
    return fig


def q_weight(cert, omega=None) -> np.ndarray:
    """Q's weighting in the certificate: the zero-phase (forward-backward) Butterworth Q of
    the certified design, |Q0(e^{jω dt})|², at ``omega`` (rad/s; default the certificate's
    grid). The same filter as the learning law's (:meth:`auvctl.learning.QFilter.response`,
    :func:`auvctl.frequency.q_gain`); computed here from the certificate's ``cutoff_hz``,
    ``order`` and ``dt`` so that drawing needs no model."""
    from scipy.signal import butter, sosfreqz
    w = np.atleast_1d(np.asarray(cert.omega if omega is None else omega, dtype=float))
    sos = butter(int(cert.order), float(cert.cutoff_hz), fs=1.0 / float(cert.dt), output="sos")
    _, h = sosfreqz(sos, worN=w / (2 * np.pi), fs=1.0 / float(cert.dt))
    return np.abs(h) ** 2


def weighted_nyquist(cert, law: str, trim: str) -> np.ndarray:
    """The points the Nyquist figure draws: z = 1 − |Q|·(1 − L_i·C_ii(jω)), shape
    (n_draw, nω, 3). |1 − z| = |Q|·|1 − L_i C_ii| is the certificate's per-axis bound, so a
    curve stays inside the disc |1 − z| < 1 exactly where that bound is below 1."""
    q = q_weight(cert)
    lc = np.asarray(cert.lc[(law, trim)])
    return 1.0 - q[None, :, None] * (1.0 - lc)


def _required(cert) -> float:
    return float(getattr(cert, "required", 1.0) or 1.0)


def convergence_bound(cert, controller: str | None = None, fig=None):
    """Bode-style plot of what the certificate compares with its bound: the worst case over
    the uncertainty set of |Q|·|1 − L_i C_ii(jω)| per axis and σ̄(Q(I − C L)) (black
    dashed), one panel per trim (columns) and base law (rows), against the bound (1, or
    1 − the margin a design asks for; red). Q's weighting |Q| is drawn grey, its cutoff and
    the disturbance line ω0 = 0.3 rad/s (Eqs. 34–35) marked and labelled, and each panel's
    supremum marked: the highest point of the curves is the certificate's ``sup`` there.

    Returns
    -------
    Figure: one Axes per (law, trim), row by row; in each, the lines in the order along,
    cross, vertical, coupled, |Q|, then the bound, ω0 and cutoff lines and the sup marker.
    """
    keys = list(cert.curves)
    laws = [controller] if controller else sorted({k[0] for k in keys})
    trims = list(dict.fromkeys(k[1] for k in keys))
    fig = _grid_figure(fig, len(laws), len(trims),
                       (max(9.0, 4.4 * len(trims)), 3.3 * len(laws) + 1.2))
    axes = np.array(fig.axes).reshape(len(laws), len(trims))
    q = q_weight(cert)
    w_cut = 2 * np.pi * float(cert.cutoff_hz)
    req = _required(cert)
    for r, law in enumerate(laws):
        for c, trim in enumerate(trims):
            ax = axes[r, c]
            b = np.asarray(cert.curves[(law, trim)])
            for a, name in enumerate((*PATH_AXES, "coupled")):
                ax.semilogx(cert.omega, b[:, a], color=AXIS_STYLE[name],
                            ls="--" if name == "coupled" else "-", lw=1.2,
                            label=("coupled σ̄(Q(I − C·L))" if name == "coupled"
                                   else f"{name}: |Q|·|1 − L·C|"))
            ax.semilogx(cert.omega, q, color="0.55", ls=(0, (1, 1.5)), lw=1.0,
                        label="|Q|: Q's weighting (zero-phase Butterworth)")
            ax.axhline(req, color="r", lw=1,
                       label=f"bound {req:g}: the certificate holds below it")
            ax.axvline(OMEGA_DIST, color="0.4", ls=":", lw=1,
                       label=f"ω0 = {OMEGA_DIST:g} rad/s: the disturbance line")
            ax.axvline(w_cut, color="0.4", ls="-.", lw=0.8,
                       label=f"Q cutoff 2π·{cert.cutoff_hz:g} Hz = {w_cut:.3g} rad/s")
            k, a = np.unravel_index(int(np.argmax(b)), b.shape)
            ax.plot([cert.omega[k]], [b[k, a]], "v", color="r" if b[k, a] >= req else "k",
                    ms=6, label="sup over ω and the candidate plants")
            ax.annotate(f"sup {b[k, a]:.3f}", (cert.omega[k], b[k, a]), xytext=(4, 5),
                        textcoords="offset points", fontsize=7)
            ax.set_ylim(0, max(1.15 * req, float(b.max()) * 1.08))
            ax.set_title(f"{law} · {trim}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xlabel("ω [rad/s]")
            ax.set_ylabel(BOUND_LABEL)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=7,
               frameon=False)
    verdict = f"< {req:g}: holds" if cert.sup < req else f"≥ {req:g}: DOES NOT HOLD"
    L = cert.learning_filter if getattr(cert, "learning_filter", "") else f"L = {cert.gains}"
    fig.suptitle(f"ILC convergence certificate: {L}, Q Butterworth order {cert.order} at "
                 f"{cert.cutoff_hz:g} Hz (filtfilt); sup = {cert.sup:.3f} {verdict}",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.1 + 0.03 * (len(labels) > 4), 1, 1))
    return fig


def nyquist_disc(cert, controller: str | None = None, trim: str = "helix", fig=None,
                 ax=None, weighted: bool = True):
    """Nyquist-style plot of the certificate's per-axis test in the complex plane.

    With ``weighted`` (default), every belief's z(jω) = 1 − |Q|·(1 − L_i·C_ii(jω)) is drawn
    against the disc |1 − z| < 1 (the bound; 1 − the margin for a design): |1 − z| is
    exactly the certified |Q|·|1 − L_i C_ii|, so the curves stay inside the disc when the
    certificate's per-axis bounds hold, and every curve ends at the centre z = 1 where Q
    has cut it off. ``weighted=False`` draws the raw L_i·C_ii(jω) (no Q), which may leave
    the disc at frequencies Q suppresses. Dots: ω0 = 0.3 rad/s, the disturbance line.
    """
    import matplotlib.pyplot as plt

    laws = [controller] if controller else sorted({k[0] for k in cert.lc})
    if ax is None:
        if fig is None:
            fig, axs = plt.subplots(1, len(laws), figsize=(4.9 * len(laws), 5.2),
                                    squeeze=False)
            axs = axs[0]
        else:
            axs = fig.axes
    else:
        axs, fig = [ax], ax.figure
    i0 = int(np.argmin(np.abs(cert.omega - OMEGA_DIST)))
    th = np.linspace(0, 2 * np.pi, 200)
    req = _required(cert)
    for ax_, law in zip(axs, laws, strict=False):
        z = weighted_nyquist(cert, law, trim) if weighted else np.asarray(cert.lc[(law, trim)])
        ax_.fill(1 + req * np.cos(th), req * np.sin(th), color="0.92", zorder=0)
        ax_.plot(1 + req * np.cos(th), req * np.sin(th), color="r", lw=1,
                 label=(f"|1 − z| = {req:g}: the bound" if weighted
                        else "|1 − z| = 1 (no Q)"))
        for a, name in enumerate(PATH_AXES):
            for d in range(z.shape[0]):
                ax_.plot(z[d, :, a].real, z[d, :, a].imag, color=AXIS_STYLE[name], lw=0.7,
                         alpha=0.7, label=f"{name}, every belief" if d == 0 else None)
        for a, name in enumerate(PATH_AXES):
            ax_.plot(z[:, i0, a].real, z[:, i0, a].imag, "o", ms=3, color=AXIS_STYLE[name],
                     label=f"dots: ω0 = {OMEGA_DIST:g} rad/s (disturbance line)"
                     if a == 0 else None)
        ax_.plot([1], [0], "k+", label="z = 1: centre (|Q| → 0)" if weighted else "1")
        ax_.set_aspect("equal", adjustable="datalim")
        sym = "1 − |Q|·(1 − L·C)" if weighted else "L·C"
        ax_.set_xlabel(f"Re {sym} [-]")
        ax_.set_ylabel(f"Im {sym} [-]")
        worst = max(float(np.max(np.abs(1.0 - z[..., a]))) for a in range(3))
        what = ("inside the disc ⇔ |Q|·|1 − L·C| < the bound" if weighted
                else "raw L·C without Q's weighting")
        ax_.set_title(f"{law} · {trim}: z = {sym}\n{what}; max |1 − z| = {worst:.3f}",
                      fontsize=8)
        ax_.grid(True, alpha=0.3)
        ax_.legend(fontsize=6.5, loc="upper right")
    fig.tight_layout()
    return fig


def _maps(cert, where: str) -> dict:
    from ..errors import FieldError
    maps = getattr(cert, "maps", None) or {}
    if not maps:
        raise FieldError("cert", "a certificate without loop maps", "was read back from a "
                         "file (the maps are not saved): compute it (auvctl.frequency.certify "
                         "or auvctl ilc-check) to draw this figure", where)
    return maps


def singular_values(cert, fig=None):
    """σ of the worst candidate's trial map M = Q(I − C·L) per base law and trim, drawn by
    ``control.singular_values_plot`` (which computes them from the FRD), against the bound
    (red; 1, or 1 − a design's margin) with the coupled row's margin marked at its peak."""
    import control
    import matplotlib.pyplot as plt
    maps = _maps(cert, "singular_values")
    if fig is None:
        fig = plt.figure(figsize=(8.4, 4.8))
    ax = fig.axes[0] if fig.axes else fig.add_subplot(111)
    req = _required(cert)
    for k, ((law, trim), (label, M)) in enumerate(maps.items()):
        # the singular values first: python-control 0.10 takes an FRD given to
        # singular_values_plot for singular-value data already (it would draw |M[:, 0]|)
        sv = control.singular_values_response(M, M.omega)
        with warnings.catch_warnings():      # σ as complex data with a zero imaginary part
            warnings.filterwarnings("ignore", "data has non-zero imaginary", UserWarning)
            control.singular_values_plot(sv, ax=ax, dB=False, color=f"C{k}",
                                         label=f"{law} · {trim} (worst plant: {label})",
                                         title="")
    ax.axhline(req, color="r", lw=1, label=f"bound {req:g} on σ̄")
    coupled = [e for e in cert.entries if e["axis"] == "coupled"
               and e.get("check", "contraction") == "contraction" and e["trim"] != "measured"]
    if coupled:
        e = max(coupled, key=lambda e: e["sup"])
        ax.plot([e["omega_peak"]], [e["sup"]], "v", color="r" if e["sup"] >= req else "k")
        ax.annotate(f"σ̄ sup {e['sup']:.3f} (margin {req - e['sup']:+.3f}), "
                    f"{e['controller']} · {e['trim']}", (e["omega_peak"], e["sup"]),
                    xytext=(6, 6), textcoords="offset points", fontsize=7)
    ax.set_xlabel("ω [rad/s]")
    ax.set_ylabel("σ(Q(I − C·L)) [-]")
    top = max([req] + [float(np.max(np.abs(M.frdata))) for _, M in maps.values()])
    ax.set_ylim(1e-4, 2.0 * top)             # Q's stop band falls to 1e-80: not of interest
    ax.set_title("Singular values of the trial map Q(I − C·L), worst candidate plant per "
                 "trim (python-control)\nthe coupled certificate holds where σ̄ < bound",
                 fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    seen = dict(zip(labels, handles, strict=True))        # one entry per system
    ax.legend(seen.values(), seen.keys(), fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def loop_nyquist(cert, controller: str | None = None, trim: str = "helix", fig=None):
    """The worst candidate's per-axis trial map as G_i = M_ii − 1 (M = Q(I − C·L)), drawn by
    ``control.nyquist_plot`` (positive frequencies): |G_i + 1| = |Q|·|1 − (C L)_ii|, so the
    per-axis certificate holds where the curve stays inside the disc of radius bound around
    the critical point −1 (drawn red)."""
    import control
    import matplotlib.pyplot as plt
    maps = _maps(cert, "loop_nyquist")
    laws = [controller] if controller else sorted({k[0] for k in maps})
    if fig is None:
        fig, axs = plt.subplots(1, len(laws), figsize=(5.2 * len(laws), 5.0), squeeze=False)
        axs = axs[0]
    else:
        axs = fig.axes
    req = _required(cert)
    th = np.linspace(0, 2 * np.pi, 200)
    for ax, law in zip(axs, laws, strict=False):
        label, M = maps[(law, trim)]
        systems = []
        for a, name in enumerate(PATH_AXES):
            G = M[a, a] - 1.0
            G.name = name
            systems.append(G)
        control.nyquist_plot(systems, ax=ax, mirror_style=False, warn_encirclements=False,
                             warn_nyquist=False, title="",
                             color=[AXIS_STYLE[n] for n in PATH_AXES][0])
        for line, name in zip([ln for ln in ax.get_lines() if ln.get_label() in PATH_AXES],
                              PATH_AXES, strict=False):
            line.set_color(AXIS_STYLE[name])
        ax.fill(-1 + req * np.cos(th), req * np.sin(th), color="0.92", zorder=0)
        ax.plot(-1 + req * np.cos(th), req * np.sin(th), color="r", lw=1,
                label=f"|G + 1| = {req:g}: the bound")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{law} · {trim}, worst plant {label}:\nG = Q(1 − L·C) − 1 "
                     "(python-control nyquist_plot); inside the disc ⇔ bound holds",
                     fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def loop_bode(cert, controller: str | None = None, trim: str = "helix", fig=None):
    """Bode plot, by ``control.bode_plot``, of the worst candidate's per-axis trial map
    M_ii = Q(1 − (C L)_ii) (M = Q(I − C·L)): the magnitude is the per-axis bound, drawn
    against the bound (red) with its margin at the peak; the phase says where the learned
    correction turns against the error."""
    import control
    import matplotlib.pyplot as plt
    maps = _maps(cert, "loop_bode")
    law = controller or sorted({k[0] for k in maps})[0]
    label, M = maps[(law, trim)]
    if fig is None:
        fig = plt.figure(figsize=(7.6, 5.6))
    systems = []
    for a, name in enumerate(PATH_AXES):
        G = M[a, a]
        G.name = name
        systems.append(G)
    cp = control.bode_plot(systems, dB=False, deg=True, title="", label=list(PATH_AXES),
                           color=None)
    ax_m, ax_p = cp.axes[0, 0], cp.axes[1, 0]
    for line, name in zip(ax_m.get_lines(), PATH_AXES, strict=False):
        line.set_color(AXIS_STYLE[name])
    for line, name in zip(ax_p.get_lines(), PATH_AXES, strict=False):
        line.set_color(AXIS_STYLE[name])
    req = _required(cert)
    ax_m.axhline(req, color="r", lw=1, label=f"bound {req:g}")
    mags = np.array([np.abs(M.frdata[a, a]) for a in range(3)])
    a, k = np.unravel_index(int(np.argmax(mags)), mags.shape)
    ax_m.plot([M.omega[k]], [mags[a, k]], "v", color="r" if mags[a, k] >= req else "k")
    ax_m.annotate(f"sup {mags[a, k]:.3f} ({PATH_AXES[a]}), margin {req - mags[a, k]:+.3f}",
                  (M.omega[k], mags[a, k]), xytext=(6, 6), textcoords="offset points",
                  fontsize=7)
    ax_m.set_ylim(1e-4, 2.0 * max(req, float(mags.max())))
    ax_m.legend(fontsize=7, loc="lower left")
    ax_m.set_title(f"{law} · {trim}, worst plant {label}: M_ii = Q(1 − L·C)_ii "
                   "(python-control bode_plot)", fontsize=9)
    return cp.figure


def model_vs_data(lin, frd, fig=None):
    """Diagonal of C(jω): the linearised model (lines) against the empirical FRD (dots)."""
    fig = _grid_figure(fig, 2, 1, (6.4, 5.2))
    ax_m, ax_p = fig.axes[:2]
    w = np.asarray(frd.omega)
    H = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp)
    wm = np.geomspace(w[0], w[-1], 200)
    Cm = lin.response(wm)
    for a, name in enumerate(PATH_AXES):
        col = AXIS_STYLE[name]
        ax_m.semilogx(wm, np.abs(Cm[:, a, a]), color=col, label=f"{name} model")
        ax_m.semilogx(w, np.abs(H[a, a]), "o", ms=3, color=col, label=f"{name} data")
        ax_p.semilogx(wm, np.degrees(np.angle(Cm[:, a, a])), color=col)
        ax_p.semilogx(w, np.degrees(np.angle(H[a, a])), "o", ms=3, color=col)
    ax_m.set_ylabel("|C_ii| [-]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("ω [rad/s]")
    ax_m.set_title(f"{lin.controller} · {lin.trim}: model vs data", fontsize=9)
    ax_m.legend(fontsize=7, ncol=2)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def contraction(results: list, fig=None):
    """Measured against predicted per-trial contraction at ω0 = 0.3 rad/s (the disturbance
    line), per law and axis."""
    fig = _grid_figure(fig, 1, len(results), (4.4 * len(results), 3.4))
    for ax, res in zip(fig.axes, results, strict=False):
        meas, pred = np.asarray(res["measured"]), np.asarray(res["predicted"])
        j = np.arange(1, meas.shape[0] + 1)
        for a, name in enumerate(PATH_AXES):
            ax.plot(j, pred[:, a], "-", color=AXIS_STYLE[name], label=f"{name} predicted")
            ax.plot(j, meas[:, a], "o", color=AXIS_STYLE[name], label=f"{name} measured")
        ax.set_xticks(j, [f"{k + 1}/{k}" for k in j])
        ax.set_xlabel("trial ratio j+1 / j")
        ax.set_ylabel(f"|ê({OMEGA_DIST:g} rad/s)| ratio [-]")
        ax.set_ylim(0, 1)
        ax.set_title(f"{res['controller']}", fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig

"""Figures of the serial ILC design and its convergence certificate (frequency domain): the
bound per trim and base law, the Nyquist disc, model against data, measured against predicted
contraction."""

from __future__ import annotations

import numpy as np

from ..conventions import OMEGA_DIST, PATH_AXES

AXIS_STYLE = {"along": "C0", "cross": "C1", "vertical": "C2", "coupled": "k"}


def _grid_figure(fig, nrows, ncols, figsize):
    import matplotlib.pyplot as plt
    if fig is None:
        fig, _ = plt.subplots(nrows, ncols, figsize=figsize, squeeze=False)
    return fig


def convergence_bound(cert, controller: str | None = None, fig=None):
    """Bode-style plot: worst case over the uncertainty set of |Q|·|1 − L_i C_ii(jω)| per axis
    and σ̄(Q(I − L C)) (black), one panel per trim (columns) and base law (rows); the line at
    1 and the disturbance line ω0 = 0.3 rad/s marked."""
    keys = list(cert.curves)
    laws = [controller] if controller else sorted({k[0] for k in keys})
    trims = list(dict.fromkeys(k[1] for k in keys))
    fig = _grid_figure(fig, len(laws), len(trims), (4.2 * len(trims), 3.2 * len(laws)))
    axes = np.array(fig.axes).reshape(len(laws), len(trims))
    for r, law in enumerate(laws):
        for c, trim in enumerate(trims):
            ax = axes[r, c]
            b = cert.curves[(law, trim)]
            for a, name in enumerate((*PATH_AXES, "coupled")):
                ax.semilogx(cert.omega, b[:, a], color=AXIS_STYLE[name],
                            ls="--" if name == "coupled" else "-", lw=1.2, label=name)
            ax.axhline(1.0, color="r", lw=1)
            ax.axvline(OMEGA_DIST, color="0.5", ls=":", lw=1)
            ax.set_ylim(0, max(1.15, float(b.max()) * 1.05))
            ax.set_title(f"{law} · {trim}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            if r == len(laws) - 1:
                ax.set_xlabel("ω (rad/s)")
            if c == 0:
                ax.set_ylabel("|Q|·|1 − L·C|")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Serial ILC bound: L = {cert.gains}, Butterworth {cert.order}, "
                 f"{cert.cutoff_hz:g} Hz (filtfilt); sup = {cert.sup:.3f}", fontsize=10)
    fig.tight_layout()
    return fig


def nyquist_disc(cert, controller: str | None = None, trim: str = "helix", fig=None,
                 ax=None):
    """Nyquist-style plot of L_i·C_ii(jω) for every belief of the set against the disc
    |1 − z| < 1 (inside: |1 − L·C| < 1 without any Q); ω0 = 0.3 rad/s marked."""
    import matplotlib.pyplot as plt

    laws = [controller] if controller else sorted({k[0] for k in cert.lc})
    if ax is None:
        if fig is None:
            fig, axs = plt.subplots(1, len(laws), figsize=(4.6 * len(laws), 4.4), squeeze=False)
            axs = axs[0]
        else:
            axs = fig.axes
    else:
        axs, fig = [ax], ax.figure
    i0 = int(np.argmin(np.abs(cert.omega - OMEGA_DIST)))
    th = np.linspace(0, 2 * np.pi, 200)
    for ax_, law in zip(axs, laws, strict=False):
        lc = cert.lc[(law, trim)]                          # (n_draw, nω, 3)
        ax_.fill(1 + np.cos(th), np.sin(th), color="0.9", zorder=0)
        ax_.plot(1 + np.cos(th), np.sin(th), color="r", lw=1)
        for a, name in enumerate(PATH_AXES):
            for d in range(lc.shape[0]):
                ax_.plot(lc[d, :, a].real, lc[d, :, a].imag, color=AXIS_STYLE[name], lw=0.7,
                         alpha=0.6, label=name if d == 0 else None)
            ax_.plot(lc[:, i0, a].real, lc[:, i0, a].imag, "o", ms=3, color=AXIS_STYLE[name])
        ax_.plot([1], [0], "k+")
        ax_.set_aspect("equal")
        ax_.set_xlabel("Re L·C")
        ax_.set_ylabel("Im L·C")
        ax_.set_title(f"{law} · {trim}: L·C(jω) and |1 − z| < 1 (dots: 0.3 rad/s)", fontsize=8)
        ax_.grid(True, alpha=0.3)
        ax_.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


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
    ax_m.set_ylabel("|C_ii|")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("ω (rad/s)")
    ax_m.set_title(f"{lin.controller} · {lin.trim}: model vs data", fontsize=9)
    ax_m.legend(fontsize=7, ncol=2)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def contraction(results: list, fig=None):
    """Measured against predicted per-trial contraction at 0.3 rad/s, per law and axis."""
    fig = _grid_figure(fig, 1, len(results), (4.4 * len(results), 3.4))
    for ax, res in zip(fig.axes, results, strict=False):
        meas, pred = np.asarray(res["measured"]), np.asarray(res["predicted"])
        j = np.arange(1, meas.shape[0] + 1)
        for a, name in enumerate(PATH_AXES):
            ax.plot(j, pred[:, a], "-", color=AXIS_STYLE[name], label=f"{name} predicted")
            ax.plot(j, meas[:, a], "o", color=AXIS_STYLE[name], label=f"{name} measured")
        ax.set_xticks(j, [f"{k + 1}/{k}" for k in j])
        ax.set_xlabel("trial ratio j+1 / j")
        ax.set_ylabel("|ê(0.3 rad/s)| ratio")
        ax.set_ylim(0, 1)
        ax.set_title(f"{res['controller']}", fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig

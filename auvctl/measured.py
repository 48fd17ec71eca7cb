"""What recorded learning trials measure: the model's error on the trial map.

Between trials j and j+1 of a repeating task the reference and the repeating part of the
disturbance are the same, so the change of the path-frame error is the loop's response to
the change of the learned shift (Eq. 5's η_ILC):

    Δe_j = e_{j+1} − e_j = C_true · ΔU_j + w_j,        ΔU_j = U_{j+1} − U_j,

w_j what does not repeat (and, for DIARC, the change of its estimates between the trials).
The residual of the belief model's 3×3 map C (the frozen linearisation the certificate
uses),

    r_j(ω) = Δe_j(ω) − C(jω) ΔU_j(ω),

is what the model fails to predict: the coupling is the model's own, so it does not leak
into an axis' estimate as it would in a per-axis ratio Δe_i/ΔU_i. At the frequencies the
trials excite (the learned change carries at least :data:`POWER_MIN` of its strongest line's
power on that axis, and the coherence of ΔU_i with Δe_i is at least :data:`COHERENCE_MIN`)
the relative model error of axis i is

    ρ_i(ω) = |r_i(ω)| / (|ΔU_i(ω)| · |C_ii(jω)|),

and of the coupled map ρ_c(ω) = ‖r(ω)‖ / (‖ΔU(ω)‖ · σ̄(C(jω))) where ‖ΔU‖² carries
:data:`POWER_MIN` of its peak. The data term of the
certificate (:func:`auvctl.frequency.certificate` with ``data``) takes the largest ρ over
the excited frequencies and the recorded pairs of trials and applies it at every frequency:
|ΔC_ii(jω)| ≤ ρ_i·|C_ii(jω)|. That is an assumption where the trials did not excite the loop
(between and above the disturbance lines): the model is taken to be no worse there, in
relative terms, than where it was measured. With three trials or more the pairs (0, 1),
(1, 2), … are all measured, so the change of the trial map from one pair to the next (DIARC's
adaptation) is inside the bound; with two, the certificate is for the loop as recorded.

Spectra: one Hann-windowed FFT of each whole trial (a trial of 1000 s resolves 1 mHz, the
disturbance lines are 15 and 45 mHz); coherence by Welch (``scipy.signal.coherence``,
segments of :data:`SEGMENT_S`). The measured per-trial contraction is the ratio of the
learned change of successive pairs at its strongest line, |ΔU_{j+1}| / |ΔU_j| per axis —
what Q(1 − L C_true) did to it in one trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .conventions import PATH_AXES as AXES
from .errors import FieldError

__all__ = ["Record", "ModelError", "record", "model_error", "describe", "error_spectrum",
           "POWER_MIN",
           "COHERENCE_MIN", "SEGMENT_S", "MIN_TRIALS"]

POWER_MIN = 1e-3        # a bin counts as excited above this fraction of the first pair's
                        # strongest line (30 dB): below it the window's leakage and what does
                        # not repeat between trials, not the loop, set the ratio
COHERENCE_MIN = 0.5     # and where γ²(ΔU_i, Δe_i) is at least this
SEGMENT_S = 200.0       # s per Welch segment of the coherence (5 mHz, 9 segments in 1000 s)
MIN_TRIALS = 2


@dataclass(frozen=True)
class Record:
    """Recorded learning trials, validated: ``t`` (n,), ``shifts`` and ``errors`` one (n, 3)
    array per trial (the learned shift each trial ran with, the path-frame error η_1e),
    ``next_shift`` the shift learned for the trial after the last (or None), the base law's
    name and the trial numbers."""

    t: np.ndarray
    shifts: list
    errors: list
    next_shift: np.ndarray | None
    base: str
    trials: tuple
    source: str = ""

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))


def record(learning, trials: int = MIN_TRIALS, source: str = "", field_name: str = "data"
           ) -> Record:
    """The first ``trials`` recorded trials of a learning run — an
    :class:`~auvctl.learning.ILCResult` or a saved one (:func:`auvctl.files.read_case`'s
    ``learning``): ``.trials`` (with ``.t`` and ``.errors``), ``.inputs`` (the shift each
    trial ran with), ``.feedforward`` (the next trial's shift) and ``.base``. Errors name
    ``field_name`` (the CLI's ``--data``)."""
    have = list(getattr(learning, "trials", None) or [])
    inputs = list(getattr(learning, "inputs", None) or [])
    if trials < MIN_TRIALS:
        raise FieldError("data_trials", trials, f"must be at least {MIN_TRIALS}: the model "
                         "error is measured between two trials")
    if len(have) < trials or len(inputs) < trials:
        raise FieldError(field_name, source or f"{len(have)} trial(s)",
                         f"holds {len(have)} learning trial(s) with their learned shift; "
                         f"{trials} are needed (trial 0 and trial 1 at least: run "
                         "simulate --controller larc --iterations 1 or more)")
    its = [getattr(r, "iteration", k) for k, r in enumerate(have[:trials])]
    if any(it is not None and int(it) != k for k, it in enumerate(its)):
        raise FieldError(field_name, source, f"holds trials {its}, not the consecutive trials "
                         f"0..{trials - 1} the model error is measured between (keep them: "
                         "simulate --keep-trials all)")
    t = np.asarray(have[0].t, dtype=float)
    shifts, errors = [], []
    for k in range(trials):
        tk = np.asarray(have[k].t, dtype=float)
        e = np.asarray(have[k].errors, dtype=float)
        u = np.asarray(inputs[k], dtype=float)
        if tk.shape != t.shape or not np.allclose(tk, t):
            raise FieldError(field_name, source, f"trial {k} is stored at other times than "
                             "trial 0; the trials must share one time grid")
        if e.ndim != 2 or u.ndim != 2 or e.shape[1] < 3 or u.shape[1] < 3 or \
                len(e) != len(t) or len(u) != len(t):
            raise FieldError(field_name, source, f"trial {k}: shift {u.shape} and errors "
                             f"{e.shape} do not match its {len(t)} times")
        if not (np.all(np.isfinite(e[:, :3])) and np.all(np.isfinite(u[:, :3]))):
            raise FieldError(field_name, source, f"trial {k} holds non-finite samples (a "
                             "diverged trial measures nothing)")
        shifts.append(u[:, :3])
        errors.append(e[:, :3])
    if len(t) < 16 or not np.all(np.diff(t) > 0):
        raise FieldError(field_name, source, f"the trials hold {len(t)} sample(s) at times "
                         "that do not increase; 16 or more are needed")
    nxt = getattr(learning, "feedforward", None)
    nxt = None if nxt is None else np.asarray(nxt, dtype=float)
    if len(have) > trials:                      # the next trial ran: its shift is recorded
        nxt = np.asarray(inputs[trials], dtype=float)
    if nxt is not None and (nxt.ndim != 2 or len(nxt) != len(t) or nxt.shape[1] < 3
                            or not np.all(np.isfinite(nxt[:, :3]))):
        nxt = None
    return Record(t=t, shifts=shifts, errors=errors,
                  next_shift=None if nxt is None else nxt[:, :3],
                  base=str(getattr(learning, "base", "") or ""),
                  trials=tuple(range(trials)), source=source)


@dataclass(frozen=True)
class ModelError:
    """The measured model error of :func:`model_error` (module docstring).

    ``rho`` (3,) and ``rho_coupled``: the largest relative error over the excited
    frequencies and the pairs; ``omega`` (nω,) the FFT bins below the records' Nyquist
    frequency; per pair ``rel`` (n_pairs, nω, 4) ρ_i and ρ_c (NaN where not excited),
    ``coherence`` (n_pairs, nω, 3), ``excited`` (n_pairs, nω, 3); ``C_data`` (n_pairs, nω,
    3) the measured diagonal C_ii + r_i/ΔU_i at the excited bins (NaN elsewhere);
    ``trial0`` trial 0's error spectrum (:func:`error_spectrum`); ``info["floor"]`` per
    axis the part of the error that does not repeat (Δe of the first pair at the bins the
    shift did not excite, /√2), relative to trial 0's error — below it the trials cannot
    tell a rise;
    ``contraction`` per pair and axis |ΔU_{j+1}|/|ΔU_j| at ΔU_j's strongest line (with the
    line's ω), None where the next shift is not recorded; ``drift`` the largest change of
    ρ_i between successive pairs at bins both excite (None with one pair); ``trim`` the
    linearisation the data were compared with.
    """

    omega: np.ndarray
    pairs: tuple
    rel: np.ndarray
    coherence: np.ndarray
    excited: np.ndarray
    C_data: np.ndarray
    rho: np.ndarray
    rho_coupled: float
    contraction: list
    drift: float | None
    trim: str
    base: str
    dt: float
    source: str = ""
    info: dict = field(default_factory=dict)
    trial0: tuple = field(default=(), repr=False)     # error_spectrum of trial 0

    @property
    def n_excited(self) -> list:
        return [int(self.excited[..., a].any(axis=0).sum()) for a in range(3)]

    def band(self, axis: int) -> tuple:
        """(lowest, highest) excited ω of an axis over the pairs (NaN when none)."""
        m = self.excited[..., axis].any(axis=0)
        return (float(self.omega[m].min()), float(self.omega[m].max())) if m.any() else (
            math.nan, math.nan)

    def frd(self, pair: int = 0):
        """``control.FrequencyResponseData`` of the measured diagonal of one pair at the bins
        all three axes excite (3×3, off-diagonal zero: they come from the model)."""
        import control
        m = self.excited[pair].all(axis=1)
        H = np.zeros((3, 3, int(m.sum())), dtype=complex)
        for i in range(3):
            H[i, i] = self.C_data[pair, m, i]
        return control.frd(H, self.omega[m], name=f"C_data_{self.base}_{pair}")

    def to_dict(self) -> dict:
        return {"source": self.source, "base": self.base, "trim": self.trim,
                "pairs": [list(p) for p in self.pairs], "dt": self.dt,
                "rho": dict(zip(AXES, map(float, self.rho), strict=True)),
                "rho_coupled": float(self.rho_coupled),
                "excited_bins": dict(zip(AXES, self.n_excited, strict=True)),
                "band_rad_s": {a: list(self.band(i)) for i, a in enumerate(AXES)},
                "coherence_min_excited": _min_or_nan(self.coherence, self.excited),
                "drift": self.drift, "contraction": self.contraction,
                "thresholds": {"power_min": POWER_MIN, "coherence_min": COHERENCE_MIN,
                               "segment_s": SEGMENT_S}, **self.info}

    def format(self) -> str:
        return describe(self.to_dict())


def describe(d: dict) -> str:
    """The lines a certificate prints for a measured model error (:meth:`ModelError.to_dict`,
    as saved in certificate.json)."""
    pairs = ", ".join(f"{a}–{b}" for a, b in d["pairs"])
    rho = d["rho"]
    lines = [f"model error measured from {d.get('source') or 'recorded trials'} (trials "
             f"{pairs}, {d['base']}, against the {d['trim']} linearisation of the belief): ρ "
             + ", ".join(f"{a} {rho[a]:.3f}" for a in AXES)
             + f", coupled {d['rho_coupled']:.3f} (|ΔC| ≤ ρ·|C|)"]
    bands = ", ".join(f"{a} {d['excited_bins'][a]} bins {lo:.3g}–{hi:.3g}"
                      for a, (lo, hi) in ((a, d["band_rad_s"][a]) for a in AXES))
    lines.append(f"  excited (ω rad/s): {bands}; coherence ≥ {d['coherence_min_excited']:.2f} "
                 "there; elsewhere the largest ρ is assumed")
    if d.get("floor"):
        lines.append("  what does not repeat between trials 0 and 1 (Δe where the shift did not "
                     "change), relative to trial 0: " + ", ".join(
                         f"{a} {d['floor'][a]:.3f}" for a in AXES))
    if d.get("drift") is None:
        lines.append("  one pair of trials: the change of the trial map between trials is not "
                     "measured (the certificate is for the loop as recorded; --data-trials 3 "
                     "measures it)")
    else:
        lines.append(f"  change of ρ between pairs: up to {d['drift']:.3f} (inside the bound: "
                     "the largest ρ over the pairs is kept)")
    for (j, k), c in zip(d["pairs"], d["contraction"], strict=True):
        if c is not None:
            lines.append(f"  measured per-trial contraction of the recorded learning (its own "
                         f"L and Q), {j}→{k}→{k + 1}, |ΔU_(j+1)| / |ΔU_j| at the strongest "
                         "line: " + ", ".join(
                             f"{a} {v['ratio']:.3f} @ {v['omega']:.3g}"
                             for a, v in zip(AXES, c, strict=True)))
    return "\n".join(lines)


def _min_or_nan(x, m) -> float:
    return float(np.min(x[m])) if np.any(m) else math.nan


def _spectra(x: np.ndarray, window: np.ndarray) -> np.ndarray:
    return np.fft.rfft((x - x.mean(axis=0)) * window[:, None], axis=0)


def model_error(rec: Record, C_model, trim: str = "", omega_max: float | None = None
                ) -> ModelError:
    """The relative model error of the belief map ``C_model`` (a function ω → (nω, 3, 3),
    e.g. :meth:`auvctl.frequency.Linearization.response`) measured by the recorded trials
    ``rec`` (module docstring). ``omega_max``: highest frequency kept (default: the records'
    Nyquist frequency)."""
    dt, n = rec.dt, len(rec.t)
    w = np.hanning(n)
    omega_all = 2 * math.pi * np.fft.rfftfreq(n, dt)
    keep = omega_all > 0
    if omega_max is not None:
        keep &= omega_all <= omega_max
    omega = omega_all[keep]
    shifts = list(rec.shifts) + ([rec.next_shift] if rec.next_shift is not None else [])
    dU = [_spectra(shifts[j + 1] - shifts[j], w)[keep] for j in range(len(shifts) - 1)]
    pairs = tuple((j, j + 1) for j in range(len(rec.errors) - 1))
    ref_peak = None
    rel, coh, exc, cdata = [], [], [], []
    floor = None
    C_at = {}                                      # C at the bins any pair excites
    for j, _ in enumerate(pairs):
        du = dU[j]
        de_t = rec.errors[j + 1] - rec.errors[j]
        de = _spectra(de_t, w)[keep]
        if not np.any(np.abs(du) > 0):
            raise FieldError("data", rec.source, f"trials {j} and {j + 1} ran with the same "
                             "learned shift: nothing was learned between them, so they "
                             "measure nothing")
        power = np.concatenate([np.abs(du) ** 2, (np.abs(du) ** 2).sum(axis=1)[:, None]], 1)
        ref_peak = power.max(axis=0) if ref_peak is None else ref_peak
        g = _coherence(shifts[j + 1] - shifts[j], de_t, omega, dt)
        strong = power >= POWER_MIN * np.maximum(ref_peak, 1e-300)    # per axis and in total
        ex = strong[:, :3] & (g >= COHERENCE_MIN)
        idx = np.flatnonzero(ex.any(axis=1))
        need = [k for k in idx if k not in C_at]
        if need:
            for k, c in zip(need, np.asarray(C_model(omega[need])), strict=True):
                C_at[k] = c
        r_j = np.full((omega.size, 4), np.nan)
        cd = np.full((omega.size, 3), np.nan, dtype=complex)
        for k in idx:
            C = C_at[k]
            r = de[k] - C @ du[k]
            diag = np.diag(C)
            for a in np.flatnonzero(ex[k]):
                r_j[k, a] = abs(r[a]) / (abs(du[k, a]) * abs(diag[a]))
                cd[k, a] = diag[a] + r[a] / du[k, a]
            if strong[k, 3]:                 # the coupled ratio where ‖ΔU‖ is strong
                sv = np.linalg.svd(C, compute_uv=False)[0]
                r_j[k, 3] = np.linalg.norm(r) / (np.linalg.norm(du[k]) * sv)
        if floor is None:          # what does not repeat: Δe where ΔU is not excited
            e0 = _spectra(rec.errors[0], w)[keep]
            quiet = ~strong[:, :3]
            floor = np.sqrt(0.5 * (np.abs(de) ** 2 * quiet).sum(axis=0)
                            / np.maximum((np.abs(e0) ** 2).sum(axis=0), 1e-300))
        rel.append(r_j)
        coh.append(g)
        exc.append(ex)
        cdata.append(cd)
    rel, exc = np.array(rel), np.array(exc)
    empty = [a for a in range(3) if not exc[..., a].any()]
    if empty:
        raise FieldError("data", rec.source, "the recorded trials do not excite the "
                         f"{', '.join(AXES[a] for a in empty)} axis anywhere (the learned "
                         f"shift's change carries no line {POWER_MIN:g} of its peak power "
                         f"with coherence ≥ {COHERENCE_MIN:g}): they measure no model error")
    rho = np.array([np.nanmax(rel[..., a]) for a in range(3)])
    drift = None
    if len(pairs) > 1:
        both = exc[1:] & exc[:-1]
        d = np.abs(np.diff(rel[..., :3], axis=0))
        drift = float(np.max(d[both])) if both.any() else math.nan
    return ModelError(omega=omega, pairs=pairs, rel=rel, coherence=np.array(coh),
                      excited=exc, C_data=np.array(cdata), rho=rho,
                      rho_coupled=float(np.nanmax(rel[..., 3])),
                      contraction=_contraction(dU, omega, len(pairs)), drift=drift,
                      trim=trim, base=rec.base, dt=dt, source=rec.source,
                      info={"trials": list(rec.trials), "n_samples": n,
                            "floor": dict(zip(AXES, map(float, floor), strict=True))},
                      trial0=error_spectrum(rec.t, rec.errors[0]))


SPECTRUM_MIN = 1e-4     # bins of the trial-0 error below this fraction of its peak power
                        # are left out of the monotone check's weights (≤ 0.01 % of it)


def error_spectrum(t, errors, omega_max: float | None = None) -> tuple:
    """(ω (nk,), W (nk, 3)): the power |E(ω)|² per axis of an error record (Hann window,
    mean removed) at the bins that carry at least :data:`SPECTRUM_MIN` of an axis' peak —
    the weights with which the certificate's monotone check sums the predicted error of
    each trial (Parseval)."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(errors, dtype=float)[:, :3]
    dt = float(np.median(np.diff(t)))
    E = _spectra(e, np.hanning(len(t)))
    omega = 2 * math.pi * np.fft.rfftfreq(len(t), dt)
    W = np.abs(E) ** 2
    keep = (omega > 0) & (W >= SPECTRUM_MIN * W.max(axis=0, keepdims=True)).any(axis=1)
    if omega_max is not None:
        keep &= omega <= omega_max
    return omega[keep], W[keep]


def _coherence(du: np.ndarray, de: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """γ²(ΔU_i, Δe_i) per axis on ``omega`` (nearest Welch bin)."""
    nper = min(len(du), max(16, int(round(SEGMENT_S / dt))))
    f, g = signal.coherence(du, de, fs=1.0 / dt, nperseg=nper, axis=0)
    idx = np.clip(np.searchsorted(2 * math.pi * f, omega), 0, len(f) - 1)
    return np.nan_to_num(g[idx], nan=0.0)


def _contraction(dU: list, omega: np.ndarray, n_pairs: int) -> list:
    """Per pair j with ΔU_{j+1} recorded: [{ratio, omega}] per axis at ΔU_j's strongest
    line; None for the last pair when the next shift is not recorded."""
    out = []
    for j in range(n_pairs):
        if j + 1 >= len(dU):
            out.append(None)
            continue
        row = []
        for a in range(3):
            k = int(np.argmax(np.abs(dU[j][:, a])))
            row.append({"ratio": float(abs(dU[j + 1][k, a]) / abs(dU[j][k, a])),
                        "omega": float(omega[k])})
        out.append(row)
    return out

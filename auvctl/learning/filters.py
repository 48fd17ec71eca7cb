"""The filters every learning law shares: the start-up taper, the zero-phase Q filter, the
simulator's held input from a shift, and dynamic learning filters applied by FFT.

* **Q** (Eq. 4): a Butterworth low-pass Q0 run forward and backward (``sosfiltfilt``): zero
  phase, so the effective Q is |Q0|² and no lag enters the learned signal.
* **Taper**: the initial offset repeats in every trial but is nothing the reference shift can
  remove; left in, it would accumulate as L·e(0) per trial until the inputs saturate. A
  raised-cosine taper, 0 before t0 and 1 after t1, keeps it out.
* **Held input**: the kinematics law takes exact Lie derivatives that include η̇_ILC and
  η̈_ILC, so a shift is passed with its rates, central differences of U (consistent with U
  to O(dt²), inheriting Q's roll-off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..caches import on_clear
from ..errors import FieldError, check_int, check_number
from ..simulator import ILC_ETA, ILC_ETA_DDOT, ILC_ETA_DOT, N_ILC

__all__ = ["QFilter", "WithQ", "taper", "ilc_input", "check_shift", "fft_grid", "apply_filter",
           "inverse_filter"]


@dataclass(frozen=True)
class QFilter:
    """The zero-phase Q filter of Eq. (4): Butterworth low-pass Q0 of ``order`` at
    ``cutoff_hz``, applied forward and backward (effective gain |Q0|²)."""

    cutoff_hz: float = 0.15
    order: int = 2

    def __post_init__(self) -> None:
        cutoff, order = check_q(self.cutoff_hz, self.order, "QFilter")
        object.__setattr__(self, "cutoff_hz", cutoff)
        object.__setattr__(self, "order", order)

    def validate_for(self, dt: float, owner: str = "QFilter") -> None:
        """Raise :class:`FieldError` unless Q0 can be designed at sample time ``dt``."""
        dt = check_number(dt, "dt", owner, positive=True)
        nyq = 0.5 / dt
        if self.cutoff_hz >= nyq:
            raise FieldError("cutoff_hz", self.cutoff_hz, f"must be below the Nyquist "
                             f"frequency 1/(2 dt) = {nyq:g} Hz at dt = {dt:g} s", owner)

    def sos(self, dt: float) -> np.ndarray:
        """Second-order sections of the single-pass Q0 at sample time ``dt`` (a copy)."""
        self.validate_for(dt)
        return _butter_sos(self.order, self.cutoff_hz, float(dt)).copy()

    def apply(self, V: np.ndarray, dt: float) -> np.ndarray:
        """Q applied to the (n, k) signal ``V`` along time: Q0 forward and backward, with an
        odd extension over ≈ 3 periods of the cut-off so the end of the run has no edge
        step."""
        from scipy.signal import sosfiltfilt
        padlen = min(int(math.ceil(3.0 / (self.cutoff_hz * dt))), V.shape[0] - 1)
        return sosfiltfilt(self.sos(dt), V, axis=0, padtype="odd", padlen=padlen)

    def response(self, freq_hz, dt: float) -> np.ndarray:
        """The effective (two-pass) Q = |Q0(e^{jωdt})|² at ``freq_hz`` (real, zero phase)."""
        from scipy.signal import sosfreqz
        _, h = sosfreqz(self.sos(dt), worN=np.atleast_1d(np.asarray(freq_hz, dtype=float)),
                        fs=1.0 / dt)
        return np.abs(h) ** 2


class WithQ:
    """What the laws with a Q filter share (fields ``cutoff_hz``, ``order``): the filter and
    the check that it can be designed at a sample time."""

    @property
    def q(self) -> QFilter:
        """The law's Q filter."""
        return QFilter(self.cutoff_hz, self.order)

    def validate_for(self, dt: float) -> None:
        """Raise :class:`FieldError` unless Q0 can be designed at sample time ``dt``."""
        self.q.validate_for(dt, type(self).__name__)


@on_clear
@lru_cache(maxsize=64)
def _butter_sos(order: int, cutoff_hz: float, dt: float) -> np.ndarray:
    from scipy.signal import butter
    return butter(order, cutoff_hz, fs=1.0 / dt, output="sos")


def check_q(cutoff_hz, order, owner: str) -> tuple:
    """(cutoff_hz > 0, order in [1, 8]) of a Q filter, or a :class:`FieldError` of ``owner``."""
    cutoff = check_number(cutoff_hz, "cutoff_hz", owner, positive=True)
    n = check_int(order, "order", owner, minimum=1)
    if n > 8:
        raise FieldError("order", order, "must be an integer in [1, 8]", owner)
    return cutoff, n


def taper(t: np.ndarray, window: Sequence[float]) -> np.ndarray:
    """Raised-cosine taper: 0 for t ≤ t0, ½(1 − cos π(t − t0)/(t1 − t0)) between, 1 after."""
    t = np.asarray(t, dtype=float)
    t0, t1 = float(window[0]), float(window[1])
    if t1 <= t0:
        return (t > t0).astype(float)
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def check_window(window, owner: str) -> tuple:
    """A start-up taper (t0, t1) in s with 0 ≤ t0 ≤ t1, or a :class:`FieldError`."""
    if not isinstance(window, (tuple, list, np.ndarray)) or len(window) != 2:
        raise FieldError("window", window, "must be (t0, t1) in s", owner)
    t0 = check_number(window[0], "window", owner, nonnegative=True)
    t1 = check_number(window[1], "window", owner)
    if t1 < t0:
        raise FieldError("window", tuple(window), f"t1 must be >= t0 ({t0:g} s)", owner)
    return (t0, t1)


def check_shift(U, name: str = "U") -> np.ndarray:
    """A finite (n, 3) shift [s, h, e], or a :class:`FieldError` on ``name``."""
    U = np.asarray(U, dtype=float)
    if U.ndim != 2 or U.shape[1] != 3:
        raise FieldError(name, f"array of shape {U.shape}", "must have shape (n, 3) [s, h, e]")
    if not np.all(np.isfinite(U)):
        raise FieldError(name, "array with non-finite values", "must be finite")
    return U


def ilc_input(U: np.ndarray, dt: float, cfg=None) -> np.ndarray:
    """The simulator's held (n, 9) input [U, U̇, Ü] for a learned shift ``U`` (n, 3).

    U̇ and Ü are central differences of U (second-order accurate inside, one-sided at the
    ends): ``np.gradient(U, dt)`` and ``np.gradient(U̇, dt)``. ``cfg`` is ignored (kept for
    calls written against 0.2).
    """
    U = check_shift(U)
    dt = check_number(dt, "dt", positive=True)
    out = np.zeros((U.shape[0], N_ILC))
    out[:, ILC_ETA] = U
    if U.shape[0] >= 2:              # written in place: np.gradient's arithmetic, bit for bit
        _gradient_into(U, dt, out[:, ILC_ETA_DOT])
        _gradient_into(out[:, ILC_ETA_DOT], dt, out[:, ILC_ETA_DDOT])
    return out


def _gradient_into(f: np.ndarray, dt: float, out: np.ndarray) -> None:
    """``out[:] = np.gradient(f, dt, axis=0)`` (edge_order 1) without the temporaries:
    central differences inside, one-sided at the ends."""
    if f.shape[0] == 2:
        out[:] = (f[1] - f[0]) / dt
        return
    out[1:-1] = (f[2:] - f[:-2]) / (2.0 * dt)
    out[0] = (f[1] - f[0]) / dt
    out[-1] = (f[-1] - f[-2]) / dt


def fft_grid(n: int, dt: float, pad: int) -> tuple[int, np.ndarray]:
    """(nfft, ω on the rfft grid in rad/s) for a trial of ``n`` samples padded by ``pad``."""
    nfft = 1 << int(math.ceil(math.log2(n + pad)))
    return nfft, 2 * np.pi * np.fft.rfftfreq(nfft, dt)


def apply_filter(X: np.ndarray, H: np.ndarray, nfft: int) -> np.ndarray:
    """Y = H·X by FFT over the trial (non-causal, as ILC may be): X (n, 3) zero-padded to
    ``nfft``; H (nfft//2 + 1, 3, 3) on the rfft grid."""
    n = X.shape[0]
    # even extension past the end, faded to zero, so the filter sees no step at t_end
    m = min(n - 1, nfft - n)
    ext = X[::-1][1:m + 1] * (0.5 * (1 + np.cos(np.pi * np.arange(1, m + 1) / m)))[:, None]
    Xf = np.fft.rfft(np.vstack([X, ext]), nfft, axis=0)      # (nf, 3)
    Yf = np.einsum("fij,fj->fi", H, Xf)
    return np.fft.irfft(Yf, nfft, axis=0)[:n]


def inverse_filter(C_hat: np.ndarray, gain=1.0, diagonal: bool = False) -> np.ndarray:
    """L(jω) = gain·Ĉ(jω)⁻¹ (or the inverse of its diagonal), shape (nω, 3, 3)."""
    g = np.diag(np.broadcast_to(np.asarray(gain, dtype=float), (3,)))
    if diagonal:
        inv = np.zeros_like(C_hat)
        for i in range(3):
            inv[:, i, i] = 1.0 / C_hat[:, i, i]
    else:
        inv = np.linalg.inv(C_hat)
    return g[None] @ inv

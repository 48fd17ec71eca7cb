"""MAE and MSE exactly as the paper's Tables 1–4 use them (docs/paper.md, "Metrics").

Errors: x_e, y_e, z_e are the along-track, cross-track and vertical components of
η_1e = R(θ_d, ψ_d)ᵀ(η_1 − η_1d) (Eq. 5) against the *original* reference; θ_e, ψ_e follow Eq. 9,
wrapped to (−180°, 180°]. Samples with t ≥ ``t_start`` (100 s) count. Positions in m, angles
in degrees. Totals are plain sums over the five axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AXES = ("x", "y", "z", "theta", "psi")
T_START = 100.0


@dataclass(frozen=True)
class Metrics:
    mae: dict
    mse: dict
    total_mae: float
    total_mse: float
    t_start: float = T_START

    def to_dict(self) -> dict:
        return {"mae": dict(self.mae), "mse": dict(self.mse),
                "total_mae": self.total_mae, "total_mse": self.total_mse}


def wrap_deg(a):
    """Wrap angles in degrees to (−180, 180]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + 180.0, 360.0) - 180.0
    return np.where(w == -180.0, 180.0, w)


def errors_in_units(errors: np.ndarray) -> np.ndarray:
    """(n, 5) errors [x_e, y_e, z_e (m), θ_e, ψ_e (rad)] → positions in m, angles in degrees."""
    out = np.array(errors, dtype=float, copy=True)
    out[:, 3:5] = wrap_deg(np.degrees(out[:, 3:5]))
    return out


def compute(t: np.ndarray, errors: np.ndarray, t_start: float = T_START) -> Metrics:
    """Metrics from sample times ``t`` (n,) and raw errors (n, 5) in m and rad."""
    t = np.asarray(t, dtype=float)
    mask = t >= t_start - 1e-9
    if not np.any(mask):
        raise ValueError(f"no samples with t >= {t_start} s (the run ends at "
                         f"{t[-1] if t.size else 0:.2f} s); metrics need a longer duration "
                         "or a smaller t_start")
    e = errors_in_units(errors)[mask]
    mae = {a: float(np.mean(np.abs(e[:, i]))) for i, a in enumerate(AXES)}
    mse = {a: float(np.mean(e[:, i] ** 2)) for i, a in enumerate(AXES)}
    return Metrics(mae=mae, mse=mse, total_mae=float(sum(mae.values())),
                   total_mse=float(sum(mse.values())), t_start=t_start)

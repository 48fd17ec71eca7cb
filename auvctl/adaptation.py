"""Rate-limited projection adaptation (Eqs. 14–17, 24–25) and least squares (Eqs. 28–30).

All functions build CasADi expressions (they also work on numeric DM). The sampled-data
controller advances each estimate by one explicit step and then clamps it into its box, so
P1 (Eq. 17) holds exactly at every sample.
"""

from __future__ import annotations

import casadi as ca


def sat(zeta, rate_max):
    """Eq. (14): scale ζ so that ‖ζ‖ ≤ θ̇_M, keeping its direction."""
    norm = ca.norm_2(zeta)
    return zeta * ca.if_else(norm > rate_max, rate_max / ca.fmax(norm, 1e-300), 1)


def proj_box(theta_hat, zeta, lo, hi, Gamma=None):
    """Eq. (16) for the box Ω_θ = {lo ≤ θ̂ ≤ hi} (P1, P2 of Eq. 17).

    On a face j where ζ points outward, ζ ← (I − Γ e_j e_jᵀ / Γ_jj) ζ, which removes the
    outward component in the Γ-metric (standard projection, Goodwin & Mayne 1987). Faces are
    treated one after another; where several are active (a corner) a residual outward
    component can remain, and the clamp after the sampled step removes it.
    """
    n = theta_hat.shape[0]
    if Gamma is None:
        Gamma = ca.DM.eye(n)
    z = zeta
    for j in range(n):
        out = ca.logic_or(ca.logic_and(theta_hat[j] >= hi[j], z[j] > 0),
                          ca.logic_and(theta_hat[j] <= lo[j], z[j] < 0))
        z = ca.if_else(out, z - Gamma[:, j] * z[j] / Gamma[j, j], z)
    return z


def proj_scalar(d_hat, zeta, d_max):
    """Eq. (25) read as the standard projection: stop only the outward update at |d̂| = d_max."""
    out = ca.logic_or(ca.logic_and(d_hat >= d_max, zeta > 0),
                      ca.logic_and(d_hat <= -d_max, zeta < 0))
    return ca.if_else(out, 0, zeta)


def clamp(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


def symmetrize(M):
    return (M + M.T) / 2


def ls_update(theta_hat, Gamma, psi_f, tau_f, lo, hi, rate_max, nu_norm, alpha_forget,
              rho_max, dt):
    """One sampled step of the projected least-squares adaptation (Eqs. 15, 28–30).

    Parameters
    ----------
    theta_hat : SX (n)
        Estimate θ̂_i.
    Gamma : SX (n×n)
        Adaptation rate (covariance) matrix Γ_i.
    psi_f, tau_f : SX
        Filtered regressor ψ_if and filtered applied input H_f τ_i, with the convention
        0 = ψ_iᵀθ_i + τ_i + D_i (docs/paper.md on Eq. 28).
    nu_norm : float
        ν_i of Eqs. 29–30, a normalisation constant.
    rho_max : float
        ρ_M of Eq. 30; the update runs only while trace(Γ_k) ≤ ρ_M (trace ≥ λ_max), so
        λ_max stays below ρ_M up to one step's growth α·dt.

    Returns
    -------
    theta_next, Gamma_next, eps
        Next estimate (clamped into [lo, hi]), next Γ (symmetric), prediction error ε_i.
    """
    eps = ca.dot(psi_f, theta_hat) + tau_f            # Eq. 28: ε_i = ψ_ifᵀθ̂_i + H_f τ_i
    norm = 1 + nu_norm * ca.dot(psi_f, Gamma @ psi_f)
    mu = -psi_f * eps / norm                           # Eq. 29 (gradient of ε²/2, normalised)
    step = proj_box(theta_hat, Gamma @ mu, lo, hi, Gamma)
    rate = sat(step, rate_max)                         # Eq. 15
    theta_next = clamp(theta_hat + dt * rate, lo, hi)  # P1 holds exactly
    Gdot = alpha_forget * Gamma - (Gamma @ psi_f) @ (Gamma @ psi_f).T / norm
    active = ca.logic_and(ca.trace(Gamma) <= rho_max, ca.norm_2(step) <= rate_max)  # Eq. 30
    Gamma_next = symmetrize(Gamma + dt * ca.if_else(active, Gdot, ca.DM.zeros(Gamma.shape)))
    return theta_next, Gamma_next, eps


def dc_update(d_hat, e, gain, d_max, rate_max, dt):
    """Fast dynamic compensation, Eqs. (24)–(25): d/dt d̂ = sat(Proj(Γ_dc e)), |d̂| ≤ d_max."""
    zeta = proj_scalar(d_hat, gain * e, d_max)
    rate = ca.fmin(ca.fmax(zeta, -rate_max), rate_max)   # Eq. 14 for a scalar
    return clamp(d_hat + dt * rate, -d_max, d_max)

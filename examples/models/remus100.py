"""A REMUS-100-like torpedo AUV in auvctl's 5-DOF form, with Prestero's coefficients.

Source: T. Prestero, "Verification of a six-degree of freedom simulation model for the REMUS
autonomous underwater vehicle", MSc thesis, MIT/WHOI, 2001 (tables of mass properties,
added mass, drag, and the combined body-lift/Munk/fin coefficients). Values as transcribed in
that thesis; hydrodynamic derivatives keep Prestero's (Fossen's) signs, so a damping
derivative is negative and enters with +.

Simplifications (stated, not hidden): roll is ignored as in auvctl's 5-DOF model; the
added-mass cross terms Y_ṙ, Z_q̇, M_ẇ, N_v̇ (±1.93 kg·m) and M_w|w|, N_v|v| are left out; the
origin is the centre of buoyancy with x_G = 0; the fins and propeller are not modelled, the
laws command the surge force and the pitch and yaw moments directly. Input limits are chosen
for a 1.5 m/s cruise: 40 N of thrust (a 1525 rpm REMUS propeller gives ≈ 67 N at 1.5 m/s,
Fossen's PythonVehicleSimulator) and 5 N·m of pitch and yaw moment (two 15° fins at
1.5 m/s give ≈ 4 N·m with Prestero's M_uuδs = 6.15 kg/rad).

The file also declares the vehicle's own defaults: its gains (``remus100_gains.json``, used
when a run gives no ``--gains``) and its disturbance (``current`` below, used when a run
gives no ``--disturbance``); docs/vehicles.md, "Gains and disturbance for a new vehicle",
derives both from the vehicle's inertias and limits.
"""

import casadi as ca

from auvctl.vehicle import Parameter, Vehicle

M = 30.51             # kg (Prestero)
X_UD, Y_VD, Z_WD = -0.93, -35.5, -35.5      # kg
M_QD = N_RD = -4.88                          # kg·m²/rad
I_YY = I_ZZ = 3.45                           # kg·m²


class Remus100(Vehicle):
    name = "remus100"
    reference = "Prestero 2001, MIT/WHOI MSc thesis"
    limits = (40.0, 5.0, 5.0)
    gains = "remus100_gains.json"      # beside this file: its defaults when no --gains
    disturbance = "current"            # the function below: its default disturbance
    parameters = (
        Parameter("m", M, "kg", "inertia", "positive", "m"),
        Parameter("m11", M - X_UD, "kg", "inertia", "positive", "m-X_{\\dot u}"),
        Parameter("m22", M - Y_VD, "kg", "inertia", "positive", "m-Y_{\\dot v}"),
        Parameter("m33", M - Z_WD, "kg", "inertia", "positive", "m-Z_{\\dot w}"),
        Parameter("m55", I_YY - M_QD, "kg·m²", "rotational", "positive", "I_{yy}-M_{\\dot q}"),
        Parameter("m66", I_ZZ - N_RD, "kg·m²", "rotational", "positive", "I_{zz}-N_{\\dot r}"),
        # quadratic drag (Prestero's cross-flow and axial drag). His tables print
        # Y_v|v| = -1.31e3 and Z_w|w| = -131 kg/m; the hull is axisymmetric and a cross-flow
        # estimate (ρ·c_dc·∫R dx) is of order 10² kg/m, so we read -1310 as a misprint and
        # use -131 for both (our reading).
        Parameter("Xuu", -1.62, "kg/m", "rotational", "any", "X_{u|u|}"),
        Parameter("Yvv", -131.0, "kg/m", "rotational", "any", "Y_{v|v|}"),
        Parameter("Zww", -131.0, "kg/m", "rotational", "any", "Z_{w|w|}"),
        Parameter("Mqq", -188.0, "kg·m²", "rotational", "any", "M_{q|q|}"),
        Parameter("Nrr", -94.0, "kg·m²", "rotational", "any", "N_{r|r|}"),
        # body lift, Munk moment and fin lift, combined
        Parameter("Yuv", -28.6, "kg/m", "rotational", "any", "Y_{uv}"),
        Parameter("Zuw", -28.6, "kg/m", "rotational", "any", "Z_{uw}"),
        Parameter("Muw", 24.0, "kg", "rotational", "any", "M_{uw}"),
        Parameter("Nuv", -24.0, "kg", "rotational", "any", "N_{uv}"),
        Parameter("Yur", 5.22, "kg", "rotational", "any", "Y_{ur}"),
        Parameter("Zuq", -5.22, "kg", "rotational", "any", "Z_{uq}"),
        Parameter("Muq", -2.0, "kg·m", "rotational", "any", "M_{uq}"),
        Parameter("Nur", -2.0, "kg·m", "rotational", "any", "N_{ur}"),
        # hydrostatics: W = 299 N, B = 306 N, z_G = 1.96 cm below the centre of buoyancy
        Parameter("zGW", 0.0196 * 299.0, "N·m", "hydrostatic", "nonnegative", "z_G W"),
        Parameter("WB", 299.0 - 306.0, "N", "hydrostatic", "any", "W-B"),
    )
    inertia = {"surge": "m11", "sway": "m22", "heave": "m33", "pitch": "m55", "yaw": "m66"}

    def forces(self, s, p):
        u, v, w, q, r = s.u, s.v, s.w, s.q, s.r
        return {
            # Prestero's X_vr + m = m − Y_v̇ = m22 and X_wq − m = −m33
            "surge": p.m22 * v * r - p.m33 * w * q + p.Xuu * u * ca.fabs(u),
            "sway": p.Yvv * v * ca.fabs(v) + p.Yuv * u * v + (p.Yur - p.m) * u * r,
            "heave": (p.Zww * w * ca.fabs(w) + p.Zuw * u * w + (p.Zuq + p.m) * u * q
                      + p.WB * ca.cos(s.theta)),
            "pitch": (p.Mqq * q * ca.fabs(q) + p.Muw * u * w + p.Muq * u * q
                      - p.zGW * ca.sin(s.theta)),
            "yaw": p.Nrr * r * ca.fabs(r) + p.Nuv * u * v + p.Nur * u * r,
        }


def current(t, nu, params):
    """A disturbance sized for this 30 kg vehicle (``--disturbance remus100.py:current``):
    the paper's Disturbance 1 (Eq. 34) pattern at a tenth of its forces and a sixtieth of its
    moments, the ratio of the two vehicles' inertias (31 vs 215 kg, 8.3 vs 80 kg·m²) and
    input limits (40 vs 800 N, 5 vs 200 N·m), without its velocity-squared terms."""
    s3, c3 = ca.sin(0.3 * t), ca.cos(0.3 * t)
    s1, c1 = ca.sin(0.1 * t), ca.cos(0.1 * t)
    return (2 * s3 + 0.2 * c1 + 0.2, 1.5 * s3 + 0.15 * c1 + 0.15, 1.5 * s3 + 0.15 * c1 + 0.15,
            0.5 * c3 + 0.1 * s1 + 0.1, 0.5 * c3 + 0.1 * s1 + 0.1)

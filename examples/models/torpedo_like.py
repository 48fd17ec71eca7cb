"""A 31-kg torpedo-like AUV written in the paper's form: a first model of a new vehicle.

The paper's equations (Eq. 2, ``auvctl/vehicles/paper.py``) with values of a small torpedo
(REMUS-100 size, round numbers after Prestero 2001): 31 kg and 8.3 kg·m² with added mass,
light damping, and its own input limits, 40 N of thrust and 5 N·m of pitch and yaw moment.

It declares no gains and no disturbance of its own, as a first model file does. Run with
the defaults (the paper's gains and Disturbance 1, both sized for the 215-kg paper vehicle)
it is refused before anything runs::

    auvctl simulate --model examples/models/torpedo_like.py --strict    # exit 2, one line

and without ``--strict`` the same line is printed as a warning before the run (which then
stops on a non-finite state within a second of simulated time). docs/vehicles.md, "Gains and
disturbance for a new vehicle", gives the gains and the disturbance to write for it;
``remus100.py`` with ``remus100_gains.json`` is such a vehicle with both.
"""

from auvctl.vehicle import Parameter
from auvctl.vehicles.paper import PaperAUV

M = 31.0                          # kg, dry mass
X_UD, Y_VD, Z_WD = -1.0, -35.5, -35.5      # kg, added mass
I_YY = I_ZZ = 3.45                # kg·m²
M_QD = N_RD = -4.85               # kg·m², added inertia


class TorpedoLike(PaperAUV):
    name = "torpedo-like"
    reference = "round numbers after Prestero 2001 (MIT/WHOI MSc thesis), in the paper's Eq. 2"
    limits = (40.0, 5.0, 5.0)
    parameters = (
        Parameter("m11", M - X_UD, "kg", "inertia", "positive", "m_{11}"),
        Parameter("m22", M - Y_VD, "kg", "inertia", "positive", "m_{22}"),
        Parameter("m33", M - Z_WD, "kg", "inertia", "positive", "m_{33}"),
        Parameter("m55", I_YY - M_QD, "kg·m²", "rotational", "positive", "m_{55}"),
        Parameter("m66", I_ZZ - N_RD, "kg·m²", "rotational", "positive", "m_{66}"),
        Parameter("Xu", 2.0, "kg/s", "rotational", "nonnegative", "X_u"),
        Parameter("Xuu", 1.6, "kg/m", "rotational", "nonnegative", "X_{u|u|}"),
        Parameter("Yv", 20.0, "kg/s", "rotational", "nonnegative", "Y_v"),
        Parameter("Yvv", 130.0, "kg/m", "rotational", "nonnegative", "Y_{v|v|}"),
        Parameter("Zw", 20.0, "kg/s", "rotational", "nonnegative", "Z_w"),
        Parameter("Zww", 130.0, "kg/m", "rotational", "nonnegative", "Z_{w|w|}"),
        Parameter("Mq", 5.0, "kg·m²/s", "rotational", "nonnegative", "M_q"),
        Parameter("Mqq", 20.0, "kg·m²", "rotational", "nonnegative", "M_{q|q|}"),
        Parameter("Nr", 5.0, "kg·m²/s", "rotational", "nonnegative", "N_r"),
        Parameter("Nrr", 20.0, "kg·m²", "rotational", "nonnegative", "N_{r|r|}"),
        # z_G·W: 2 cm below the centre of buoyancy, W = 304 N
        Parameter("restoring", 0.02 * M * 9.81, "N·m", "hydrostatic", "nonnegative",
                  "z_G W-z_B B"),
    )

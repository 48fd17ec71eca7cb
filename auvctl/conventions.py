"""Names and constants shared by the layers, defined once at the bottom (imports nothing of
auvctl): the studies compute with them and the presentation labels with them, neither
importing the other."""

from __future__ import annotations

# The path-frame axes of the learning and its certificate: x_e, y_e, z_e (Eq. 5).
PATH_AXES = ("along", "cross", "vertical")
# rad/s: the line of the paper's Disturbances 1 and 2 (Eqs. 34-35).
OMEGA_DIST = 0.3
# The steady manoeuvres the base laws are linearised about (level line, level circle, helix).
TRIMS = ("straight", "turn", "helix")

"""The derivation, shown: the regressors of a vehicle as text, LaTeX or JSON
(``auvctl regressors``)."""

from __future__ import annotations

import json

from ..errors import check_choice
from .description import Vehicle
from .expressions import to_text

FORMATS = ("text", "latex", "json")
_TEX_NU = {"surge": "u", "pitch": "q", "yaw": "r"}
_TEX_D = {"surge": "D_u", "pitch": "D_q", "yaw": "D_r"}


def regressor_table(vehicle: Vehicle) -> dict:
    """Per actuated channel: φ_i and θ_i as readable strings.

    ``{"surge": {"phi": [...], "theta": [...]}, "pitch": ..., "yaw": ...}``, as
    ``auvctl regressors --format json`` prints it.
    """
    return {c: {"phi": [to_text(e) for e in d["phi"]],
                "theta": [vehicle.label(n) for n in d["theta"]]}
            for c, d in vehicle.symbolic_regressors().items()}


def describe(vehicle: Vehicle, fmt: str = "text") -> str:
    """The derived regressors of ``vehicle`` as text, LaTeX (an ``align`` block to paste into
    a paper) or JSON (:func:`regressor_table`)."""
    check_choice(fmt, "format", FORMATS, "vehicle.describe")
    sym = vehicle.symbolic_regressors()
    if fmt == "json":
        return json.dumps(regressor_table(vehicle), indent=2, ensure_ascii=False)
    if fmt == "latex":
        rows = []
        for i, (c, d) in enumerate(sym.items(), start=1):
            phi = " & ".join(to_text(e, tex=True) for e in d["phi"])
            theta = " & ".join(vehicle.tex(n) for n in d["theta"])
            inertia = vehicle.tex(d["theta"][-1])
            if any(ch in inertia for ch in "+-"):       # (m - X_u̇) ė, not m - X_u̇ ė
                inertia = f"({inertia})"
            rows.append(rf"{inertia}\,\dot{{e}}_{i} &= \boldsymbol{{\phi}}_{i}^{{T}}"
                        rf"\boldsymbol{{\theta}}_{i} + \tau_{i} + {_TEX_D[c]}, \qquad "
                        rf"e_{i} = {_TEX_NU[c]} - {_TEX_NU[c]}_d \\")
            rows.append(rf"\boldsymbol{{\phi}}_{i} &= \begin{{bmatrix}} {phi} "
                        rf"\end{{bmatrix}}^{{T}} \\")
            rows.append(rf"\boldsymbol{{\theta}}_{i} &= \begin{{bmatrix}} {theta} "
                        rf"\end{{bmatrix}}^{{T}}" + (r" \\" if i < len(sym) else ""))
        head = f"% regressors of vehicle {vehicle.name!r}, derived by auvctl (Eqs. 19-21)"
        return "\n".join([head, r"\begin{align}", *rows, r"\end{align}"])
    lines = [f"vehicle {vehicle.name!r}" + (f" ({vehicle.source})" if vehicle.source else "")
             + ": Θ_i ė_i = φ_iᵀ θ_i + τ_i + D_i, e_i = ν_i − ν_d,i (Eq. 19)"]
    for i, (c, d) in enumerate(sym.items(), start=1):
        lines.append(f"{c} (τ{i}), Θ{i} = {vehicle.label(d['theta'][-1])}:")
        width = max(len(vehicle.label(n)) for n in d["theta"])
        for n, e in zip(d["theta"], d["phi"], strict=True):
            lines.append(f"  θ = {vehicle.label(n):<{width}}   φ = {to_text(e)}")
    return "\n".join(lines)

"""The paper's four cases and its published numbers (Tables 1–4).

One spelling of case names everywhere: ``<trajectory>-d<disturbance>``, with the paper's table
number alongside.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

from .columns import LEARNING, PAPER_BASE, Column
from .metrics import SUBTOTAL_KEYS, with_subtotals
from .params import AUVParams
from .scenarios import PAPER_INITIAL

# name -> (trajectory, disturbance, table key); Section 4.1 (combined) and 4.2 (helical)
CASES = {
    "combined-d1": ("combined", 1, "table1"),
    "combined-d2": ("combined", 2, "table2"),
    "helical-d1": ("helical", 1, "table3"),
    "helical-d2": ("helical", 2, "table4"),
}
PAPER_DURATION = 1000.0   # s, as the paper's figures


def case_label(name: str) -> str:
    """``"helical-d1 (Table 3)"``."""
    return f"{name} (Table {CASES[name][2][-1]})"


@lru_cache(maxsize=1)
def paper_tables() -> dict:
    """Tables 1–4 of the paper (``auvctl/data/paper_tables.json``): per table and column
    (``"LARC"``, ``"DIARC"``, ``"ISMC"``; Table 4 ``"LARC-1"``, ``"LARC-2"``) the ``mae`` and
    ``mse`` per axis and the totals as published, with the subtotals (position_mae, angle_mae,
    position_mse, angle_mse) summed from the published per-axis values
    (:func:`auvctl.metrics.with_subtotals`; the paper gives none)."""
    text = resources.files("auvctl").joinpath("data/paper_tables.json").read_text("utf-8")
    doc = json.loads(text)
    return {key: table if key == "meta" else {c: _published(m) for c, m in table.items()}
            for key, table in doc.items()}


def _published(column: dict) -> dict:
    # sums of values given to 4 decimals are exact to 4 decimals: printed without the binary
    # rounding noise of the sum
    out = with_subtotals(column)
    return {k: round(v, 4) if k in SUBTOTAL_KEYS else v for k, v in out.items()}


def paper_case(scenario) -> str | None:
    """The case name (``"helical-d1"`` …) when ``scenario`` is one of the paper's four cases
    as published (paper trajectory, Disturbance 1 or 2 with zero phases, paper deviation,
    nominal vehicle, the paper's initial state and kinematics as given, 1000 s); else None."""
    traj, dist = scenario.trajectory.name, scenario.disturbance.name
    name = f"{traj}-d{dist}"
    if name not in CASES:
        return None
    x, y, z = PAPER_INITIAL[traj]
    paper_like = (
        getattr(scenario.trajectory.func, "__module__", "") == "auvctl.reference"
        and getattr(scenario.disturbance.func, "__module__", "") == "auvctl.disturbance"
        and all(p == 0.0 for p in scenario.disturbance.phase)
        and scenario.belief.mode == "paper"
        and scenario.true_params == AUVParams.nominal()
        and tuple(scenario.x0) == (x, y, z, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)
        and abs(scenario.duration - PAPER_DURATION) < 1e-9)
    return name if paper_like else None


def paper_table_key(scenario) -> str | None:
    """``"table1"`` … ``"table4"`` for a paper case (see :func:`paper_case`), else None."""
    name = paper_case(scenario)
    return CASES[name][2] if name else None


def paper_values(table_key: str | None, column, iteration: int = 0) -> dict | None:
    """The paper's column for a run's :class:`~auvctl.columns.Column` in ``table_key``, or
    None (a controller name and ``iteration`` are read as a Column, learning on DIARC).

    Trial k of the serial law on DIARC (the paper's LARC) maps to "LARC-k" where the table has
    such columns (Table 4), else to "LARC" for k = 1; trial 0 is the plain base law and has no
    LARC column; learning on another base law or with another law has no paper column.
    """
    if table_key is None:
        return None
    col = column if isinstance(column, Column) else Column(
        column, iteration, PAPER_BASE if str(column).lower() in LEARNING else None)
    table = paper_tables().get(table_key, {})
    if col.learns:
        if col.iteration == 0 or not col.paper_like:
            return None
        return table.get(f"LARC-{col.iteration}") or (
            table.get("LARC") if col.iteration == 1 else None)
    return table.get(col.label)

"""Style and labels of every figure: colours by controller and learning trial, the decimation
limit, the reference line, and the words and symbols figures are labelled with (case titles,
column names, θ symbols, file-name tags)."""

from __future__ import annotations

from typing import Sequence

from ..columns import Column

MAX_POINTS = 10_000        # samples drawn per line at most (every k-th; metrics use all)

# Colours by controller name (fallback: the default cycle).
COLOURS = {"diarc": "tab:blue", "ismc": "tab:green"}
# A learning controller by trial: trial 0 (the base law alone), LARC-1, LARC-2, …
LEARNING_COLOURS = ("tab:gray", "tab:red", "tab:purple", "tab:orange", "tab:brown")
REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.2}


def theta_labels(vehicle) -> tuple:
    """(TeX symbol, SI unit) of every θ_i entry of a vehicle; for the paper's, Eq. 21:
    θ1 = [m22, m33, Xu, Xu|u|, m11], θ2 = [m33 − m11, Mq, Mq|q|, zG·W − zB·B, m55],
    θ3 = [m22 − m11, Nr, Nr|r|, m66]."""
    return tuple(tuple((vehicle.tex(n), vehicle.unit(n)) for n in names)
                 for names in vehicle.theta_names)


_TRAJECTORY_NAMES = {"combined": "combined trajectory", "helical": "helical dive"}


def _label(result) -> str:
    """ISMC, DIARC; LARC-k after k learning trials (:attr:`auvctl.columns.Column.label`)."""
    return Column.of(result).label


def _colour(result, i: int):
    col = Column.of(result)
    if col.learns:
        return LEARNING_COLOURS[min(col.iteration, len(LEARNING_COLOURS) - 1)]
    return COLOURS.get(col.controller, f"C{i % 10}")


def case_title(scenario: dict) -> str:
    """A short description of the case, e.g. "helical dive, Disturbance 1, deviation paper"
    (and ", vehicle NAME" for a vehicle model other than the paper's).

    ``scenario`` is a Scenario, or its ``to_dict()`` record as read back from a file.
    """
    if not isinstance(scenario, dict):
        scenario = scenario.to_dict() if hasattr(scenario, "to_dict") else {}
    traj = scenario.get("trajectory", "custom")
    traj = _TRAJECTORY_NAMES.get(traj, f"trajectory {traj}")
    dist = scenario.get("disturbance", "none")
    dist = f"Disturbance {dist}" if dist in ("1", "2") else (
        "no disturbance" if dist == "none" else f"disturbance {dist}")
    belief = scenario.get("belief", {}) or {}
    mode = belief.get("mode")
    dev = f", deviation {mode}" + (f" (seed {belief.get('seed')})" if mode == "random" else "")
    return f"{traj}, {dist}{dev if mode else ''}{_vehicle_suffix(scenario)}"


def _vehicle_suffix(record: dict) -> str:
    """", vehicle NAME" for a scenario record of a vehicle other than the paper's (unnamed),
    as :attr:`auvctl.Scenario.label` does."""
    vehicle = (record.get("vehicle") or {}).get("name", "paper")
    return f", vehicle {vehicle}" if vehicle != "paper" else ""


def result_tags(results: Sequence) -> list:
    """File-name tags, unique per result: the controller, with ``_it<k>`` for iterations
    k > 0 and a counter for repeats."""
    tags, seen = [], {}
    for r in results:
        tag = Column.of(r).tag
        tag = "".join(c if c.isalnum() or c in "-_" else "_" for c in tag)
        seen[tag] = seen.get(tag, 0) + 1
        tags.append(tag if seen[tag] == 1 else f"{tag}_{seen[tag]}")
    return tags


"""Shared mechanics of the figures: checking the results argument, decimation, and making
figures and axes (pyplot imported lazily, only when a figure is made)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import FieldError


def _as_list(results, owner: str = "", field: str = "results") -> list:
    """One SimResult or a sequence of them → a non-empty list; else a FieldError naming
    the argument ``field`` of the function ``owner``."""
    if hasattr(results, "t") and hasattr(results, "controller"):
        out = [results]
    else:
        try:
            out = list(results)
        except TypeError:
            raise FieldError(field, results, f"must be a SimResult or a sequence of "
                             f"SimResults, got {type(results).__name__}", owner) from None
    if not out:
        raise FieldError(field, out, "is empty: pass at least one SimResult", owner)
    for r in out:
        if not (hasattr(r, "t") and hasattr(r, "controller")):
            raise FieldError(field, r, f"must hold SimResults, got {type(r).__name__}", owner)
    return out


def _step(n: int, max_points: int, owner: str = "") -> int:
    """Every k-th of ``n`` samples is drawn so that at most ``max_points`` are."""
    if not (isinstance(max_points, int) and max_points > 0):
        raise FieldError("max_points", max_points, "must be a positive int", owner)
    return max(1, math.ceil(n / max_points))


def _pyplot():
    import matplotlib.pyplot as plt
    return plt


def _new_figure(fig, figsize):
    if fig is not None:
        return fig
    return _pyplot().figure(figsize=figsize, layout="constrained")


def _axes(ax, fig, n: int, figsize, owner: str = "", **subplots_kw):
    """``n`` stacked axes: the given ones, or new ones on ``fig`` / a new figure."""
    if ax is not None:
        axes = list(ax) if isinstance(ax, (list, tuple, np.ndarray)) else [ax]
        axes = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(axes) != n:
            raise FieldError("ax", axes, f"must be a sequence of {n} Axes, got {len(axes)}",
                             owner)
        return axes[0].figure, axes
    fig = _new_figure(fig, figsize)
    axes = fig.subplots(n, 1, squeeze=False, **subplots_kw)[:, 0]
    return fig, list(axes)


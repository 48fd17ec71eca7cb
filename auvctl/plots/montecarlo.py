"""Figures of a Monte Carlo study."""

from __future__ import annotations

import numpy as np

from ..errors import FieldError


def montecarlo_box(result, ax=None, metric: str = "total_mae"):
    """Box plot of a Monte Carlo study's ``metric`` ("total_mae" or "total_mse") per
    controller; returns the figure. Failed runs are left out of the boxes and counted in the
    tick labels."""
    if metric not in ("total_mae", "total_mse"):
        raise FieldError("metric", metric, "allowed: total_mae, total_mse",
                         "plots.montecarlo_box")
    if ax is None:              # a bare Figure: no pyplot state, renders with Agg
        from matplotlib.figure import Figure
        fig = Figure(figsize=(1.8 + 1.4 * len(result.controllers), 4.0))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    data = getattr(result, metric)
    values, labels = [], []
    for c, col in zip(result.controllers, result.columns, strict=True):
        x = np.asarray(data[c])
        fin = x[np.isfinite(x)]
        values.append(fin if fin.size else np.array([np.nan]))
        failed = int(np.sum(~np.isfinite(x)))
        labels.append(col.label + (f"\n({failed} failed)" if failed else ""))
    ax.boxplot(values, whis=(5, 95), showmeans=False)
    finite = np.concatenate([v[np.isfinite(v)] for v in values])
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 50:
        ax.set_yscale("log")       # a few diverging samples would flatten the boxes
    ax.set_xticks(range(1, len(labels) + 1), labels)
    unit = "m + deg" if metric == "total_mae" else "m² + deg²"
    ax.set_ylabel(f"{'Total MAE' if metric == 'total_mae' else 'Total MSE'} [{unit}]")
    ax.set_title(f"{result.scenario.name}: {result.runs} samples, seed {result.seed}"
                 "\nwhiskers 5–95 %")
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


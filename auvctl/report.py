"""Text reports: the metrics tables laid out like the paper's, bound violations, saturation,
the paper-cases summary and the Monte Carlo table. Pure formatting of results."""

from __future__ import annotations

from .paper import paper_table_key, paper_values
from .plots import case_title

ROWS = (("Total MAE", "total_mae", None), ("Total MSE", "total_mse", None),
        ("MAE(x_e) [m]", "mae", "x"), ("MSE(x_e) [m²]", "mse", "x"),
        ("MAE(y_e) [m]", "mae", "y"), ("MSE(y_e) [m²]", "mse", "y"),
        ("MAE(z_e) [m]", "mae", "z"), ("MSE(z_e) [m²]", "mse", "z"),
        ("MAE(ψ_e) [deg]", "mae", "psi"), ("MSE(ψ_e) [deg²]", "mse", "psi"),
        ("MAE(θ_e) [deg]", "mae", "theta"), ("MSE(θ_e) [deg²]", "mse", "theta"))


def table(header: list, rows: list) -> str:
    """A plain-text table: first column left-aligned, the others right-aligned."""
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    lines = []
    for k, r in enumerate([header] + rows):
        cells = [str(r[0]).ljust(widths[0])] + [str(c).rjust(w) for c, w in
                                                 zip(r[1:], widths[1:], strict=True)]
        lines.append("  ".join(cells).rstrip())
        if k == 0:
            lines.append("-" * len(lines[0]))
    return "\n".join(lines)


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def _value(m: dict, key: str, axis):
    return m[key] if axis is None else m[key][axis]


def run_label(run: dict) -> str:
    """``ISMC``, ``DIARC``; ``LARC-k`` for trial k of learning (k learning trials done)."""
    name = run["controller"].upper()
    if name == "LARC" or run["iteration"]:
        return f"{name}-{run['iteration']}"
    return name


def learning_table(runs: list) -> str:
    """One row per learning trial: totals and per-axis MAE, with the paper's where given."""
    header = ["Trial", "Total MAE", "Total MSE", "x_e", "y_e", "z_e", "θ_e", "ψ_e", "paper MAE"]
    rows = []
    for r in runs:
        m, p = r["metrics"], r["paper"]
        if m is None:
            rows.append([run_label(r)] + ["—"] * 8)
            continue
        rows.append([run_label(r), _fmt(m["total_mae"]), _fmt(m["total_mse"])]
                    + [_fmt(m["mae"][a]) for a in ("x", "y", "z", "theta", "psi")]
                    + [_fmt(p and p["total_mae"])])
    return table(header, rows)


def _main_runs(runs: list) -> list:
    """Runs shown in the paper-style table: every plain law, and of learning only LARC-1 and
    LARC-2 (the paper's columns); the learning table lists every trial."""
    return [r for r in runs if r["controller"] != "larc" or r["iteration"] in (1, 2)]


def format_report(summary: dict, scenario) -> str:
    """The human-readable report of :func:`auvctl.results.summary`: metrics table (with the
    paper's values for a paper case), bound violations, input saturation."""
    all_runs, case = summary["runs"], summary["case"]
    runs = _main_runs(all_runs)
    out = [f"Case: {scenario.name} — {case_title(scenario)} — {case['duration']:g} s at dt = "
           f"{case['dt']:g} s ({case['n_steps']} steps)"]
    names = [run_label(r) for r in runs]
    if all(r["metrics"] is None for r in runs):
        t_end = (case["n_steps"] - 1) * case["dt"]
        out.append(f"Note: no metrics — they average over t ≥ 100 s and this run ends at "
                   f"t = {t_end:.2f} s (use a duration above 100 s).")
    else:
        header, cols = ["Performance index"], []
        for name, r in zip(names, runs, strict=True):
            header.append(name)
            cols.append(r["metrics"])
            if r["paper"] is not None:
                header.append(f"{name} (paper)")
                cols.append(r["paper"])
        rows = [[label] + ["—" if m is None else f"{_value(m, key, axis):.4f}" for m in cols]
                for label, key, axis in ROWS]
        src = (f"; paper: {case['paper_table'].replace('table', 'Table ')}"
               if case["paper_table"] else "")
        out.append(f"Metrics over t ≥ 100 s (totals are sums of the five axes{src}):")
        out.append(table(header, rows))
    lim = scenario.limits
    bounds = (("pitch", f"pitch |θ| > {lim.pitch_max_deg:g}°"),
              ("u", f"u ∉ [0, {lim.u_max:g}] m/s"),
              ("v", f"|v| > {lim.vw_max:g} m/s"), ("w", f"|w| > {lim.vw_max:g} m/s"),
              ("q", f"|q| > {lim.qr_max:g} rad/s"), ("r", f"|r| > {lim.qr_max:g} rad/s"))
    rows = []
    for key, desc in bounds:
        row = [desc]
        for r in runs:
            v = r["violations"].get(key, {})
            row.append("none" if not v.get("count") else
                       f"{v['count']} (first t = {v['first_t']:.2f} s)")
        rows.append(row)
    out += ["", "Bound violations (samples beyond the bound, recorded; --strict stops on them):",
            table(["Bound"] + names, rows)]
    tm = lim.tau_max
    sat = (f"τ1 ∈ [0, {tm[0]:g}] N", f"|τ2| ≤ {tm[1]:g} N·m", f"|τ3| ≤ {tm[2]:g} N·m")
    rows = [[desc] + [f"{100 * r['saturation'][j]:.1f} %" for r in runs]
            for j, desc in enumerate(sat)]
    out += ["", "Inputs on their limits (fraction of samples):", table(["Input"] + names, rows)]
    learning = [r for r in all_runs if r["controller"] == "larc"]
    if learning:
        out += ["", "Learning trials (MAE over t ≥ 100 s; trial 0 is the base law alone; "
                "m and deg):", learning_table(learning)]
    return "\n".join(out)


def _column(result) -> str:
    """The paper's column name of a result: ISMC, DIARC, LARC-k (k learning trials)."""
    name = result.controller.upper()
    return f"{name}-{result.iteration}" if name == "LARC" else name


def paper_columns(results) -> dict:
    """{column: (our Metrics, the paper's values or None)} for one case; LARC-0 (the base law
    alone) is left out, and a paper table with a single "LARC" column gets it as LARC-1."""
    key = paper_table_key(results[0].scenario)
    out = {}
    for r in results:
        col = _column(r)
        if col == "LARC-0":
            continue
        out[col] = (r.metrics, paper_values(key, r.controller, r.iteration))
    return out


RATIOS = (("DIARC/ISMC", "DIARC", "ISMC"), ("LARC-1/DIARC", "LARC-1", "DIARC"),
          ("LARC-1/ISMC", "LARC-1", "ISMC"), ("LARC-2/DIARC", "LARC-2", "DIARC"),
          ("LARC-2/LARC-1", "LARC-2", "LARC-1"))


def ratios(columns: dict, side: int) -> dict:
    """Quotients of total MAE (and ``_mse`` of total MSE) between columns, from one side's
    own table (0: ours, 1: the paper's); a ratio whose columns are missing is left out."""
    out = {}
    for name, a, b in RATIOS:
        va, vb = (columns.get(a) or (None, None))[side], (columns.get(b) or (None, None))[side]
        if va is None or vb is None:
            continue
        get = (lambda m, k: getattr(m, k)) if side == 0 else (lambda m, k: m[k])
        out[name] = get(va, "total_mae") / get(vb, "total_mae")
        out[f"{name}_mse"] = get(va, "total_mse") / get(vb, "total_mse")
    return out


def paper_summary(cases: list) -> str:
    """Total MAE and MSE per paper case and column, ours beside the paper's, then the ratios
    the paper claims beside ours; ``cases`` is [(scenario, [SimResult, ...]), ...]. Fits 100
    columns."""
    header = ["Case (table)", "Column", "MAE", "paper", "MSE", "paper"]
    rows = []
    for sc, results in cases:
        key = paper_table_key(sc)
        label = f"{sc.name} ({key.replace('table', '') if key else '—'})"
        cols = paper_columns(results)
        for col, (m, p) in cols.items():
            rows.append([label, col, _fmt(m and m.total_mae), _fmt(p and p["total_mae"]),
                         _fmt(m and m.total_mse), _fmt(p and p["total_mse"])])
            label = ""
        ours, theirs = ratios(cols, 0), ratios(cols, 1)
        for name, _, _ in RATIOS:
            if name in ours:
                rows.append(["", name, _fmt(ours[name]), _fmt(theirs.get(name)),
                             _fmt(ours[name + "_mse"]), _fmt(theirs.get(name + "_mse"))])
    return table(header, rows)


def montecarlo_table(res) -> str:
    """The printed summary of a Monte Carlo study."""
    lines = [f"Monte Carlo: {res.scenario.name}, {res.runs} samples, seed {res.seed}, "
             f"{res.info.get('wall_s', 0):.1f} s",
             f"{'controller':<11}{'median MAE':>12}{'p95 MAE':>10}{'worst MAE':>11}"
             f"{'median MSE':>12}{'p95 MSE':>10}{'worst MSE':>11}{'failed':>8}"]
    for c in res.controllers:
        s = res.summary[c]
        a, b = s["total_mae"], s["total_mse"]
        lines.append(f"{c:<11}{a['median']:>12.4g}{a['p95']:>10.4g}{a['worst']:>11.4g}"
                     f"{b['median']:>12.4g}{b['p95']:>10.4g}{b['worst']:>11.4g}{s['failed']:>8d}")
    for a, row in res.wins.items():
        for b, frac in row.items():
            lines.append(f"{a} beats {b} (lower total MAE) in {100 * frac:.1f} % of samples")
    return "\n".join(lines)

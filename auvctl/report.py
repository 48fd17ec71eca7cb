"""Text reports: the metrics tables laid out like the paper's, bound violations, saturation,
the paper-cases summary and the Monte Carlo table. Pure formatting of results."""

from __future__ import annotations

import textwrap

from .columns import Column
from .paper import CASES, paper_table_key, paper_tables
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
    """``ISMC``, ``DIARC``; ``LARC-k`` for trial k of learning (k learning trials done):
    :attr:`auvctl.columns.Column.label` of the run record."""
    return Column.of(run).label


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
    return [r for r in runs if not Column.of(r).learns or r["iteration"] in (1, 2)]


def format_report(summary: dict, scenario) -> str:
    """The human-readable report of :func:`auvctl.files.summary`: metrics table (with the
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
                       f"{v['count']} from {v['first_t']:.2f} s")
        rows.append(row)
    out += ["", "Bound violations (samples beyond the bound from the first time; recorded, "
            "--strict stops on them):",
            table(["Bound"] + names, rows)]
    tm = lim.tau_max
    sat = (f"τ1 ∈ [0, {tm[0]:g}] N", f"|τ2| ≤ {tm[1]:g} N·m", f"|τ3| ≤ {tm[2]:g} N·m")
    rows = [[desc] + [f"{100 * r['saturation'][j]:.1f} %" for r in runs]
            for j, desc in enumerate(sat)]
    out += ["", "Inputs on their limits (fraction of samples):", table(["Input"] + names, rows)]
    learning = [r for r in all_runs if Column.of(r).learns]
    if learning:
        out += ["", "Learning trials (MAE over t ≥ 100 s; trial 0 is the base law alone; "
                "m and deg):", learning_table(learning)]
    return "\n".join(out)


# --------------------------------------------------------------------------- Tables 1–4

TABLE_COLUMNS = {"table4": ("LARC-2", "LARC-1", "DIARC", "ISMC")}
DEFAULT_COLUMNS = ("LARC", "DIARC", "ISMC")       # Tables 1–3: LARC = one learning trial
# (name, numerator, denominator); in Table 4 "LARC" is LARC-1 (one learning trial, as the
# "LARC" of Tables 1–3), and LARC-2/LARC-1 is added.
TABLE_RATIOS = (("LARC/DIARC", "LARC", "DIARC"), ("LARC/ISMC", "LARC", "ISMC"),
                ("DIARC/ISMC", "DIARC", "ISMC"))
TABLE4_RATIOS = (("LARC-2/LARC-1", "LARC-2", "LARC-1"),)


def table_columns(table_key: str) -> tuple:
    """The paper's column names of a table: Tables 1–3 LARC, DIARC, ISMC; Table 4 LARC-2,
    LARC-1, DIARC, ISMC."""
    return TABLE_COLUMNS.get(table_key, DEFAULT_COLUMNS)


def table_ratios(table_key: str) -> tuple:
    return TABLE_RATIOS + (TABLE4_RATIOS if table_key in TABLE_COLUMNS else ())


def _alias(col: str, table_key: str) -> str:
    return "LARC-1" if col == "LARC" and table_key in TABLE_COLUMNS else col


def _our_column(results, col: str):
    """The result of the paper's column ``col``: LARC = LARC-1; LARC-k the k-th learning
    trial; a plain law its run."""
    want = Column.parse(col.lower() if col != "LARC" else f"{col.lower()}-1")
    for r in results:
        got = Column.of(r)
        if got.key == want.key and got.paper_like:
            return r
    return None


def side_ratios(side: dict, table_key: str) -> dict:
    """Quotients of total MAE (and ``_mse`` of total MSE) between the columns of one side
    of a table ({column: metrics dict}); a ratio whose columns are missing is left out."""
    out = {}
    for name, a, b in table_ratios(table_key):
        va, vb = side.get(_alias(a, table_key)), side.get(_alias(b, table_key))
        if not va or not vb:
            continue
        out[name] = va["total_mae"] / vb["total_mae"]
        out[f"{name}_mse"] = va["total_mse"] / vb["total_mse"]
    return out


def table_doc(case: str, results) -> tuple:
    """(table key, {"ours", "paper", "ratios": {"ours", "paper"}, "case", "comparable"})
    of one paper case: every column of the paper's table with our metrics (shaped as
    ``auvctl simulate --json``: mae and mse per axis, total_mae, total_mse) beside the
    paper's, and the ratios from each side's own table. ``comparable`` is False when our
    run is not the paper's case as published (e.g. another duration)."""
    key = CASES[case][2]
    paper = paper_tables().get(key, {})
    ours, theirs = {}, {}
    for col in table_columns(key):
        r = _our_column(results, col)
        ours[col] = r.metrics.to_dict() if (r is not None and r.metrics is not None) else None
        theirs[col] = paper.get(col)
    return key, {"case": case, "comparable": paper_table_key(results[0].scenario) == key,
                 "ours": ours, "paper": theirs,
                 "ratios": {"ours": side_ratios(ours, key), "paper": side_ratios(theirs, key)}}


def _cell(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def markdown_table(header: list, rows: list) -> str:
    """A Markdown table, first column left-aligned and the others right-aligned, padded so
    that it reads as plain text too."""
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]

    def line(r):
        cells = [str(r[0]).ljust(widths[0])] + [str(c).rjust(w) for c, w in
                                                 zip(r[1:], widths[1:], strict=True)]
        return "| " + " | ".join(cells) + " |"

    rule = "|" + "|".join([":" + "-" * (widths[0] + 1)]
                          + ["-" * (w + 1) + ":" for w in widths[1:]]) + "|"
    return "\n".join([line(header), rule] + [line(r) for r in rows])


def tables_markdown(docs: dict, wall_s: float | None = None, note: str = "") -> str:
    """``tables.md``: per table, every performance index of every column, ours beside the
    paper's, then the ratios of total MAE and MSE, ours beside the paper's. Lines fit 100
    columns."""
    intro = ("Metrics over t ≥ 100 s (positions in m, angles in deg; totals are sums of the "
             "five axes). Columns as in the paper: in Tables 1–3 LARC is one learning trial on "
             "DIARC; Table 4 has LARC-1 and LARC-2. Ratios are quotients of total MAE (and of "
             "total MSE) computed from each side's own table; in Table 4 LARC/… uses LARC-1.")
    out = ["# Tables 1–4 of Guo et al. (2025): ours beside the paper's", "",
           textwrap.fill(intro, 100)]
    if note:
        out += ["", textwrap.fill(note, 100)]
    for key, doc in docs.items():
        cols = list(doc["ours"])
        title = f"## {key.replace('table', 'Table ')}: {case_label_text(doc['case'])}"
        if not doc["comparable"]:
            title += " (not the paper's case as published: compare with care)"
        out += ["", title, ""]
        header = ["Index"]
        for c in cols:
            header += [c, "paper"]
        rows = []
        for label, k, axis in ROWS:
            row = [label]
            for c in cols:
                for side in ("ours", "paper"):
                    m = doc[side][c]
                    row.append(_cell(None if m is None else _value(m, k, axis)))
            rows.append(row)
        out.append(markdown_table(header, rows))
        ours, theirs = doc["ratios"]["ours"], doc["ratios"]["paper"]
        rows = [[name, _cell(ours.get(name)), _cell(theirs.get(name)),
                 _cell(ours.get(name + "_mse")), _cell(theirs.get(name + "_mse"))]
                for name, _, _ in table_ratios(key)]
        out += ["", markdown_table(["Ratio", "MAE", "paper", "MSE", "paper"], rows)]
    if wall_s is not None:
        out += ["", f"Wall time of `auvctl reproduce`: {wall_s:.1f} s."]
    return "\n".join(out) + "\n"


def case_label_text(case: str) -> str:
    traj, dist, _ = CASES[case]
    return f"{case} ({'combined trajectory' if traj == 'combined' else 'helical dive'}, " \
           f"Disturbance {dist})"


def summary_table(docs: dict) -> str:
    """The printed summary: total MAE and MSE per table and column, ours beside the
    paper's, then the ratios the paper claims beside ours. Fits 100 columns."""
    header = ["Case (table)", "Column", "MAE", "paper", "MSE", "paper"]
    rows = []
    for key, doc in docs.items():
        label = f"{doc['case']} ({key.replace('table', '') if doc['comparable'] else '—'})"
        for col, m in doc["ours"].items():
            p = doc["paper"][col] if doc["comparable"] else None
            rows.append([label, col, _fmt(m and m["total_mae"]), _fmt(p and p["total_mae"]),
                         _fmt(m and m["total_mse"]), _fmt(p and p["total_mse"])])
            label = ""
        ours = doc["ratios"]["ours"]
        theirs = doc["ratios"]["paper"] if doc["comparable"] else {}
        for name, _, _ in table_ratios(key):
            if name in ours:
                rows.append(["", name, _fmt(ours[name]), _fmt(theirs.get(name)),
                             _fmt(ours[name + "_mse"]), _fmt(theirs.get(name + "_mse"))])
    return table(header, rows)


def paper_summary(cases: list) -> str:
    """:func:`summary_table` of ``cases`` = [(scenario, [SimResult, ...]), ...] (paper case
    names), fits 100 columns."""
    docs = {}
    for sc, results in cases:
        key, doc = table_doc(sc.name, results)
        docs[key] = doc
    return summary_table(docs)

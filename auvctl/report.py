"""Text reports: the metrics tables laid out like the paper's, bound violations, saturation,
the paper-cases summary and the Monte Carlo table. Pure formatting of results.

Every table has a column for every run, every trial of a learning run included; a learning
run's columns are named by :class:`auvctl.columns.Column` and every table's title names the
learning law and its base; the paper's value stands only beside the column it belongs to
(``paper`` of the run record: the paper's LARC as published, :attr:`Column.paper_like`).
Beside the totals (the paper's metric: metres plus degrees) stand the subtotals position
(x_e + y_e + z_e, m) and angle (θ_e + ψ_e, deg) of :func:`auvctl.metrics.subtotals`.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np

from .columns import Column
from .metrics import AXES, DIVERGED_M, T_START, subtotals, with_subtotals
from .paper import CASES, paper_table_key, paper_tables
from .plots import case_title

WIDTH = 100         # printed tables are wrapped (column blocks) to this many characters

ROWS = (("Total MAE", "total_mae", None), ("Total MSE", "total_mse", None),
        ("Position MAE [m]", "position_mae", None), ("Position MSE [m²]", "position_mse", None),
        ("Angle MAE [deg]", "angle_mae", None), ("Angle MSE [deg²]", "angle_mse", None),
        ("MAE(x_e) [m]", "mae", "x"), ("MSE(x_e) [m²]", "mse", "x"),
        ("MAE(y_e) [m]", "mae", "y"), ("MSE(y_e) [m²]", "mse", "y"),
        ("MAE(z_e) [m]", "mae", "z"), ("MSE(z_e) [m²]", "mse", "z"),
        ("MAE(ψ_e) [deg]", "mae", "psi"), ("MSE(ψ_e) [deg²]", "mse", "psi"),
        ("MAE(θ_e) [deg]", "mae", "theta"), ("MSE(θ_e) [deg²]", "mse", "theta"))
TOTALS_NOTE = ("totals are sums of the five axes, m + deg as the paper's; position = x_e + y_e "
               "+ z_e [m], angle = θ_e + ψ_e [deg]")


def _fill(text: str, indent: str = "") -> str:
    """``text`` wrapped to :data:`WIDTH`, never inside a word (file paths, ``LARC-1``)."""
    return textwrap.fill(text, WIDTH, subsequent_indent=indent, break_on_hyphens=False,
                         break_long_words=False)


def _one_table(header: list, rows: list) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    lines = []
    for k, r in enumerate([header] + rows):
        cells = [str(r[0]).ljust(widths[0])] + [str(c).rjust(w) for c, w in
                                                 zip(r[1:], widths[1:], strict=True)]
        lines.append("  ".join(cells).rstrip())
        if k == 0:
            lines.append("-" * len(lines[0]))
    return "\n".join(lines)


def table(header: list, rows: list, width: int | None = None, groups: list | None = None) -> str:
    """A plain-text table: first column left-aligned, the others right-aligned.

    With ``width``, a table wider than that is cut into blocks of columns (each repeating
    the first column, separated by a blank line) that fit; ``groups`` (lists of column
    indices ≥ 1, in order) are kept in one block (e.g. a run and the paper's value beside
    it)."""
    text = _one_table(header, rows)
    if width is None or max(len(line) for line in text.splitlines()) <= width:
        return text
    groups = groups or [[i] for i in range(1, len(header))]
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    blocks, block, used = [], [], widths[0]
    for g in groups:
        need = sum(widths[i] + 2 for i in g)
        if block and used + need > width:
            blocks.append(block)
            block, used = [], widths[0]
        block, used = block + list(g), used + need
    blocks.append(block)
    return "\n\n".join(_one_table([header[0]] + [header[i] for i in b],
                                   [[r[0]] + [r[i] for i in b] for r in rows]) for b in blocks)


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def _value(m: dict, key: str, axis):
    if axis is None and key not in m:      # an older record: no subtotals
        m = with_subtotals(m)
    return m[key] if axis is None else m[key][axis]


def run_label(run: dict) -> str:
    """``ISMC``, ``DIARC``; ``LARC-k`` for trial k of learning (k learning trials done):
    :attr:`auvctl.columns.Column.label` of the run record."""
    return Column.of(run).label


def _law_text(col: Column) -> str:
    return "the serial law (Eq. 4)" if col.method is None else f"the {col.law} law"


def _learning_groups(runs: list) -> dict:
    """{(controller, base, method, init): [iterations]} of the learning runs, in order."""
    groups: dict = {}
    for r in runs:
        col = Column.of(r)
        if col.learns:
            groups.setdefault((col.controller, col.base, col.method, r.get("init")),
                              []).append(col.iteration)
    return groups


def learning_legend(runs: list, paper: bool = False) -> list:
    """One sentence per learning run of ``runs`` (run records): its columns, the learning law,
    the base law it learns on and what its trial 0 is (the base law alone, or with the
    feedforward loaded by ``--ilc-init``). ``paper``: the case has the paper's values (then
    a learning run that is not the paper's LARC says it has none)."""
    lines = []
    for key, its in _learning_groups(runs).items():
        ctrl, base, method, init = key
        lo, hi = Column(ctrl, min(its), base, method), Column(ctrl, max(its), base, method)
        cols = lo.label if lo == hi else f"{lo.label} … {hi.label}"
        span = f"trial {lo.iteration}" if lo == hi else f"trials {lo.iteration}–{hi.iteration}"
        text = (f"{cols}: {span} of {ctrl.upper()}, {_law_text(lo)} learning on "
                f"{base.upper()}")
        # the paper's LARC: its law on its base from no feedforward, and (on a paper case)
        # with the paper's values (summary() drops them for other options of the law)
        has_paper = any(r.get("paper") for r in _group(runs, key) if Column.of(r).iteration)
        if lo.paper_like and init is None and (has_paper or not paper):
            text += " (the paper's LARC)"
        elif paper:
            text += " (not the paper's LARC: no paper values beside it)"
        text += (f"; trial 0 is {base.upper()} alone" if init is None else
                 f"; trial 0 is {base.upper()} with the feedforward loaded from {init} "
                 "(--ilc-init), trial k the k-th trial after it")
        lines.append(text + ".")
    return lines


def _group(runs: list, key: tuple) -> list:
    """The learning runs of one :func:`_learning_groups` key."""
    out = []
    for r in runs:
        col = Column.of(r)
        if col.learns and (col.controller, col.base, col.method, r.get("init")) == key:
            out.append(r)
    return out


def _law_short(runs: list) -> str:
    """``"; LARC: serial law on DIARC"`` (with ``", from FILE"`` for a loaded feedforward)
    for the titles of tables holding learning runs, else ""."""
    parts = []
    for (ctrl, base, method, init), _ in _learning_groups(runs).items():
        col = Column(ctrl, 0, base, method)
        parts.append(f"{ctrl.upper()}: {col.law} law on {base.upper()}"
                     + ("" if init is None else f", from the feedforward of {init}"))
    return "".join(f"; {t}" for t in parts)


def diverged_text(run: dict) -> str | None:
    """``"DIVERGED at t = 123.40 s"`` for a run record that diverged
    (:func:`auvctl.metrics.divergence`: |η_1e| > 5 m in the metrics' window), else None."""
    t = run.get("diverged_t")
    return None if t is None else f"DIVERGED at t = {t:.2f} s"


def diverged_lines(runs: list) -> list:
    """One line per diverged run of ``runs`` (run records), for under a table."""
    return [f"{run_label(r)}: {diverged_text(r)} (|η_1e| > {DIVERGED_M:g} m after "
            f"{T_START:g} s; its metrics are not a tracking result)"
            for r in runs if diverged_text(r)]


def learning_table(runs: list) -> str:
    """One row per learning trial: total, position and angle MAE, per-axis MAE and total MSE,
    with the paper's total MAE where the run has one; a line under it per diverged trial."""
    header = ["Trial", "Total MAE", "pos [m]", "ang [deg]", "x_e", "y_e", "z_e", "θ_e", "ψ_e",
              "Total MSE", "paper MAE"]
    rows = []
    for r in runs:
        m, p = r["metrics"], r["paper"]
        if m is None:
            rows.append([run_label(r)] + ["—"] * (len(header) - 1))
            continue
        rows.append([run_label(r)] + [_fmt(_value(m, k, None)) for k in
                                      ("total_mae", "position_mae", "angle_mae")]
                    + [_fmt(m["mae"][a]) for a in ("x", "y", "z", "theta", "psi")]
                    + [_fmt(m["total_mse"]), _fmt(p and p["total_mae"])])
    return "\n".join([table(header, rows, WIDTH)] + diverged_lines(runs))


def format_report(summary: dict, scenario) -> str:
    """The human-readable report of :func:`auvctl.files.summary`: which runs the columns are
    (learning law, base, trial 0), the metrics table with the subtotals (and the paper's
    values beside the runs they belong to, for a paper case), bound violations, input
    saturation — every run and every learning trial in each — and the learning trials."""
    runs, case = summary["runs"], summary["case"]
    out = [f"Case: {scenario.name} — {case_title(scenario)} — {case['duration']:g} s at dt = "
           f"{case['dt']:g} s ({case['n_steps']} steps)"]
    legend = learning_legend(runs, paper=bool(case.get("paper_table")))
    out += [_fill(line, "  ") for line in legend]
    law = _law_short(runs)
    names = [run_label(r) for r in runs]
    if all(r["metrics"] is None for r in runs):
        t_end = (case["n_steps"] - 1) * case["dt"]
        out.append(f"Note: no metrics — they average over t ≥ 100 s and this run ends at "
                   f"t = {t_end:.2f} s (use a duration above 100 s).")
    else:
        header, cols, groups = ["Performance index"], [], []
        for name, r in zip(names, runs, strict=True):
            header.append(name)
            cols.append(r["metrics"])
            groups.append([len(header) - 1])
            if r["paper"] is not None:
                header.append(f"{name} (paper)")
                cols.append(r["paper"])
                groups[-1].append(len(header) - 1)
        rows = [[label] + ["—" if m is None else f"{_value(m, key, axis):.4f}" for m in cols]
                for label, key, axis in ROWS]
        src = (f"; paper: {case['paper_table'].replace('table', 'Table ')}"
               if case["paper_table"] else "")
        out.append(_fill(f"Metrics over t ≥ 100 s ({TOTALS_NOTE}{src}{law}):"))
        out.append(table(header, rows, WIDTH, groups))
    out += diverged_lines(runs)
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
    out += ["", _fill("Bound violations (samples beyond the bound from the first time; "
                      f"recorded; with --strict one after t = 100 s fails the run{law}):"),
            table(["Bound"] + names, rows, WIDTH)]
    tm = lim.tau_max
    sat = (f"τ1 ∈ [0, {tm[0]:g}] N", f"|τ2| ≤ {tm[1]:g} N·m", f"|τ3| ≤ {tm[2]:g} N·m")
    rows = [[desc] + [f"{100 * r['saturation'][j]:.1f} %" for r in runs]
            for j, desc in enumerate(sat)]
    out += ["", _fill(f"Inputs on their limits (fraction of samples{law}):"),
            table(["Input"] + names, rows, WIDTH)]
    for key in _learning_groups(runs):
        ctrl, base, method, init = key
        trials = _group(runs, key)
        col = Column(ctrl, 0, base, method)
        zero = (f"{base.upper()} alone" if init is None else
                f"{base.upper()} with the feedforward of {init}")
        out += ["", _fill(f"Learning trials of {ctrl.upper()} ({col.law} law on "
                          f"{base.upper()}; trial 0 is {zero}; MAE over t ≥ 100 s, m and "
                          "deg):"),
                learning_table(trials)]
    return "\n".join(out)


# --------------------------------------------------------------------------- Tables 1–4

TABLE_COLUMNS = {"table4": ("LARC-2", "LARC-1", "DIARC", "ISMC")}
# Tables 1–3: the paper's LARC (one learning trial), DIARC and ISMC, with our LARC-2 (two
# trials, the paper has no value for it) beside them, as in Table 4
DEFAULT_COLUMNS = ("LARC-2", "LARC", "DIARC", "ISMC")
# (name, numerator, denominator); "LARC" is LARC-1 (one learning trial) in every table
TABLE_RATIOS = (("LARC/DIARC", "LARC", "DIARC"), ("LARC/ISMC", "LARC", "ISMC"),
                ("DIARC/ISMC", "DIARC", "ISMC"))
TABLE4_RATIOS = (("LARC-2/LARC-1", "LARC-2", "LARC-1"),)
# the ratios of subtotals beside those of the totals: "<ratio>_position_mae", ...
RATIO_SUBTOTALS = ("position_mae", "angle_mae")


def table_columns(table_key: str) -> tuple:
    """The column names of a table: Tables 1–3 LARC-2, LARC, DIARC, ISMC (the paper's LARC,
    DIARC, ISMC and our LARC-2); Table 4 LARC-2, LARC-1, DIARC, ISMC."""
    return TABLE_COLUMNS.get(table_key, DEFAULT_COLUMNS)


def table_ratios(table_key: str) -> tuple:
    """The ratios of a table (the same for every table; those whose columns a side lacks
    are left out of that side)."""
    return TABLE_RATIOS + TABLE4_RATIOS


def _alias(col: str, table_key: str) -> str:
    """A ratio's column as the table names it: LARC-1 is "LARC" in Tables 1–3, and "LARC"
    is "LARC-1" in Table 4."""
    cols = table_columns(table_key)
    if col not in cols:
        col = {"LARC": "LARC-1", "LARC-1": "LARC"}.get(col, col)
    return col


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
    """Quotients between the columns of one side of a table ({column: metrics dict}): of
    total MAE (the ratio's name), of total MSE (``<name>_mse``) and of the position and angle
    MAE (``<name>_position_mae``, ``<name>_angle_mae``); a ratio whose columns are missing
    is left out."""
    out = {}
    for name, a, b in table_ratios(table_key):
        va, vb = side.get(_alias(a, table_key)), side.get(_alias(b, table_key))
        if not va or not vb:
            continue
        out[name] = va["total_mae"] / vb["total_mae"]
        out[f"{name}_mse"] = va["total_mse"] / vb["total_mse"]
        for k in RATIO_SUBTOTALS:
            out[f"{name}_{k}"] = _value(va, k, None) / _value(vb, k, None)
    return out


def table_doc(case: str, results) -> tuple:
    """(table key, {"ours", "paper", "ratios": {"ours", "paper"}, "case", "comparable"})
    of one paper case: every column of the table (:func:`table_columns`) with our metrics
    (shaped as ``auvctl simulate --json``: mae and mse per axis, total_mae, position_mae,
    angle_mae, total_mse, position_mse, angle_mse) beside the paper's (None where the paper
    has no such column), and the ratios from each side's own table. ``comparable`` is False
    when our run is not the paper's case as published (e.g. another duration)."""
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
    """``tables.md``: per table, every performance index (totals, the position and angle
    subtotals, every axis) of every column, ours beside the paper's, then the ratios of total
    MAE and MSE and of the subtotals, ours beside the paper's. Lines fit 100 columns."""
    intro = (f"Metrics over t ≥ 100 s ({TOTALS_NOTE}). LARC is the paper's: the serial law "
             "(Eq. 4) learning on DIARC; LARC-k is LARC after k learning trials. Columns as "
             "in the paper, with LARC-2 added to Tables 1–3 (the paper gives no value for "
             "it): in Tables 1–3 LARC is one learning trial (LARC-1). Ratios are quotients of "
             "total MAE, total MSE, position MAE and angle MAE computed from each side's own "
             "table; LARC/… uses LARC-1.")
    out = ["# Tables 1–4 of Guo et al. (2025): ours beside the paper's", "",
           textwrap.fill(intro, 100)]
    if note:
        out += ["", textwrap.fill(note, 100)]
    for key, doc in docs.items():
        cols = list(doc["ours"])
        out += ["", f"## {key.replace('table', 'Table ')}: {case_label_text(doc['case'])}", ""]
        if not doc["comparable"]:
            out += ["Not the paper's case as published: compare with care.", ""]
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
        rows = [[name] + [_cell(side.get(name + suffix)) for suffix in
                          ("", "_mse", "_position_mae", "_angle_mae")
                          for side in (ours, theirs)]
                for name, _, _ in table_ratios(key)]
        out += ["", markdown_table(["Ratio", "MAE", "paper", "MSE", "paper", "pos MAE", "paper",
                                    "ang MAE", "paper"], rows)]
    if wall_s is not None:
        out += ["", f"Wall time of `auvctl reproduce`: {wall_s:.1f} s."]
    return "\n".join(out) + "\n"


def case_label_text(case: str) -> str:
    traj, dist, _ = CASES[case]
    return f"{case} ({'combined trajectory' if traj == 'combined' else 'helical dive'}, " \
           f"Disturbance {dist})"


def summary_table(docs: dict) -> str:
    """The printed summary: total MAE, the position [m] and angle [deg] MAE and total MSE per
    table and column, ours beside the paper's, then the same ratios, the paper's claims
    beside ours. Fits 100 columns."""
    header = ["Case (table)", "Column", "MAE", "paper", "pos [m]", "paper", "ang [deg]",
              "paper", "MSE", "paper"]
    keys = ("total_mae", "position_mae", "angle_mae", "total_mse")
    rows = []
    for key, doc in docs.items():
        label = f"{doc['case']} ({key.replace('table', '') if doc['comparable'] else '—'})"
        for col, m in doc["ours"].items():
            p = doc["paper"][col] if doc["comparable"] else None
            rows.append([label, col] + [_fmt(side and _value(side, k, None)) for k in keys
                                        for side in (m, p)])
            label = ""
        ours = doc["ratios"]["ours"]
        theirs = doc["ratios"]["paper"] if doc["comparable"] else {}
        for name, _, _ in table_ratios(key):
            if name in ours:
                rows.append(["", name] + [_fmt(side.get(name + suffix)) for suffix in
                                          ("", "_position_mae", "_angle_mae", "_mse")
                                          for side in (ours, theirs)])
    return table(header, rows)


def paper_summary(cases: list) -> str:
    """:func:`summary_table` of ``cases`` = [(scenario, [SimResult, ...]), ...] (paper case
    names), fits 100 columns."""
    docs = {}
    for sc, results in cases:
        key, doc = table_doc(sc.name, results)
        docs[key] = doc
    return summary_table(docs)


# --------------------------------------------------------------------------- Monte Carlo

def _quantile(x, q: float) -> float:
    """Linear-interpolation quantile with failures (+inf) as the largest values."""
    v = float(np.quantile(np.asarray(x, dtype=float), q))
    return math.inf if math.isnan(v) else v


def montecarlo_lines(res) -> list:
    """Lines for the Monte Carlo table of ``auvctl montecarlo`` (a
    :class:`~auvctl.montecarlo.MonteCarloResult`): what the learning columns are (law, base,
    trial 0), and the position [m] and angle [deg] subtotals of MAE (median, 95th percentile,
    worst over the samples; a failed run counts as +inf, as in the totals). Fits 100
    columns."""
    records = [{"controller": c.controller, "iteration": c.iteration, "base": c.base,
                "method": c.method} for c in res.columns]
    lines = [_fill(t, "  ") for t in learning_legend(records)]
    rows = []
    for c, col in zip(res.controllers, res.columns, strict=True):
        mae = np.asarray(res.mae[c], dtype=float).reshape(-1, len(AXES))
        sub = subtotals({a: mae[:, i] for i, a in enumerate(AXES)})
        row = [col.label]
        for k in ("position_mae", "angle_mae"):
            v = np.where(np.isnan(sub[k]), math.inf, sub[k])
            row += [f"{_quantile(v, q):.4g}" for q in (0.5, 0.95)] + [f"{np.max(v):.4g}"]
        rows.append(row)
    lines += ["MAE subtotals (position = x_e + y_e + z_e, angle = θ_e + ψ_e; the total is "
              "their sum):",
              table(["controller", "median pos [m]", "p95 pos", "worst pos", "median ang [deg]",
                     "p95 ang", "worst ang"], rows, WIDTH)]
    return lines

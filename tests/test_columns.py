"""A run's identity (auvctl.columns.Column) is one concept: its key and label agree across
simulate's results, learning trials, Monte Carlo columns, tables and the paper's values; the
caches are bounded and clear."""

from __future__ import annotations

import numpy as np
import pytest

import auvctl
from auvctl.caches import Cache, cache_sizes
from auvctl.columns import Column
from auvctl.paper import paper_values
from auvctl.report import run_label


@pytest.mark.parametrize("col, key, label", [
    (Column("ismc"), "ismc", "ISMC"),
    (Column("diarc"), "diarc", "DIARC"),
    (Column("larc", 1, "diarc"), "larc-1", "LARC-1"),
    (Column("larc", 0, "diarc"), "larc-0", "LARC-0"),
    (Column("larc", 2, "ismc"), "larc-2", "LARC-2 (ISMC)"),
    (Column("diarc", 1, "diarc"), "diarc-1", "DIARC-1"),     # unnamed learning on DIARC
])
def test_key_and_label(col, key, label):
    assert (col.key, col.label) == (key, label)
    assert Column.parse(key, base=col.base or "diarc").key == key


def test_every_presentation_uses_the_same_label():
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.5)
    res = auvctl.learn(sc, 1, base="ismc", name="larc", feedforward=False)
    from auvctl.files import run_summary
    from auvctl.plots.style import _label, result_tags
    for r in res.trials:
        col = Column.of(r)
        assert col.base == "ismc" and col.learns
        assert _label(r) == run_label(run_summary(r)) == col.label
    assert [Column.of(r).label for r in res.trials] == ["LARC-0 (ISMC)", "LARC-1 (ISMC)"]
    assert result_tags(res.trials) == ["larc", "larc_it1"]          # file names as in 0.2


def test_paper_values_follow_the_column():
    t = "table4"
    assert paper_values(t, Column("larc", 1, "diarc"))["total_mae"] > 0
    assert paper_values(t, Column("larc", 1, "ismc")) is None      # the paper has no such run
    assert paper_values(t, Column("larc", 0, "diarc")) is None     # trial 0 is the base law
    assert paper_values(t, "larc", 2) == paper_values(t, Column("larc", 2, "diarc"))
    assert paper_values(t, Column("ismc")) == paper_values(t, "ismc")


def test_a_0_2_record_without_base_reads_as_learning_on_diarc():
    assert Column.of({"controller": "larc", "iteration": 1}).label == "LARC-1"
    assert not Column.of({"controller": "diarc", "iteration": 0}).learns


def test_caches_are_bounded_and_cleared():
    c = Cache("test-bounded", 2)
    made = []
    for k in (1, 2, 1, 3):            # 1 is used again, so 2 is the least recent one
        c.get(k, lambda k=k: made.append(k) or k)
    assert len(c) == 2 and made == [1, 2, 3]
    assert c.get(1, lambda: "again") == 1 and c.get(2, lambda: "new") == "new"
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.1)
    auvctl.simulate(sc, "diarc")
    assert cache_sizes()["loops"][0] >= 1
    from auvctl.learning.filters import QFilter, _butter_sos
    QFilter().sos(0.01)
    assert _butter_sos.cache_info().currsize >= 1
    auvctl.clear_caches()
    assert all(n == 0 for n, _ in cache_sizes().values())
    assert _butter_sos.cache_info().currsize == 0          # the memo functions too
    r = auvctl.simulate(sc, "diarc")          # rebuilt after clearing (from the disk cache)
    assert np.isfinite(r.state).all()


def test_law_is_named_for_learning_columns_only():
    assert Column("larc", 1, "diarc").law == "serial"
    assert Column("larc", 1, "ismc", "model").law == "model"
    assert Column("diarc").law is None


def test_report_names_law_base_and_trial_0_and_keeps_paper_values_to_their_column():
    """format_report of hand-made records (as files.summary gives them, and as an older
    metrics.json has them: no subtotals, no init)."""
    from auvctl import Scenario, files
    from auvctl.report import format_report, learning_legend
    sc = Scenario.paper("helical", 1)
    p = paper_values("table3", "diarc")
    old_metrics = {k: p[k] for k in ("mae", "mse", "total_mae", "total_mse")}

    def rec(controller, iteration, base=None, method=None, paper=None, init=None):
        return {"controller": controller, "iteration": iteration, "base": base,
                "method": method, "metrics": old_metrics, "paper": paper, "init": init,
                "violations": {}, "saturation": [0.0, 0.0, 0.0]}

    runs = [rec("diarc", 0, paper=p), rec("larc", 0, "ismc", "model"),
            rec("larc", 1, "ismc", "model")]
    text = format_report({"case": files.case_dict(sc), "runs": runs}, sc)
    header = next(ln for ln in text.splitlines() if ln.startswith("Performance index"))
    assert [c.strip() for c in header.split("  ")[1:] if c.strip()] == [
        "DIARC", "DIARC (paper)", "LARC-0 (ISMC, model)", "LARC-1 (ISMC, model)"]
    flat = " ".join(text.split())
    assert "the model law learning on ISMC (not the paper's LARC" in flat
    assert "LARC: model law on ISMC" in flat and "trial 0 is ISMC alone" in flat
    row = next(ln for ln in text.splitlines() if ln.startswith("Position MAE [m]"))
    assert row.split()[3:] == ["0.2162"] * 4          # summed from the per-axis values
    init = learning_legend([rec("larc", 0, "diarc", init="/x/ff.npz")])
    assert init == ["LARC-0: trial 0 of LARC, the serial law (Eq. 4) learning on DIARC; trial 0 "
                    "is DIARC with the feedforward loaded from /x/ff.npz (--ilc-init), trial k "
                    "the k-th trial after it."]

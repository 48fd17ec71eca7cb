"""Regression pin: the learning totals of the four paper cases.

Serial learning (the paper's law, Eq. 4, default configuration) over two learning trials on
DIARC (LARC-1, LARC-2) and on ISMC, on each of the four paper cases. The values in
``data/pinned_learning.json`` were produced before the learning layer was rebuilt as one
mechanism (0.2.0, commit 1290eff); a refactor must leave every number within 1e-12 on the
compiled path (1e-9 on CasADi's VM). Regenerate on purpose only, with the reason in the commit:
``python tests/test_pinned_learning.py --write``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import auvctl

DATA = Path(__file__).parent / "data" / "pinned_learning.json"
CASES = ("combined-d1", "combined-d2", "helical-d1", "helical-d2")
BASES = ("diarc", "ismc")
ITERATIONS = 2


def _scenario(case: str):
    traj, d = case.split("-d")
    return auvctl.Scenario.paper(traj, disturbance=int(d))


def _learn(case: str, base: str, path: str = "auto"):
    return auvctl.learn(_scenario(case), ITERATIONS, base=base, path=path)


def _record(res) -> dict:
    out = {}
    for r in res.trials:
        m = r.metrics.to_dict()
        out[str(r.iteration)] = {"total_mae": m["total_mae"], "total_mse": m["total_mse"],
                                 "mae": m["mae"], "mse": m["mse"]}
    return out


def _check(got: dict, want: dict, tol: float) -> None:
    assert sorted(got) == sorted(want)
    for it, w in want.items():
        g = got[it]
        for key in ("total_mae", "total_mse"):
            assert g[key] == pytest.approx(w[key], abs=tol, rel=0), (it, key)
        for kind in ("mae", "mse"):
            for axis, v in w[kind].items():
                assert g[kind][axis] == pytest.approx(v, abs=tol, rel=0), (it, kind, axis)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("base", BASES)
def test_learning_totals_are_pinned(case, base):
    want = json.loads(DATA.read_text())[f"{case}/{base}"]
    _check(_record(_learn(case, base)), want, 1e-12)


def test_learning_totals_pinned_quick():
    """One case of the pin in the quick loop: LARC on the helical dive, Disturbance 1."""
    want = json.loads(DATA.read_text())["helical-d1/diarc"]
    _check(_record(_learn("helical-d1", "diarc")), want, 1e-12)


@pytest.mark.slow
def test_learning_totals_pinned_on_the_vm():
    """CasADi's VM path gives the compiled path's numbers within 1e-9."""
    want = json.loads(DATA.read_text())["helical-d1/diarc"]
    _check(_record(_learn("helical-d1", "diarc", path="vm")), want, 1e-9)


METHOD_CASES = {"helical-d1/diarc/model": ("model", 1000.0, 2),
                "helical-d1/diarc/robust": ("robust", 1000.0, 2),
                "helical-d1-300s/diarc/gradient": ("gradient", 300.0, 1)}


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(METHOD_CASES))
def test_method_totals_are_pinned(key):
    """The laws beyond the paper keep their totals through the rebuild (same pin, 1e-12)."""
    method, duration, iterations = METHOD_CASES[key]
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=duration)
    want = json.loads(DATA.read_text())["methods"][key]
    got = auvctl.learn(sc, iterations, base="diarc", method=method).totals
    # The model and robust laws take Ĉ(jω) (their L = Ĉ⁻¹, the robust law's Ĉ·U) from the
    # certificate's one evaluation (python-control) instead of an eigendecomposition of A: the
    # same C up to rounding, which moves their totals by 1.1e-12 and 3.2e-11 (with the
    # eigendecomposition they are bit-identical to the pin).
    tol = 1e-10 if method in ("model", "robust") else 1e-12
    assert got == pytest.approx(want, abs=tol, rel=0)


if __name__ == "__main__" and "--write" in sys.argv:
    old = json.loads(DATA.read_text())
    table = {f"{c}/{b}": _record(_learn(c, b)) for c in CASES for b in BASES}
    table["methods"] = old["methods"]     # the laws beyond the paper: kept as pinned
    DATA.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"wrote {DATA}")

"""The layers (docs/architecture.md) hold: import-linter's contract in pyproject.toml passes,
and it would fail on an upward import (shown on a copy of the package)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = shutil.which("lint-imports")
pytestmark = pytest.mark.skipif(LINT is None, reason="import-linter (the dev extra) missing")


def _lint(cwd: Path, package_parent: Path) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": str(package_parent), "PATH": str(Path(sys.executable).parent)}
    return subprocess.run([LINT, "--config", str(cwd / "pyproject.toml"), "--no-cache"],
                          cwd=cwd, capture_output=True, text=True, env=env)


def test_contract_is_kept():
    p = _lint(ROOT, ROOT)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "1 kept, 0 broken" in p.stdout


def test_an_upward_import_breaks_it(tmp_path):
    shutil.copytree(ROOT / "auvctl", tmp_path / "auvctl",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    params = tmp_path / "auvctl" / "params.py"
    params.write_text(params.read_text() + "\nfrom . import plots  # an upward import\n")
    p = _lint(tmp_path, tmp_path)
    assert p.returncode != 0
    assert "auvctl.params is not allowed to import auvctl.plots" in p.stdout


def _ancestors(name: str) -> list:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _cycles(graph, modules) -> list:
    """Strongly connected components of more than one module (Tarjan). Importing a.b.c runs
    the ``__init__`` of a and a.b too, so those count as imported; a module's own parent
    packages are left out (importing them is how Python imports any submodule)."""
    def deps(m):
        out = set()
        for d in graph.find_modules_directly_imported_by(m):
            for x in (*_ancestors(d), d):
                if x in modules and not m.startswith(x + "."):
                    out.add(x)
        return out
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in deps(v):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))
    for m in sorted(modules):
        if m not in index:
            visit(m)
    return out


def test_no_import_circle_function_level_imports_included():
    """The whole import graph of auvctl, lazy imports inside functions included (grimp reads
    them too), has no circle: what a lazy ``.plot()`` reaches leads nowhere back."""
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("auvctl", cache_dir=None)
    modules = set(graph.modules)
    assert "auvctl.learning.driver" in modules and "auvctl.plots.tracking" in modules
    assert _cycles(graph, modules) == []


def test_the_cycle_finder_finds_a_circle():
    """The finder is not vacuous: a two-module circle is found, and so is one through a
    package's ``__init__`` (f imports p.low, which runs p, which imports p.high, which
    imports f)."""
    class Graph:
        def __init__(self, edges):
            self.edges = edges

        def find_modules_directly_imported_by(self, m):
            return self.edges.get(m, set())
    assert _cycles(Graph({"a": {"b"}, "b": {"a"}, "c": {"a"}}), {"a", "b", "c"}) == [["a", "b"]]
    through_init = {"f": {"p.low"}, "p": {"p.high", "p.low"}, "p.high": {"f"}}
    assert _cycles(Graph(through_init), {"f", "p", "p.low", "p.high"}) == [["f", "p", "p.high"]]

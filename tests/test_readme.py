"""The README runs as written: every ```python block executes (after a bare ``import auvctl``
the names it uses are there), and the commands it names exist."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from auvctl.cli import build_parser  # noqa: E402

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


def test_readme_has_python_snippets():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_python_snippet_runs(i):
    namespace: dict = {}
    try:
        exec(compile(BLOCKS[i], f"README.md python block {i}", "exec"), namespace)
    finally:
        plt.close("all")


def test_commands_in_the_readme_exist():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    named = set(re.findall(r"^auvctl ([a-z-]+)", README, flags=re.M))
    named |= set(re.findall(r"`auvctl ([a-z-]+)", README))
    assert {"simulate", "reproduce", "montecarlo", "ilc-check"} <= named
    assert named <= set(sub.choices), named - set(sub.choices)

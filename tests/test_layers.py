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

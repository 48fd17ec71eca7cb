"""Every deprecated alias (auvctl/_deprecations.py) still works and warns, and none outlives
the version its warning promises to remove it in."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest
from packaging.version import Version

import auvctl
from auvctl import _deprecations

ALIASES = sorted(_deprecations.RENAMED)


def _import_fresh(old: str):
    """``from auvctl import <old>`` as if for the first time in this process."""
    sys.modules.pop(f"auvctl.{old}", None)
    auvctl.__dict__.pop(old, None)
    return getattr(importlib.__import__("auvctl", fromlist=[old]), old)


@pytest.mark.parametrize("old", ALIASES)
def test_alias_works_and_warns(old):
    new, removal = _deprecations.RENAMED[old]
    with pytest.warns(DeprecationWarning, match=rf"auvctl\.{old} is deprecated .*removed "
                                                rf"in {removal}; use auvctl\.{new}"):
        module = _import_fresh(old)
    target = importlib.import_module(f"auvctl.{new}")
    # the new module itself, or a shim whose names are the new module's objects
    shared = [n for n in dir(module) if not n.startswith("_") and hasattr(target, n)]
    assert module is target or (shared and all(getattr(module, n) is getattr(target, n)
                                                for n in shared))


@pytest.mark.parametrize("old", ALIASES)
def test_alias_is_removed_by_its_version(old):
    """Fails once the package reaches the removal version: delete the alias (its module or
    its entry in auvctl/__init__.py, and its row in _deprecations.RENAMED) and say so in the
    CHANGELOG."""
    _, removal = _deprecations.RENAMED[old]
    assert Version(auvctl.__version__) < Version(removal), (
        f"auvctl.{old} was to be removed in {removal}; this is {auvctl.__version__}")


def test_new_names_import_without_warnings():
    code = ("import warnings; warnings.simplefilter('error', DeprecationWarning); "
            "import auvctl, auvctl.files, auvctl.plots, auvctl.report")
    subprocess.run([sys.executable, "-c", code], check=True)


def _trigger(old: str):
    """Use the deprecated spelling ``old`` once."""
    from auvctl.controllers import DIARCGains
    from auvctl.learning import SerialILC, design
    from auvctl.simulator import Loop
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.05)
    if old == "DIARCGains(nu=...)":
        return DIARCGains(nu=(1.0, 2.0, 3.0)).nu_norm == (1.0, 2.0, 3.0)
    if old == "Loop(compile=...)":
        return Loop(sc, auvctl.DIARC(), compile="vm").path == "casadi-vm"
    if old == "auvctl montecarlo --path":
        from auvctl.cli.common import warn_deprecated
        warn_deprecated("montecarlo", "--path")
        return True
    if old == "RunSpec.learning()":
        return isinstance(auvctl.RunSpec().learning(), SerialILC)
    if old == "Design.certified":
        from types import SimpleNamespace

        from auvctl.learning.design import Design
        d = Design("s", "diarc", 1.0, 0.15, 2, 0.1, SimpleNamespace(holds=True), {})
        return d.certified is True and design is not None
    if old == "learn(ilc=...)":
        return len(auvctl.learn(sc, 0, ilc=SerialILC()).trials) == 1
    if old == "run_montecarlo(ilc=...)":
        from auvctl.montecarlo import run_montecarlo
        with pytest.raises(auvctl.FieldError, match="duration"):   # validated after the alias
            run_montecarlo(sc, ("larc",), runs=1, ilc=SerialILC())
        return True
    raise AssertionError(f"no trigger for {old!r}: add one here")


@pytest.mark.parametrize("old", sorted(_deprecations.NAMES))
def test_deprecated_name_works_warns_and_has_a_removal_version(old, capsys):
    new, removal = _deprecations.NAMES[old]
    with pytest.warns(DeprecationWarning, match=rf"removed in auvctl {removal}; use"):
        assert _trigger(old)
    assert Version(auvctl.__version__) < Version(removal), (
        f"{old} was to be removed in {removal}; this is {auvctl.__version__}")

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
    from auvctl.learning import SerialILC, design
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.05)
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
    if old.endswith('.plot("signals")') or old.startswith(("MonteCarloResult.plot(",
                                                            "Certificate.plot(")):
        return _old_plot_kind(old, sc)
    raise AssertionError(f"no trigger for {old!r}: add one here")


def _old_plot_kind(old: str, sc) -> bool:
    """A .plot() kind of 0.3 (auvctl.plots.kinds.OLD_KINDS) draws the figure of its new name."""
    from types import SimpleNamespace

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from auvctl import frequency
    from auvctl.columns import Column
    from auvctl.montecarlo import MonteCarloResult
    kind = old.split('"')[1]
    if old.startswith("ILCResult"):
        fig = auvctl.learn(sc, 0).plot(kind)
    elif old.startswith("MonteCarloResult"):
        stub = SimpleNamespace(controllers=("diarc",), columns=(Column("diarc"),), runs=2,
                               seed=0, scenario=sc, total_mae={"diarc": np.array([1.0, 2.0])})
        fig = MonteCarloResult.plot(stub, kind)
    else:
        w = np.geomspace(0.01, 10.0, 20)
        C = np.broadcast_to(np.eye(3) / (1.0 + 1j * w[:, None, None]), (1, 20, 3, 3))
        resp = {("diarc", "helix"): {"omega": w, "labels": ["scenario"], "C": C}}
        fig = frequency.certificate(resp, (0.4, 0.4, 0.3), 0.15, 2, sc).plot(kind)
    plt.close("all")
    return fig is not None


@pytest.mark.parametrize("old", sorted(_deprecations.NAMES))
def test_deprecated_name_works_warns_and_has_a_removal_version(old, capsys):
    new, removal = _deprecations.NAMES[old]
    with pytest.warns(DeprecationWarning, match=rf"removed in auvctl {removal}; use"):
        assert _trigger(old)
    assert Version(auvctl.__version__) < Version(removal), (
        f"{old} was to be removed in {removal}; this is {auvctl.__version__}")


# --- deprecated names out of the allowed lists; aliases after `import auvctl` (issue 17) ---

def test_deprecated_keywords_are_read_from_the_table():
    assert _deprecations.keywords("learn") == {"ilc"}
    assert _deprecations.keywords("DIARCGains") == frozenset()      # removed in 0.4.0
    assert _deprecations.keywords("RunSpec") == frozenset()


def test_a_removed_spelling_is_refused_in_one_line_saying_what_to_use(capsys):
    """The three spellings whose deprecation ran out in 0.4.0 (_deprecations.REMOVED)."""
    from auvctl.cli import main
    from auvctl.controllers import DIARCGains
    from auvctl.simulator import Loop
    assert set(_deprecations.REMOVED) == {"DIARCGains(nu=...)", "Loop(compile=...)",
                                          "auvctl montecarlo --path"}
    for old, (_, removal) in _deprecations.REMOVED.items():
        assert Version(removal) <= Version(auvctl.__version__), old
    with pytest.raises(auvctl.FieldError) as info:
        auvctl.RunSpec(gains={"diarc": {"nu": [1.0, 2.0, 3.0]}})
    assert "diarc.DIARCGains(nu=...) was removed in auvctl 0.4.0; use nu_norm" in info.value.why
    with pytest.raises(auvctl.FieldError) as info:
        auvctl.RunSpec(gains={"diarc": {"bogus": 1.0}})
    allowed = info.value.why.split("keys among ", 1)[1].split(", ")
    assert "nu_norm" in allowed and "nu" not in allowed
    with pytest.raises(TypeError, match="nu"):
        DIARCGains(nu=(1.0, 2.0, 3.0))
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.05)
    with pytest.raises(TypeError, match="compile"):
        Loop(sc, auvctl.DIARC(), compile="vm")
    assert main(["montecarlo", "--path", "vm", "--runs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("auvctl montecarlo: error: --path: vm: auvctl montecarlo --path was "
                           "removed in auvctl 0.4.0; use --sim-path"), err


def test_a_recorded_config_of_0_2_with_nu_is_still_read():
    spec = auvctl.RunSpec.from_dict({"gains": {"diarc": {"nu": [1.0, 2.0, 3.0]}}})
    assert spec.gains == {"diarc": {"nu_norm": [1.0, 2.0, 3.0]}}
    assert spec.base_law("diarc").gains.nu_norm == (1.0, 2.0, 3.0)


@pytest.mark.parametrize("old", ["results", "ilc", "ilc_methods", "io"])
def test_aliases_answer_after_import_auvctl(old):
    """``import auvctl`` then ``auvctl.<old>.<name>``: works, with one warning at the caller."""
    new, _ = _deprecations.RENAMED[old]
    code = ("import warnings, auvctl\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            f"    mod = auvctl.{old}\n"
            "dep = [x for x in w if issubclass(x.category, DeprecationWarning)]\n"
            f"assert len(dep) == 1 and 'use auvctl.{new}' in str(dep[0].message), dep\n"
            "assert dep[0].filename == '<string>', dep[0].filename\n"
            "print(sorted(n for n in dir(mod) if not n.startswith('_'))[:3])\n")
    if old == "results":
        code += "assert mod.case_dataset is auvctl.files.case_dataset\n"
    subprocess.run([sys.executable, "-c", code], check=True)

"""The renamed modules that still answer to their old names, and when the old names go.

One table: ``auvctl/__init__.py`` (attribute aliases such as ``auvctl.io``), the alias
modules (``auvctl/results.py``) and ``tests/test_deprecations.py`` read it; that test fails
once ``auvctl.__version__`` reaches an alias's removal version, so no alias outlives the
version its warning promises. Imports nothing of auvctl.
"""

from __future__ import annotations

import warnings

#: old module name (under ``auvctl.``) → (new module name, the version that removes the old).
RENAMED: dict[str, tuple[str, str]] = {
    "io": ("files", "0.5.0"),         # shadowed the standard library; an attribute alias
    "results": ("files", "0.5.0"),    # the module auvctl/results.py
    "ilc": ("learning", "0.5.0"),     # the serial law: auvctl/ilc.py
    "ilc_methods": ("learning", "0.5.0"),   # the laws beyond the paper: auvctl/ilc_methods.py
}

#: deprecated spellings that are not modules (keywords, methods, flags) → (what to use, the
#: version that removes them). tests/test_deprecations.py triggers each one.
NAMES: dict[str, tuple[str, str]] = {
    "RunSpec.learning()": ("RunSpec.learning_law()", "0.5.0"),
    "Design.certified": ("Design.holds", "0.5.0"),
    "learn(ilc=...)": ("learn(method=...)", "0.5.0"),
    "run_montecarlo(ilc=...)": ("run_montecarlo(law=...)", "0.5.0"),
    # the .plot() kinds of 0.3 that were not named as the figure files (auvctl.plots.kinds)
    'ILCResult.plot("signals")': ('ILCResult.plot("learned_signals")', "0.5.0"),
    'MonteCarloResult.plot("box")': ('MonteCarloResult.plot("montecarlo_box")', "0.5.0"),
    'Certificate.plot("bound")': ('Certificate.plot("ilc_certificate_bound")', "0.5.0"),
    'Certificate.plot("nyquist")': ('Certificate.plot("ilc_certificate_nyquist")', "0.5.0"),
}


#: spellings whose deprecation ran out → (what to use, the version that removed them): refused
#: in one line saying what to write instead (a recorded config.json of an older version is
#: still read: :func:`auvctl.spec.RunSpec.from_dict` translates it).
REMOVED: dict[str, tuple[str, str]] = {
    "DIARCGains(nu=...)": ("nu_norm", "0.4.0"),
    "Loop(compile=...)": ("Loop(path=...)", "0.4.0"),
    "auvctl montecarlo --path": ("--sim-path", "0.4.0"),
}


def removed_message(old: str) -> str:
    """Why the spelling ``old`` (a key of :data:`REMOVED`) is refused, and what to use."""
    new, removal = REMOVED[old]
    return f"{old} was removed in auvctl {removal}; use {new}"


def message(old: str) -> str:
    """The deprecation message of the old module name ``old``."""
    new, removal = RENAMED[old]
    return f"auvctl.{old} is deprecated and will be removed in {removal}; use auvctl.{new}"


def warn(old: str, stacklevel: int = 2) -> None:
    """Warn (DeprecationWarning) that the module name ``old`` is deprecated; ``stacklevel``
    counts from the caller of this function, as for :func:`warnings.warn`."""
    warnings.warn(message(old), DeprecationWarning, stacklevel=stacklevel + 1)


def name_message(old: str) -> str:
    """The deprecation message of the spelling ``old`` (a key of :data:`NAMES`)."""
    new, removal = NAMES[old]
    return f"{old} is deprecated and will be removed in auvctl {removal}; use {new}"


def warn_name(old: str, stacklevel: int = 2) -> None:
    """Warn (DeprecationWarning) that the spelling ``old`` is deprecated."""
    warnings.warn(name_message(old), DeprecationWarning, stacklevel=stacklevel + 1)


def keywords(owner: str) -> frozenset:
    """The deprecated keywords of ``owner`` (a class or function name) in :data:`NAMES`
    (``"DIARCGains(nu=...)"`` → ``{"nu"}``): still accepted, never listed as allowed."""
    out = set()
    for old in NAMES:
        head, sep, rest = old.partition("(")
        if sep and head == owner and rest.endswith("=...)"):
            out.add(rest[:-len("=...)")])
    return frozenset(out)

"""Sphinx configuration for the auvctl documentation.

Build (warnings are errors, as in ``tests/test_docs.py``)::

    python3 -m sphinx -W --keep-going -b html docs docs/_build/html

The API reference (``api.rst``) is generated from the package's numpydoc docstrings. The
modules it covers are listed once, in :data:`API_MODULES` below; adding a module to the
package means adding one line there (``tests/test_docs.py`` fails while a module of the
package is in neither :data:`API_MODULES` nor :data:`API_EXCLUDED`).
"""

from __future__ import annotations

import importlib
import inspect
import re

import auvctl

# -- Project -----------------------------------------------------------------------------

project = "auvctl"
author = "the auvctl developers"
copyright = "2026, the auvctl developers"
release = auvctl.__version__
version = ".".join(release.split(".")[:2])

# -- The API reference: the one list of documented modules -------------------------------

#: Modules of the public API, in the order of the layers (core, studies, presentation).
#: Each entry is (module, one-line summary for the section heading). This is the only list:
#: ``api.rst`` is filled from it when the docs are built.
API_MODULES: list[tuple[str, str]] = [
    ("auvctl", "top-level names"),
    # core
    ("auvctl.errors", "the exception for bad input and the shared checkers"),
    ("auvctl.conventions", "names and constants shared by the layers"),
    ("auvctl.columns", "a run's identity: controller, learning base, iteration"),
    ("auvctl.caches", "bounded process-wide caches and clear_caches()"),
    ("auvctl.budget", "requests bounded up front: steps, memory and time estimated"),
    ("auvctl.vehicle", "vehicle model descriptions and derived regressors"),
    ("auvctl.vehicle.description", "what a vehicle model is: declarations, θ_i, φ_i, checks"),
    ("auvctl.vehicle.loading", "model files, built-in vehicles and their pickles"),
    ("auvctl.vehicle.text", "the derivation shown as text, LaTeX or JSON"),
    ("auvctl.vehicle.expressions", "CasADi expressions as readable text or LaTeX"),
    ("auvctl.vehicles", "built-in vehicle models"),
    ("auvctl.vehicles.paper", "the paper's vehicle (Eqs. 2, 20-21)"),
    ("auvctl.params", "vehicle parameters, belief and bounds"),
    ("auvctl.model", "the CasADi plant"),
    ("auvctl.reference", "reference trajectories"),
    ("auvctl.disturbance", "external disturbances"),
    ("auvctl.guidance", "path errors, FFC-LOS and the kinematics law"),
    ("auvctl.adaptation", "projection, rate limits and least squares"),
    ("auvctl.controllers", "dynamics-law registry"),
    ("auvctl.controllers.base", "the dynamics-law interface"),
    ("auvctl.controllers.diarc", "DIARC"),
    ("auvctl.controllers.ismc", "integral sliding mode"),
    ("auvctl.controllers.tunable", "gains as inputs of the compiled loop"),
    ("auvctl.scenarios", "the world a controller acts in"),
    ("auvctl.simulator", "the closed loop"),
    ("auvctl.compiled", "C code generation and the compile cache"),
    ("auvctl.metrics", "MAE and MSE as the paper's tables define them"),
    # studies
    ("auvctl.startup", "the start-up blend off the path"),
    ("auvctl.spec", "the one run specification"),
    ("auvctl.prerun", "pre-run checks: the gains and the disturbance against the vehicle"),
    ("auvctl.learning", "learning over trials: one law interface, registry and driver"),
    ("auvctl.learning.base", "Trial, LearningLaw and the registry of laws"),
    ("auvctl.learning.driver", "the one trial driver, learn() and ILCResult"),
    ("auvctl.learning.filters", "Q filter, start-up taper, held input, FFT filters"),
    ("auvctl.learning.serial", "the paper's serial law (Eq. 4)"),
    ("auvctl.frequency", "closed-loop linearisation and the convergence certificate"),
    ("auvctl.measured", "the model error measured on recorded learning trials"),
    ("auvctl.loops", "the cascade (inner velocity and kinematics loops) by python-control"),
    ("auvctl.protocols", "the comparison protocols and DIARC's ablation"),
    ("auvctl.learning.surrogate", "the belief model: Ĉ(jω), filter banks, trial replay"),
    ("auvctl.learning.model", "model-based learning with virtual trials"),
    ("auvctl.learning.robust", "learning what repeats"),
    ("auvctl.learning.gradient", "adjoint learning on the belief trial map"),
    ("auvctl.learning.design", "the model-based filter chosen by the certificate"),
    ("auvctl.montecarlo", "Monte Carlo comparisons"),
    ("auvctl.workers", "samples on workers that may be lost: bounded windows, resubmission"),
    ("auvctl.journal", "a study's journal: finished samples on disk, for --resume"),
    ("auvctl.paper", "the paper's cases and published numbers"),
    ("auvctl.reproduce", "the paper's four cases"),
    # presentation
    ("auvctl.plots", "figures from results"),
    ("auvctl.plots.style", "colours, labels and titles"),
    ("auvctl.plots.kinds", "the figure kinds of .plot(), named like the files"),
    ("auvctl.plots.tracking", "figures of simulation runs"),
    ("auvctl.plots.paper", "the paper's figures"),
    ("auvctl.plots.learning", "figures of serial learning"),
    ("auvctl.plots.loops", "Bode and step figures of the cascade"),
    ("auvctl.plots.certificate", "figures of the ILC design and certificate"),
    ("auvctl.plots.montecarlo", "figures of a Monte Carlo study"),
    ("auvctl.report", "tables and text"),
    ("auvctl.files", "files: atomic writes, configurations, time series"),
]

#: Modules of the package deliberately left out of the API reference, with the reason.
API_EXCLUDED: dict[str, str] = {
    "auvctl.cli": "the auvctl command (and its submodules); documented by `auvctl --help`",
    "auvctl.results": "deprecated alias of auvctl.files (removed in 0.5.0)",
    "auvctl.ilc": "deprecated alias of auvctl.learning (removed in 0.5.0)",
    "auvctl.ilc_methods": "deprecated alias of auvctl.learning (removed in 0.5.0)",
}

_API_MARKER = ".. auvctl-api-modules::"


def _reexport_table(modname: str) -> list[str]:
    """rST lines: a table of the names a package re-exports, linked to where they live."""
    mod = importlib.import_module(modname)
    names = [n for n in getattr(mod, "__all__", []) if not n.startswith("_")]
    rows = []
    for name in names:
        obj = getattr(mod, name)
        home = getattr(obj, "__module__", None)
        if home is None or home == modname or not (inspect.isclass(obj)
                                                   or inspect.isfunction(obj)):
            continue
        role = "class" if inspect.isclass(obj) else "func"
        summary = (inspect.getdoc(obj) or "").strip().splitlines()
        summary = summary[0] if summary else ""
        rows.append((f":py:{role}:`{modname}.{name} <{home}.{obj.__qualname__}>`",
                     summary.replace("|", "\\|")))
    if not rows:
        return []
    out = ["", f"Names re-exported by ``{modname}`` (documented where they are defined):", "",
           ".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
           "   * - Name", "     - Summary"]
    for ref, summary in rows:
        out += [f"   * - {ref}", f"     - {summary}"]
    return out + [""]


def _api_sections() -> str:
    """rST for every module of :data:`API_MODULES`: heading, automodule, re-exports."""
    lines: list[str] = []
    for modname, summary in API_MODULES:
        try:
            mod = importlib.import_module(modname)
        except ImportError:
            mod = None  # autodoc reports the failed import as a warning
        title = f"``{modname}`` — {summary}"
        lines += ["", title, "-" * len(title), "", f".. automodule:: {modname}"]
        is_package = hasattr(mod, "__path__")
        if is_package:
            # A package: document only what it defines itself; what it re-exports is
            # documented once, in its defining module, and linked from a table.
            lines += ["   :ignore-module-all:"]
        lines += _reexport_table(modname) if is_package else []
    return "\n".join(lines) + "\n"


def _inject_api(app, docname, source):
    if docname == "api" and _API_MARKER in source[0]:
        source[0] = source[0].replace(_API_MARKER, _api_sections())


# The docstrings write formulas as plain Unicode text, readable in ``help()``, and use |x| for an
# absolute value; reStructuredText would read "|x|" as a substitution reference (the project
# defines none) and fail the build. Bars in running text are therefore escaped before parsing;
# inline literals (``...``), literal blocks (after "::"), table rows and line blocks are left
# untouched.
_BAR = re.compile(r"(``.*?``)|\|")


def _escape_bars(app, what, name, obj, options, lines):
    literal_indent = None  # indentation of the paragraph that opened a literal block
    for k, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not line.strip() or indent > literal_indent:
                continue
            literal_indent = None
        if line.rstrip().endswith("::"):
            literal_indent = indent
        text = line.strip()
        in_table = text.startswith(("+-", "+=", "| ")) or (text.startswith("|")
                                                          and text.endswith("|"))
        if "|" in line and not in_table:
            lines[k] = _BAR.sub(lambda m: m.group(1) or "\\|", line)


def setup(app):
    app.connect("source-read", _inject_api)
    app.connect("autodoc-process-docstring", _escape_bars)
    return {"parallel_read_safe": True}


# -- General -----------------------------------------------------------------------------

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# -- autodoc and napoleon (numpydoc style) -------------------------------------------------

autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "member-order": "bysource",
}
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_class_signature = "mixed"
# Dataclass fields are described in each class's "Attributes"/"Parameters" section. Napoleon
# renders "Attributes" as attribute entries (not :ivar: fields, which mangle the docstrings'
# combined entries such as "lo, hi : ndarray").
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = False
napoleon_use_rtype = False
napoleon_preprocess_types = False

# -- HTML --------------------------------------------------------------------------------

html_theme = "alabaster"
html_title = f"auvctl {release}"
html_static_path: list[str] = []

"""The documentation builds without a single warning, covers the package, and cites nothing
outside the repository."""

from __future__ import annotations

import importlib.util
import pathlib
import pkgutil
import subprocess
import sys

import auvctl

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _docs_conf():
    spec = importlib.util.spec_from_file_location("auvctl_docs_conf", DOCS / "conf.py")
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    return conf


def test_docs_build_without_warnings(tmp_path):
    import myst_parser  # noqa: F401  (the dev extra: a missing builder fails, never skips)
    import sphinx  # noqa: F401
    out = tmp_path / "html"
    warnings = tmp_path / "warnings.txt"
    # -E: read every source afresh; -W: a warning is an error; --keep-going: report them all.
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html",
         "-w", str(warnings), str(DOCS), str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )
    logged = warnings.read_text() if warnings.exists() else ""
    assert proc.returncode == 0 and not logged.strip(), (
        f"sphinx-build failed (exit {proc.returncode}):\n{logged}\n{proc.stderr}")
    assert (out / "index.html").is_file()
    api = (out / "api.html").read_text(encoding="utf-8")
    for modname, _ in _docs_conf().API_MODULES:
        assert f'id="module-{modname}"' in api, f"{modname} missing from the API reference"
    assert 'id="auvctl.learn"' in api, "auvctl.learn missing from the API reference"


def test_api_reference_lists_every_module():
    """Every module of the package is either documented or excluded on purpose, and every
    listed module exists: edit API_MODULES / API_EXCLUDED in docs/conf.py."""
    conf = _docs_conf()
    listed = [m for m, _ in conf.API_MODULES]
    assert len(listed) == len(set(listed)), "a module is listed twice in API_MODULES"
    on_disk = {"auvctl"} | {
        m.name for m in pkgutil.walk_packages(auvctl.__path__, prefix="auvctl.")
        if not any(part.startswith("_") for part in m.name.split("."))
    }

    def excluded(name):  # a submodule of an excluded package (auvctl.cli.*) is excluded too
        parts = name.split(".")
        return any(".".join(parts[:k]) in conf.API_EXCLUDED for k in range(1, len(parts) + 1))

    undocumented = sorted(m for m in on_disk - set(listed) if not excluded(m))
    assert not undocumented, (
        f"modules neither in API_MODULES nor in API_EXCLUDED (docs/conf.py): {undocumented}")
    stale = sorted(m for m in set(listed) | set(conf.API_EXCLUDED) if m not in on_disk)
    assert not stale, f"docs/conf.py lists modules that do not exist: {stale}"


# Spelled in pieces so that this file does not contain the strings it looks for.
_FORBIDDEN = ("DESIGN" + ".md", ".." + "/shared")


def _repository_files():
    """The repository's files: tracked plus untracked-but-not-ignored (git's view), without
    .git and docs/history; without git, every file under the root except build output."""
    try:
        listing = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, check=True, timeout=60).stdout.decode()
        rels = [pathlib.Path(p) for p in listing.split("\0") if p]
    except (OSError, subprocess.SubprocessError):
        rels = [p.relative_to(ROOT) for p in ROOT.rglob("*")
                if not any(part in {".git", "__pycache__", "_build"}
                           or part.endswith(".egg-info") for part in p.relative_to(ROOT).parts)]
    for rel in rels:
        if rel.parts[:1] == (".git",) or rel.parts[:2] in {("docs", "history"),
                                                           ("docs", "_build")}:
            continue
        path = ROOT / rel
        if path.is_file():
            yield path, rel


def test_no_citation_outside_the_repository():
    """Nothing in the repository points at notes that users never see."""
    hits = []
    for path, rel in _repository_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            for needle in _FORBIDDEN:
                if needle in line:
                    hits.append(f"{rel}:{lineno}: {line.strip()[:100]}")
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


# --- auvctl.learn documented with its real signature; every module reachable (issue 17) ----

def test_learn_is_in_the_api_page_with_every_law_option():
    import inspect
    import re

    from auvctl.learning import LAWS, law_class
    assert ".. autofunction:: auvctl.learn" in (DOCS / "api.rst").read_text(encoding="utf-8")
    sig = inspect.signature(auvctl.learn)
    var_kw = [p.name for p in sig.parameters.values() if p.kind is p.VAR_KEYWORD]
    assert var_kw == ["law_options"]                 # the laws' own fields, nothing else
    doc = inspect.getdoc(auvctl.learn)
    for name in sig.parameters:                      # every keyword is documented
        assert re.search(rf"^{re.escape(name if name != 'law_options' else '**law_options')}"
                         rf"\b", doc, re.M), name
    section = doc.split("**law_options", 1)[1].split("Returns", 1)[0]
    for law in LAWS:                                 # and every built-in law's options
        cls = law_class(law)
        line = section.split(f"``{law}``", 1)[1].split(";", 1)[0]     # its bullet
        for option in cls.options():
            assert f"``{option}``" in line, (law, option)


def test_import_auvctl_reaches_every_documented_module():
    names = [m for m, _ in _docs_conf().API_MODULES if m != "auvctl"]
    code = ("import functools, auvctl\n"
            f"for m in {names!r}:\n"
            "    got = functools.reduce(getattr, m.split('.')[1:], auvctl)\n"
            "    if m == 'auvctl.learning.design':   # the function design() of that module\n"
            "        got = __import__('sys').modules[got.__module__]\n"
            "    assert got.__name__ == m, (m, got.__name__)\n"
            "assert set(dir(auvctl)) >= {'files', 'report', 'reproduce', 'results'}\n")
    subprocess.run([sys.executable, "-c", code], check=True)

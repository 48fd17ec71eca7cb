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

"""docs/extending.md runs as written: its files are written, its Python blocks execute, its
commands succeed — a dynamics law, a learning law from a user's file through the API and
``auvctl simulate --ilc-method FILE.py:Class`` (recorded with its SHA-256), a vehicle model
file and a disturbance file, none of them editing auvctl."""

from __future__ import annotations

import hashlib
import json
import re
import shlex
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from auvctl.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```(python|console)\n(.*?)```", PAGE, flags=re.S)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("extending")
    (d / "examples").symlink_to(ROOT / "examples")
    for kind, text in BLOCKS:             # the files first: the blocks use them
        first = text.splitlines()[0]
        if kind == "python" and first.startswith("# file: "):
            (d / first.removeprefix("# file: ").strip()).write_text(text)
    return d


def test_the_page_has_the_four_extensions():
    heads = re.findall(r"^## (.+)$", PAGE, flags=re.M)
    assert heads == ["A dynamics law", "A learning law", "A vehicle", "A disturbance"]
    assert sum(1 for k, _ in BLOCKS if k == "console") >= 3


@pytest.mark.parametrize("i", [i for i, (k, t) in enumerate(BLOCKS)
                               if k == "python" and not t.startswith("# file: ")])
def test_python_block_runs(i, scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    monkeypatch.syspath_prepend(str(scratch))
    exec(compile(BLOCKS[i][1], f"docs/extending.md block {i}", "exec"), {})
    sys.modules.pop("my_law", None)


@pytest.mark.parametrize("i", [i for i, (k, _) in enumerate(BLOCKS) if k == "console"])
def test_console_block_runs(i, scratch, monkeypatch, capsys):
    monkeypatch.chdir(scratch)
    for line in BLOCKS[i][1].splitlines():
        argv = shlex.split(line.removeprefix("$ "))
        assert argv[0] == "auvctl"
        code = main(argv[1:])
        out, err = capsys.readouterr()
        assert code == 0, (line, err)


def test_the_user_law_reached_simulate_and_was_recorded(scratch, monkeypatch, capsys):
    monkeypatch.chdir(scratch)
    line = next(t for k, t in BLOCKS if k == "console" and "--ilc-method" in t)
    argv = shlex.split(line.strip().removeprefix("$ "))[1:] + ["--json"]
    assert main(argv) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [r["iteration"] for r in runs] == [0, 1]
    assert runs[1]["metrics"]["total_mae"] < runs[0]["metrics"]["total_mae"]
    cfg = json.loads((scratch / "run" / "config.json").read_text())
    rec = cfg["files"]["ilc_method"]
    assert rec["class"] == "ScalarILC"
    assert rec["sha256"] == hashlib.sha256((scratch / "my_law.py").read_bytes()).hexdigest()
    assert cfg["spec"]["ilc_method"].endswith("my_law.py:ScalarILC")
    assert cfg["spec"]["ilc_cutoff"] == 0.1
    # the law's own validation is a one-line error on the flag
    assert main(argv[:-1] + ["--ilc-gains", "0.5,0.5,0.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("auvctl simulate: error: --ilc-gains: ") and "not used by" in err


def test_the_user_law_runs_in_a_study_on_worker_processes(scratch, monkeypatch, capsys):
    """A law from FILE.py travels to the workers by value, as user trajectories do."""
    monkeypatch.chdir(scratch)
    argv = ["montecarlo", "--runs", "2", "--workers", "2", "--duration", "120", "--dt", "0.05",
            "--controller", "diarc,larc", "--iterations", "1", "--ilc-method",
            "my_law.py:ScalarILC", "--json", "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    assert doc["info"]["learning"]["method"] == "scalar"
    one = main(argv[:4] + ["1"] + argv[5:])
    assert one == 0
    assert json.loads(capsys.readouterr().out)["summary"] == doc["summary"]   # same numbers

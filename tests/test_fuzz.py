"""A short seeded run of the CLI fuzz harness (tests/fuzz_harness.py; the long run is
benchmarks/bench_fuzz.py): every command with generated bad inputs, bad files and injected
faults, each case asserted to meet the exit-code contract (exit code, one error line of the
CLI's shape, no traceback, one JSON document under --json).

Most cases run in this process through ``auvctl.cli.main`` (what the subprocess runs, less
the interpreter start-up); the cases that need a real process — a non-UTF-8 argument, an
environment, a file-size limit, Ctrl-C — run in a subprocess. Cases the harness lists as
known failures (``fuzz_harness.KNOWN``) and those whose outcome depends on timing are left
to the benchmark.
"""

from __future__ import annotations

import fuzz_harness as fh
import pytest

SEED = 0
POOL = 600            # cases drawn; the selection below takes a spread of them
PER_COMMAND = 6       # in-process cases per command, each from another generator


def _generator(case: fh.Case) -> str:
    return case.id.split("/")[1]


def _select():
    """(in-process cases, subprocess cases): per command up to PER_COMMAND in-process
    cases of distinct generators, and one subprocess case of each fault kind."""
    cases = [c for c in fh.generate(POOL, SEED) if c.known() is None and not c.timing]
    local, seen = [], set()
    for c in cases:
        key = (c.command, _generator(c))
        if c.subprocess_only or key in seen:
            continue
        if sum(1 for x in local if x.command == c.command) < PER_COMMAND:
            seen.add(key)
            local.append(c)
    kinds = {"quick": ("/argv/not-utf8/", "/env/world-writable/", "/env/missing/",
                       "/python/"),
             "slow": ("/out/fsize:", "/sigint/running/", "plot/out/fsize", "/env/so-is-dir/")}
    remote = {}
    for speed, marks in kinds.items():
        remote[speed] = []
        for mark in marks:
            pick = next((c for c in cases if mark in c.id and c not in remote[speed]
                         and c not in local and (c.subprocess_only or mark == "/python/")),
                        None)
            if pick is not None:
                remote[speed].append(pick)
    return local, remote


LOCAL, REMOTE = _select()


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    folders = fh.Base(tmp_path_factory.mktemp("fuzz-base"))
    folders.build()
    return folders


def _check(outcomes):
    bad = [f"{o.case.id}: {o.klass} ({o.detail}); reproduce: {o.case.reproducer()}"
           for o in outcomes if o.klass != "ok"]
    assert not bad, "\n".join(bad)


def test_the_selection_covers_every_command_and_fault():
    assert {c.command for c in LOCAL} == set(fh.COMMANDS)
    assert 40 <= len(LOCAL) <= 60
    assert len(REMOTE["quick"]) == 4 and len(REMOTE["slow"]) == 4
    assert len({c.id for c in LOCAL + REMOTE["quick"] + REMOTE["slow"]}) \
        == len(LOCAL) + 8


def test_generation_is_seeded():
    a, b = fh.generate(80, 3), fh.generate(80, 3)
    assert [c.id for c in a] == [c.id for c in b]
    assert [c.argv for c in a] == [c.argv for c in b]
    assert [c.id for c in a] != [c.id for c in fh.generate(80, 4)]


def test_fuzz_in_process(base, tmp_path):
    _check(fh.run_cases(LOCAL, tmp_path, base, mode="inprocess"))


def test_fuzz_subprocess(base, tmp_path):
    _check(fh.run_cases(REMOTE["quick"], tmp_path, base, jobs=2, timeout=120))


# The failures the long run found in 0.4.1's development, by (seed, id); each is fixed and
# must stay fixed (the CHANGELOG lists them).
FOUND = {0: ("simulate/netcdf/--ilc-init/ff-no-attrs/19",
             "plot/netcdf/case/timeseries.nc/learning-list/364",
             "cache/env/manifest-junk:deep-list/info --json/32"),
         1: ("plot/number/--dpi/'--'/139", "regressors/argv/huge-value/369",
             "simulate/netcdf/--ilc-init/learning-list/351")}


def test_the_failures_found_by_the_long_run_stay_fixed(base, tmp_path):
    cases = []
    for seed, ids in FOUND.items():
        by_id = {c.id: c for c in fh.generate(500, seed)}
        cases += [by_id[i] for i in ids]
    _check(fh.run_cases(cases, tmp_path, base, jobs=2, timeout=120))


@pytest.mark.slow
def test_fuzz_subprocess_faults(base, tmp_path):
    """A write that fails half-way (file-size limit) exits 1 in one line; Ctrl-C in a run
    exits 130 in one line."""
    _check(fh.run_cases(REMOTE["slow"], tmp_path, base, jobs=2, timeout=180))


# ------------------------------------------------------------------ the classifier itself

CASE = fh.Case("simulate/x/y/0", ["simulate", "--dt", "nan"], fh.BAD)
LINE = "auvctl simulate: error: --dt: nan: must be a finite number > 0"


@pytest.mark.parametrize("code, out, err, klass", [
    (2, "", LINE + "\n", "ok"),
    (2, "", "auvctl simulate: warning: --dt: 0.05: above 0.04 s\n" + LINE + "\n", "ok"),
    (2, "", "auvctl: error: unrecognized arguments: --x (see 'auvctl --help')\n", "ok"),
    (0, "", "", "wrong-exit"),
    (1, "", "auvctl simulate: simulation failed: x\n", "wrong-exit"),
    (None, "", "", "timeout"),
    (2, "", "Traceback (most recent call last):\n  File x\nValueError: x\n", "traceback"),
    (1, "", "auvctl simulate: internal error: KeyError: 'a' (set AUVCTL_DEBUG=1 ...)\n",
     "internal"),
    (2, "", LINE + "\n" + LINE + "\n", "multi-line"),
    (2, "", "some library: a warning\n" + LINE + "\n", "multi-line"),
    (2, "", LINE + "\nauvctl simulate: note: after the error\n", "multi-line"),
    (2, "", "auvctl simulate: --dt is bad\n", "bad-shape"),
    (2, "", "auvctl simulate: interrupted\n", "bad-shape"),
])
def test_classify(code, out, err, klass):
    assert fh.classify(CASE, code, out, err)[0] == klass


def test_classify_json_and_help():
    run = fh.Case("simulate/success/run/0", ["simulate", "--json"], fh.OK)
    assert fh.classify(run, 0, '{"runs": []}\n', "")[0] == "ok"
    assert fh.classify(run, 0, '{"runs": []}\n{"runs": []}\n', "")[0] == "bad-json"
    assert fh.classify(run, 0, "table\n", "")[0] == "bad-json"
    helped = fh.Case("simulate/success/--help/0", ["simulate", "--help"], fh.OK)
    assert fh.classify(helped, 0, "usage: ...\n", "")[0] == "ok"
    assert fh.classify(helped, 0, "10 {'option_strings': ['--dt']}", "")[0] == "bad-help"
    verdict = fh.Case("ilc-check/vector/--ilc-gains/'2,2,2'/0", ["ilc-check"],
                      frozenset({0, 1}))
    assert fh.classify(verdict, 1, "sup = 1.2: does not hold\n", "")[0] == "ok"
    assert fh.classify(CASE, 1, "", "")[0] == "wrong-exit"
    ctrl_c = fh.Case("simulate/sigint/running/0", ["simulate"], frozenset({130}))
    assert fh.classify(ctrl_c, 130, "", "auvctl simulate: interrupted in f.py:d\n")[0] == "ok"
    assert fh.classify(ctrl_c, -2, "", "")[0] == "wrong-exit"


@pytest.mark.parametrize("command", ["simulate", "montecarlo", "ilc-check", "ilc-design"])
def test_help_shows_a_percent_sign_as_text(command, capsys):
    """A bare '%' in a field's help (--dt: '10 %') is argparse's format character: shown
    escaped, the help is the text, not argparse's internals."""
    from auvctl.cli import main
    assert main([command, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "more than 10 % and ISMC diverges" in out and "{'" not in out

"""Compiled C path against CasADi's VM: agreement, determinism, cache and fallback."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

from auvctl import compiled
from auvctl import controllers as ctrl_mod
from auvctl.scenarios import Scenario
from auvctl.simulator import CHUNK, Loop, simulate

needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


def _assert_close(a, b, rtol=1e-9):
    """Relative agreement; the absolute floor rtol × max|b| covers zero crossings."""
    a, b = np.asarray(a), np.asarray(b)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * float(np.max(np.abs(b), initial=0)))


@needs_cc
@pytest.mark.parametrize("controller", ["ismc", "diarc"])
def test_compiled_matches_vm(controller):
    # 2000 steps = two full chunks; 1234 steps also exercises the padded last chunk
    for duration in (20.0, 12.34):
        scn = Scenario.paper("helical", 1, duration=duration)
        rc = simulate(scn, controller, path="compiled")
        rv = simulate(scn, controller, path="vm")
        assert rc.info["path"] == "compiled" and rv.info["path"] == "casadi-vm"
        assert rc.info["compile"]["so"] and rc.info["compile"]["flags"].startswith("-O3")
        assert rc.state.shape == (scn.n_steps, 10)
        _assert_close(rc.state, rv.state)
        _assert_close(rc.tau, rv.tau)
        _assert_close(rc.errors, rv.errors)
        for key in rv.internals:
            _assert_close(rc.internals[key], rv.internals[key])


@needs_cc
def test_metrics_agree_and_repeat_bit_identical():
    scn = Scenario.paper("combined", 2, duration=101.0, dt=0.02)
    a = simulate(scn, "diarc", path="compiled")
    b = simulate(scn, "diarc", path="compiled")
    v1 = simulate(scn, "diarc", path="vm")
    v2 = simulate(scn, "diarc", path="vm")
    assert np.array_equal(a.state, b.state) and np.array_equal(a.errors, b.errors)
    assert np.array_equal(v1.state, v2.state)
    assert a.metrics.total_mae == b.metrics.total_mae
    assert a.metrics.total_mae == pytest.approx(v1.metrics.total_mae, rel=1e-9)
    assert a.metrics.total_mse == pytest.approx(v1.metrics.total_mse, rel=1e-9)


@needs_cc
def test_one_compiled_function_serves_numeric_changes():
    """Belief, phases and x0 are numeric inputs: the same library, and still the VM's numbers."""
    from auvctl.params import make_belief
    base = Scenario.paper("helical", 1, duration=10.0)
    other = base.replace(belief=make_belief(base.true_params, "random", seed=5),
                         disturbance=base.disturbance.with_phase((1.0, 2.0)),
                         x0=(2.5, -1.0, 6.0, 0, 0, 0.01, 0, 0, 0, 0))
    r1 = simulate(base, "ismc", path="compiled")
    r2 = simulate(other, "ismc", path="compiled")
    assert r1.info["compile"]["so"] == r2.info["compile"]["so"]
    assert not np.array_equal(r1.state, r2.state)
    _assert_close(r2.state, simulate(other, "ismc", path="vm").state)


@needs_cc
def test_cache_hit_and_key(tmp_path):
    x = ca.SX.sym("x", 3)
    fn = ca.Function("tiny", [x], [ca.sin(x) * 2 + x[0]], ["x"], ["y"])
    f1, i1 = compiled.compile_function(fn, folder=tmp_path)
    f2, i2 = compiled.compile_function(fn, folder=tmp_path)
    f3, i3 = compiled.compile_function(fn, "-O1", folder=tmp_path)
    assert i1["path"] == i2["path"] == "compiled"
    assert not i1["cached"] and i2["cached"] and i2["compile_s"] == 0.0
    assert i1["so"] == i2["so"] != i3["so"]          # flags are part of the key
    assert i1["flags"] == "-O3 -ffp-contract=off -fPIC -shared"
    v = np.array([0.1, -2.0, 3.0])
    assert np.array_equal(f1(v).full(), fn(v).full())
    assert not list(tmp_path.glob(".*"))              # no temporary files left behind


@needs_cc
def test_loop_kernel_equals_mapaccum_chunk(tmp_path):
    """The C loop kernel has build_chunk's signature and results, for any small step."""
    from auvctl.simulator import build_chunk
    z, t, ilc, world = (ca.SX.sym("z", 3), ca.SX.sym("t"), ca.SX.sym("ilc", 9),
                        ca.SX.sym("world", 2))
    z_next = ca.vertcat(z[1], z[2] * world[0] + ca.sin(t), z[0] - ilc[4] + world[1] * z[2])
    log = ca.vertcat(z, t * 2, ilc[8])
    step = ca.Function("toy_step", [z, t, ilc, world], [z_next * 0.5, log],
                       ["z", "t", "ilc", "world"], ["z_next", "log"])
    n = 7
    kernel, info = compiled.compile_loop(step, n, folder=tmp_path, strict=True)
    chunk = build_chunk(step, n)
    assert info["path"] == "compiled" and kernel.name_in() == chunk.name_in()
    assert [kernel.size_out(i) for i in range(2)] == [chunk.size_out(i) for i in range(2)]
    rng = np.random.default_rng(0)
    args = (rng.normal(size=3), rng.normal(size=(1, n)), rng.normal(size=(9, n)),
            rng.normal(size=2))
    for a, b in zip(kernel(*args), chunk(*args), strict=True):
        assert np.array_equal(a.full(), b.full())
    with pytest.raises(ValueError, match="loop step"):
        compiled.loop_source(ca.Function("bad", [z], [z]), n)


def test_cse_keeps_results_bit_identical():
    scn = Scenario.paper("combined", 1, duration=1.0)
    from auvctl.simulator import build_step, world_vector
    law = ctrl_mod.make("diarc")
    raw = build_step(scn, law)
    merged = compiled.cse_function(raw)
    assert merged.n_instructions() < raw.n_instructions()
    z0 = np.concatenate([scn.x0, np.zeros(3), law.initial_state(scn.belief)])
    rng = np.random.default_rng(1)
    for _ in range(5):
        z = z0 + 0.05 * rng.normal(size=z0.size)
        args = (z, float(rng.uniform(0, 1000)), np.zeros(9), world_vector(scn))
        for a, b in zip(raw(*args), merged(*args), strict=True):
            assert np.array_equal(a.full(), b.full())


def test_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.delenv("AUVCTL_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compiled.cache_dir() == tmp_path / "xdg" / "auvctl"
    monkeypatch.setenv("AUVCTL_CACHE_DIR", str(tmp_path / "mine"))
    assert compiled.cache_dir() == tmp_path / "mine"


@pytest.mark.parametrize("cc", ["/nonexistent/bin/cc", "false"])
def test_fallback_to_vm_with_warning(monkeypatch, tmp_path, cc):
    """No compiler (or one that fails): the VM Function comes back with one warning line."""
    monkeypatch.setenv("CC", cc)
    monkeypatch.setenv("AUVCTL_CACHE_DIR", str(tmp_path / "fresh"))
    scn = Scenario.paper("helical", None, duration=3.0)
    with pytest.warns(RuntimeWarning, match="CasADi VM") as rec:
        loop = Loop(scn, ctrl_mod.make("ismc"))
    assert len(rec) == 1 and "\n" not in str(rec[0].message)
    assert loop.path == "casadi-vm" and loop.compile_info["path"] == "casadi-vm"
    assert loop.compile_info["error"]
    t, log = loop.run(scn)
    assert log.shape[0] == scn.n_steps and np.isfinite(log).all()
    with pytest.raises(compiled.CompileError):
        Loop(scn, ctrl_mod.make("ismc"), path="compiled")
    # the VM path never looks for a compiler
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Loop(scn, ctrl_mod.make("ismc"), path="vm").path == "casadi-vm"


def test_bad_path_names():
    scn = Scenario.paper("helical", None, duration=1.0)
    with pytest.raises(ValueError, match="path"):
        simulate(scn, "ismc", path="gpu")
    with pytest.raises(ValueError, match="compile"):
        Loop(scn, ctrl_mod.make("ismc"), path="fast")


def test_chunk_is_the_documented_size():
    assert CHUNK == 1000


def test_loop_path_vm():
    scn = Scenario.paper("helical", 1, duration=1.0)
    loop = Loop(scn, ctrl_mod.make("ismc"), path="vm")
    assert loop.path == "casadi-vm"


# --- a verified cache (issue 18): manifest checked before load, rebuild, VM fallback --------

def _errors_total(res):
    return float(np.abs(res.errors).sum())


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A private, empty cache folder for this test (and none of its libraries loaded yet)."""
    from pathlib import Path

    from auvctl.caches import clear_caches

    def use(name):
        folder = Path(tmp_path) / name
        monkeypatch.setenv("AUVCTL_CACHE_DIR", str(folder))
        clear_caches()
        return folder

    yield use
    clear_caches()


def _run(controller, path="compiled"):
    return simulate(Scenario.paper("helical", 1, duration=5.0), controller, path=path)


@pytest.fixture
def clean_pair(own_cache):
    """Clean runs of ISMC and DIARC in a reference cache: totals and library paths."""
    ref = own_cache("ref")
    out = {}
    for c in ("ismc", "diarc"):
        res = _run(c)
        assert res.info["path"] == "compiled"
        out[c] = (_errors_total(res), res.info["compile"]["so"])
    return ref, out


def _fresh_copy(own_cache, ref, name):
    """The reference cache copied to a new folder (its libraries never loaded here)."""
    import shutil
    folder = own_cache(name)
    shutil.copytree(ref, folder)
    return folder


def _replace(path, data):
    """Replace a file's content through a new inode (a loaded library's pages stay valid)."""
    import os
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    os.replace(tmp, path)


@needs_cc
@pytest.mark.parametrize("damage", ["truncated", "swapped", "swapped_with_manifest", "junk",
                                    "empty", "no_manifest"])
def test_damaged_library_is_detected_and_rebuilt(own_cache, clean_pair, damage):
    from pathlib import Path
    ref, clean = clean_pair
    folder = _fresh_copy(own_cache, ref, damage)
    diarc = folder / Path(clean["diarc"][1]).name
    ismc = folder / Path(clean["ismc"][1]).name
    if damage == "truncated":
        _replace(diarc, diarc.read_bytes()[: diarc.stat().st_size // 2])
    elif damage == "swapped":            # the ISMC library in DIARC's slot (same symbol name)
        _replace(diarc, ismc.read_bytes())
    elif damage == "swapped_with_manifest":
        _replace(diarc, ismc.read_bytes())
        _replace(diarc.with_suffix(".json"), ismc.with_suffix(".json").read_bytes())
    elif damage == "junk":
        _replace(diarc, b"\x7fELF not a library" * 100)
    elif damage == "empty":
        _replace(diarc, b"")
    else:
        diarc.with_suffix(".json").unlink()
    assert compiled.verify_library(diarc) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no VM fallback, no warning
        res = _run("diarc")
    assert res.info["path"] == "compiled"
    assert res.info["compile"]["cached"] is False and res.info["compile"]["rebuilt"]
    assert _errors_total(res) == clean["diarc"][0]
    assert compiled.verify_library(diarc) is None
    from auvctl.caches import clear_caches
    clear_caches()                               # the next run loads the rebuilt library
    again = _run("diarc")
    assert again.info["compile"]["cached"] is True and "rebuilt" not in again.info["compile"]
    assert _errors_total(again) == clean["diarc"][0]


@needs_cc
def test_unwritable_cache_falls_back_to_vm_with_one_warning(own_cache, monkeypatch):
    import errno
    import tempfile
    own_cache("full")

    def disk_full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tempfile, "mkstemp", disk_full)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = _run("ismc", path="auto")
    msgs = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(msgs) == 1 and "cannot write to cache folder" in msgs[0], msgs
    assert res.info["path"] == "casadi-vm"
    monkeypatch.undo()
    own_cache("after")                           # the next run, disk free again: compiled
    assert _run("ismc").info["path"] == "compiled"


def test_unwritable_lock_falls_back_to_vm(own_cache, monkeypatch, tmp_path):
    """A read-only folder: the lock file cannot be created (as for chmod 500 off root)."""
    own_cache("ro")

    def read_only(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(compiled, "_file_lock", read_only)
    scn = Scenario.paper("helical", 1, duration=5.0)
    with pytest.warns(RuntimeWarning, match="cannot write to cache folder"):
        res = simulate(scn, "ismc", path="auto")
    assert res.info["path"] == "casadi-vm"


@pytest.mark.parametrize("mode", [0o777, "other-user"])
def test_shared_cache_folder_is_refused(own_cache, mode, capsys):
    import os

    from auvctl.cli import main
    from auvctl.errors import FieldError
    folder = own_cache("shared")
    folder.mkdir()
    if mode == "other-user":
        if not hasattr(os, "getuid") or os.getuid() != 0:
            pytest.skip("needs root to chown")
        os.chown(folder, 65534, -1)
    else:
        os.chmod(folder, mode)
    with pytest.raises(FieldError, match="AUVCTL_CACHE_DIR"):
        compiled.check_cache_folder(folder)
    assert main(["cache", "info"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "AUVCTL_CACHE_DIR" in err and "private" in err
    if mode == 0o777:
        os.chmod(folder, 0o1777)                 # world-writable with the sticky bit: allowed
        compiled.check_cache_folder(folder)


def test_stale_temporary_files_are_cleaned(tmp_path):
    import os
    import time
    old, new = tmp_path / ".x_loop1000-abc.c", tmp_path / ".x_loop1000-def.so"
    keep = tmp_path / "x_loop1000-0123.so"
    for p in (old, new, keep):
        p.write_bytes(b"x")
    past = time.time() - 2 * compiled.STALE_TMP_S
    os.utime(old, (past, past))
    os.utime(keep, (past, past))
    assert compiled.clean_stale(tmp_path) == [old]
    assert not old.exists() and new.exists() and keep.exists()


@needs_cc
def test_cache_info_and_clear(own_cache, capsys):
    import json

    from auvctl.cli import main
    folder = own_cache("cli")
    assert main(["cache", "info"]) == 0
    assert "not created yet" in capsys.readouterr().out
    _run("ismc")
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(folder) in out and "library" in out and " ok" in out
    assert main(["cache", "info", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    libs = [r for r in doc["entries"] if r["kind"] == "library"]
    assert len(libs) == 1 and libs[0]["status"] == "ok" and doc["bytes"] > 0
    (folder / "notes.txt").write_text("mine")
    assert main(["cache", "clear"]) == 0
    assert "removed" in capsys.readouterr().out
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]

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

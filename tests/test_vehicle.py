"""Vehicle model files: derived regressors (Eqs. 19-21), the linearity checks, bad files,
``auvctl regressors`` and ``--model`` through simulate, config re-runs and Monte Carlo."""

from __future__ import annotations

import json
import pickle
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import auvctl
from auvctl import vehicle as vehicle_module
from auvctl.cli import main
from auvctl.params import AUVParams, lumped, make_belief
from auvctl.spec import RunSpec
from auvctl.vehicle import ModelError, describe, load_vehicle, regressor_table
from auvctl.vehicles import PAPER, resolve

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "examples" / "models"
LIFT = MODELS / "paper_with_yaw_lift.py"
REMUS = MODELS / "remus100.py"

# Eq. 20 and Eq. 21 as printed in the paper (an independent transcription, in sympy)
u, v, w, q, r, th = sp.symbols("u v w q r theta")
ud, qd, rd = sp.symbols("u_d_dot q_d_dot r_d_dot")
EQ20 = {"surge": [v * r, -w * q, -u, -u * sp.Abs(u), -ud],
        "pitch": [u * w, -q, -q * sp.Abs(q), -sp.sin(th), -qd],
        "yaw": [-u * v, -r, -r * sp.Abs(r), -rd]}
EQ21 = {"surge": ["m22", "m33", "Xu", "Xuu", "m11"],
        "pitch": ["m33-m11", "Mq", "Mqq", "restoring", "m55"],
        "yaw": ["m22-m11", "Nr", "Nrr", "m66"]}


def to_sympy(text: str):
    """A regressor string of ``auvctl regressors --format json`` as a sympy expression."""
    names = {n: sp.Symbol(n) for n in ("x", "y", "z", "psi", "u", "v", "w", "q", "r", "theta",
                                       "u_d_dot", "q_d_dot", "r_d_dot")}
    return sp.sympify(re.sub(r"\|([^|]+)\|", r"Abs(\1)", text).replace("^", "**"),
                      locals={**names, "Abs": sp.Abs, "sin": sp.sin, "cos": sp.cos})


def write_model(tmp_path, body: str, name: str = "model.py") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


# -------------------------------------------------------------- the paper's vehicle, Eqs. 20-21


def test_regressors_json_are_eq20_symbolically(capsys):
    assert main(["regressors", "--format", "json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert list(table) == ["surge", "pitch", "yaw"]
    assert [len(table[c]["phi"]) for c in table] == [5, 5, 4]
    for c, expected in EQ20.items():
        got = [to_sympy(s) for s in table[c]["phi"]]
        assert all(sp.simplify(g - e) == 0 for g, e in zip(got, expected, strict=True)), c
        assert table[c]["theta"] == EQ21[c]


def test_a_wrong_regressor_is_told_apart_symbolically():
    """The comparison can fail: a sign or a factor changes the verdict."""
    assert sp.simplify(to_sympy("-u*|u|") - (-u * sp.Abs(u))) == 0
    assert sp.simplify(to_sympy("u*|u|") - (-u * sp.Abs(u))) != 0
    assert sp.simplify(to_sympy("-w*q") - (-w * q * 2)) != 0


def test_model_file_of_the_paper_gives_the_builtin_regressors(capsys):
    assert regressor_table(load_vehicle(ROOT / "auvctl" / "vehicles" / "paper.py")) == \
        regressor_table(PAPER)


def test_plant_identity_f_minus_inertia_is_phi_theta():
    """f_i(x, θ_i) − Θ_i ν̇_d,i = φ_iᵀ θ_i at random points, for every example model."""
    rng = np.random.default_rng(3)
    for vehicle in (PAPER, load_vehicle(LIFT), load_vehicle(REMUS)):
        p = AUVParams.nominal(vehicle)
        thetas = lumped(p)
        for _ in range(10):
            x = rng.normal(size=10)
            nd = rng.normal(size=3)
            phis = vehicle.regressors(ca.DM(x), ca.DM(nd))
            for i, (theta, phi) in enumerate(zip(thetas, phis, strict=True)):
                f = float(vehicle.channel_force(i)(x, theta))
                lhs = f - theta[-1] * nd[i]
                assert lhs == pytest.approx(float(ca.dot(phi, ca.DM(theta))), rel=1e-12,
                                            abs=1e-9)


def test_text_and_latex(capsys):
    assert main(["regressors", "--model", str(LIFT)]) == 0
    text = capsys.readouterr().out
    assert "θ = Nur" in text and "φ = -u*r" in text
    assert main(["regressors", "--model", str(REMUS), "--format", "latex"]) == 0
    tex = capsys.readouterr().out
    assert tex.count(r"\begin{align}") == 1 and r"\dot{r}_d" in tex and r"N_{ur}" in tex
    assert r"\lvert r\rvert" in tex
    assert r"(I_{zz}-N_{\dot r})\,\dot{e}_3" in tex      # a compound inertia is bracketed


# ----------------------------------------------------------------------- derived models


def test_added_term_becomes_a_fifth_yaw_parameter():
    lift = load_vehicle(LIFT)
    assert lift.sizes == (5, 5, 5)
    table = regressor_table(lift)
    assert table["yaw"]["theta"] == ["m22-m11", "Nr", "Nrr", "Nur", "m66"]
    assert sp.simplify(to_sympy(table["yaw"]["phi"][3]) - (-u * r)) == 0
    # DIARC estimates it: θ̂3 has five entries, inside the bounds
    run = RunSpec(model=str(LIFT), controller=("diarc",), duration=120.0).build()
    res = auvctl.simulate(run.scenario, run.laws[0])
    assert res.internals["theta_hat3"].shape == (len(res.t), 5)
    lo, hi = run.scenario.belief.theta_bounds()
    est = res.internals["theta_hat3"][:, 3]
    assert np.all(est >= lo[2][3] - 1e-9) and np.all(est <= hi[2][3] + 1e-9)
    # with N_ur = 0 the plant is the paper's, bit for bit
    p0 = AUVParams.nominal(lift).replace(Nur=0.0)
    m_lift, m_paper = auvctl.model.AUVModel(p0), auvctl.model.AUVModel(AUVParams.nominal())
    x = np.array([1, 2, 3, 0.1, 0.2, 1.3, 0.1, -0.05, 0.02, 0.03])
    assert np.array_equal(m_lift.rhs(x, [100, 5, -3], np.zeros(5)),
                          m_paper.rhs(x, [100, 5, -3], np.zeros(5)))


def test_negative_coefficients_are_bounded_both_ways():
    remus = load_vehicle(REMUS)
    true = AUVParams.nominal(remus)
    for mode, seed in (("paper", None), ("random", 4)):
        b = make_belief(true, mode, seed)
        assert all(lo <= t <= hi for lo, t, hi in zip(b.lo, true.to_vector(), b.hi,
                                                      strict=True))
        mins, maxs = b.theta_bounds()
        for a, t, z in zip(mins, lumped(true), maxs, strict=True):
            assert np.all(a <= np.asarray(t)) and np.all(np.asarray(t) <= z)
            assert np.all(a < z)          # every entry has a non-empty interval


def test_vehicle_limits_and_pickle():
    remus = load_vehicle(REMUS)
    spec = RunSpec(model=str(REMUS), duration=150.0, disturbance="none")
    sc = spec.build().scenario
    assert sc.limits.tau_max == (40.0, 5.0, 5.0)
    assert sc.vehicle == remus and sc.to_dict()["vehicle"]["sha256"] == remus.sha256
    p = AUVParams.nominal(remus)
    assert pickle.loads(pickle.dumps(p)) == p
    assert pickle.loads(pickle.dumps(PAPER)) == PAPER


def test_figure_titles_name_a_vehicle_other_than_the_papers():
    remus = RunSpec(model=str(REMUS), duration=150.0, disturbance="none").build().scenario
    assert auvctl.plots.case_title(remus).endswith(", vehicle remus100")
    assert "vehicle" not in auvctl.plots.case_title(auvctl.Scenario.paper("helical", 1))


def test_builtin_and_its_file_give_identical_metrics():
    a = RunSpec(controller=("diarc",), duration=150.0).build()
    b = RunSpec(controller=("diarc",), duration=150.0,
                model=str(ROOT / "auvctl" / "vehicles" / "paper.py")).build()
    ra, rb = (auvctl.simulate(x.scenario, x.laws[0]) for x in (a, b))
    assert ra.metrics == rb.metrics
    assert b.files["model"]["sha256"] == b.scenario.vehicle.sha256


# ------------------------------------------------------------------------- bad model files

BAD = {
    "nonlinear": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("p", 1.5),)
            theta = None
            def forces(self, s, p):
                f = super().forces(s, p)
                f["surge"] = f["surge"] - p.Xu * s.u ** p.p
                return f
        """, "term -Xu*u^p is nonlinear in 'p'"),
    "product": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("k", 2.0),)
            theta = None
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = f["yaw"] - p.k * p.Nr * s.r
                return f
        """, "a product of parameters 'Nr' and 'k'"),
    "no_parameter": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            theta = None
            def forces(self, s, p):
                f = super().forces(s, p)
                f["pitch"] = f["pitch"] + 0.5 * s.q
                return f
        """, "channel pitch has the term 0.5*q with no parameter"),
    "undeclared_parameter": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["sway"] = f["sway"] + p.Yuv * s.u * s.v
                return f
        """, "uses parameter 'Yuv', which is not declared"),
    "free_symbol": ("""
        import casadi as ca
        from auvctl.vehicles.paper import PaperAUV
        K = ca.SX.sym("K")
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["heave"] = f["heave"] + K * s.w
                return f
        """, "channel heave uses symbol(s) K"),
    "missing_channel": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                del f["heave"]
                return f
        """, "forces() lacks channel(s) heave"),
    "undeclared_channel": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                return {**super().forces(s, p), "roll": 0}
        """, "undeclared channel(s) roll"),
    "inertia_not_positive": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = tuple(Parameter("m55", 0.0) if x.name == "m55" else x
                               for x in PaperAUV.parameters)
        """, "inertia parameter 'm55' of pitch must be positive, got 0.0"),
    "no_nominal": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("Xq", None),)
        """, "parameter 'Xq' has no finite nominal value"),
    "inertia_in_own_channel": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            theta = None
            def forces(self, s, p):
                f = super().forces(s, p)
                f["surge"] = f["surge"] + p.m11 * s.v * s.r
                return f
        """, "channel surge's f uses its own inertia parameter 'm11'"),
    "actuated": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            actuated = ("surge", "sway", "yaw")
        """, "the actuated channels are surge, pitch, yaw"),
    "constant_in_product": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = -p.m22_m11 * s.u * s.v - (p.Nr + 1) * s.r - p.Nrr * s.r * abs(s.r)
                return f
        """, "channel yaw is not φᵀθ: the part -r has no parameter"),
    "zero_derivative": ("""
        import casadi as ca
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = (-p.m22_m11 * s.u * s.v - ca.sign(p.Nr) * s.r
                            - p.Nrr * s.r * ca.fabs(s.r))
                return f
        """, "channel yaw is not φᵀθ"),
    "lumped_typo": ("""
        from auvctl.vehicle import Lumped
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            lumped = (Lumped("m33_m11", lambda p: p.m33 - p.m1x), PaperAUV.lumped[1])
        """, "lumped parameter 'm33_m11' uses parameter 'm1x', which is not declared"),
    "lumped_of_lumped": ("""
        from auvctl.vehicle import Lumped
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            lumped = (*PaperAUV.lumped, Lumped("twice", lambda p: 2 * p.m33_m11))
        """, "a lumped expression may use Parameters only"),
    "lumped_not_multilinear": ("""
        from auvctl.vehicle import Lumped
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            lumped = (PaperAUV.lumped[0],
                      Lumped("m22_m11", lambda p: (p.m22 - p.m11 - 50) ** 2 + 1))
        """, "is not multilinear in 'm11'"),
    "reserved_name": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("to_vector", 1.0),)
        """, "parameter name 'to_vector' must be a unique Python identifier"),
    "sign_of_nominal": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("Xq", -5.0, sign="nonnegative"),)
        """, "parameter 'Xq' is declared nonnegative but its nominal value is -5.0"),
    "duplicate_theta": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            theta = {**PaperAUV.theta, "yaw": ("m22_m11", "Nr", "Nr", "Nrr", "m66")}
        """, "theta['yaw']"),
    "theta_unactuated": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            theta = {**PaperAUV.theta, "sway": ("Yv",)}
        """, "theta names channel(s) sway"),
    "non_scalar": ("""
        import casadi as ca
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                return {**super().forces(s, p), "sway": ca.vertcat(s.v, s.v)}
        """, "forces()['sway'] must be one scalar CasADi expression"),
    "bad_limits": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            limits = (40.0, -5.0)
        """, "limits = (40.0, -5.0); allowed: three finite numbers > 0"),
    "math_on_symbols": ("""
        import math
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["pitch"] = f["pitch"] + p.restoring * (s.theta - math.sin(s.theta))
                return f
        """, "channel pitch's f is not finite (NaN) at the nominal values"),
    "inertia_twice": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            inertia = {**PaperAUV.inertia, "yaw": "m55"}
            theta = None
        """, "inertia parameter(s) m55 serve more than one channel"),
    "inertia_not_dict": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            inertia = ("m11", "m22", "m33", "m55", "m66")
        """, "inertia must be a dict {channel: parameter name}"),
    "declared_twice": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("Nr", 1.0),)
        """, "parameter 'Nr' is declared twice"),
    "bad_tex": ("""
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("Xq", 1.0, tex="X_{q"),)
        """, "tex 'X_{q' must be a LaTeX fragment with balanced braces"),
    "state_typo": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = f["yaw"] - p.Nr * s.phi
                return f
        """, "the state has no 'phi'; it is x, y, z, theta, psi, u, v, w, q, r"),
    "parameter_typo": ("""
        from auvctl.vehicles.paper import PaperAUV
        class Bad(PaperAUV):
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = f["yaw"] - p.Nrx * s.r
                return f
        """, "did you mean 'Nr'?"),
    "import_error": ("""
        import math

        x = math.sqrt(-1)
        """, "importing it raised ValueError at line 4: math domain error"),
    "syntax_error": ("""
        def broken(:
            pass
        """, "importing it raised SyntaxError at line 2"),
    "no_vehicle": ("""
        X = 1
        """, "defines no Vehicle subclass"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_model_file_is_one_line_exit_2(tmp_path, capsys, case):
    body, why = BAD[case]
    path = write_model(tmp_path, body, f"{case}.py")
    with pytest.raises(ModelError) as err:
        load_vehicle(path)
    assert why in err.value.why
    assert main(["regressors", "--model", str(path)]) == 2
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvctl regressors: error: --model: ")
    assert why in lines[0] and "Traceback" not in out.err and out.out == ""


def test_bad_model_file_in_simulate_and_spec(tmp_path, capsys):
    path = write_model(tmp_path, BAD["nonlinear"][0])
    with pytest.raises(auvctl.FieldError) as err:
        RunSpec(model=str(path))
    assert err.value.field == "model"
    assert main(["simulate", "--model", str(path), "--duration", "10"]) == 2
    assert "--model" in capsys.readouterr().err
    assert main(["simulate", "--model", str(tmp_path / "absent.py")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_vehicle_values_checked_against_the_model(tmp_path, capsys):
    with pytest.raises(auvctl.FieldError, match="unknown parameter"):
        RunSpec(model=str(REMUS), vehicle={"Xu": 1.0})     # the paper's name, not REMUS's
    with pytest.raises(auvctl.FieldError, match="did you mean 'Xuu'"):
        RunSpec(model=str(REMUS), vehicle={"Xuuu": 1.0})
    with pytest.raises(auvctl.FieldError, match="derived from the model's parameters"):
        RunSpec(vehicle={"m33_m11": 40.0})
    assert RunSpec(model=str(REMUS), vehicle={"Xuu": -2.0}).vehicle["Xuu"] == -2.0


# ----------------------------------------------------------------- --model through the CLI


@pytest.mark.slow
def test_model_recorded_in_config_and_rerun_exactly(tmp_path, capsys):
    model = tmp_path / "lift.py"
    model.write_text(LIFT.read_text())
    out = tmp_path / "o"
    args = ["simulate", "--model", str(model), "--controller", "diarc,larc", "--iterations",
            "1", "--duration", "120", "--out", str(out), "--json", "--quiet"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["spec"]["model"] == str(model.resolve())
    assert cfg["files"]["model"]["sha256"] == load_vehicle(model).sha256
    assert cfg["scenario"]["vehicle"]["name"] == "paper + yaw lift"
    vehicle_module._LOADED.clear()         # a new process loads the file afresh
    assert main(["simulate", "--config", str(out / "config.json"), "--json", "--quiet"]) == 0
    again = capsys.readouterr()
    assert "differs" not in again.err and "changed" not in again.err
    assert [r["metrics"] for r in json.loads(again.out)["runs"]] == \
        [r["metrics"] for r in first["runs"]]
    model.write_text(LIFT.read_text() + "\n# edited\n")
    assert main(["simulate", "--config", str(out / "config.json"), "--quiet"]) == 0
    assert "changed since the run was saved" in capsys.readouterr().err


def test_montecarlo_runs_a_model_file_on_workers(tmp_path):
    p = subprocess.run([sys.executable, "-m", "auvctl.cli", "montecarlo", "--model",
                        str(REMUS), "--gains", str(MODELS / "remus100_gains.json"),
                        "--disturbance", f"{REMUS}:current", "--runs", "2", "--workers", "2",
                        "--duration", "120", "--controller", "diarc", "--json", "--quiet"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["n_samples"] == 2
    values = [r["metrics"]["total_mae"] for r in doc["runs"]]
    assert len(values) == 2 and all(0 < v < 5 for v in values)


def test_linear_forms_that_are_accepted(tmp_path):
    """Sums of parameters, constant factors and repeated terms are linear: accepted, with the
    regressor that reproduces f."""
    path = write_model(tmp_path, """
        import casadi as ca
        from auvctl.vehicle import Parameter
        from auvctl.vehicles.paper import PaperAUV
        class Ok(PaperAUV):
            parameters = PaperAUV.parameters + (Parameter("a", 3.0),)
            theta = None
            def forces(self, s, p):
                f = super().forces(s, p)
                f["yaw"] = f["yaw"] + (p.a + p.Nr) * s.u * s.r / 2 + 2 * p.a * s.v - p.a * s.v
                return f
        """)
    table = regressor_table(load_vehicle(path))
    got = dict(zip(table["yaw"]["theta"], map(to_sympy, table["yaw"]["phi"]), strict=True))
    assert sp.simplify(got["a"] - (u * r / 2 + v)) == 0
    assert sp.simplify(got["Nr"] - (-r + u * r / 2)) == 0


def test_identity_follows_the_equations(tmp_path):
    """Two loads of one file are one vehicle; the paper's file is the built-in one; a class
    redefined with other equations is another (so no cached loop is reused for it)."""
    a = write_model(tmp_path, LIFT.read_text(), "a.py")
    b = write_model(tmp_path, LIFT.read_text() + "\n# a comment\n", "b.py")
    assert load_vehicle(a) == load_vehicle(b) and hash(load_vehicle(a)) == hash(load_vehicle(b))
    assert load_vehicle(ROOT / "auvctl" / "vehicles" / "paper.py") == PAPER
    c = write_model(tmp_path, LIFT.read_text().replace("- p.Nur * s.u * s.r",
                                                       "- p.Nur * s.v * s.r"), "c.py")
    assert load_vehicle(c) != load_vehicle(a)


def test_pickled_model_needs_no_file(tmp_path):
    path = write_model(tmp_path, REMUS.read_text(), "remus_copy.py")
    blob = pickle.dumps(AUVParams.nominal(load_vehicle(path)))
    path.unlink()
    back = pickle.loads(blob)
    assert back.vehicle.sizes == (4, 5, 4) and back.vehicle.source == str(path.resolve())
    assert pickle.loads(pickle.dumps(PAPER)) is PAPER


def test_reserved_names_cover_the_value_classes():
    from auvctl.params import ParamSymbols
    from auvctl.vehicle import RESERVED
    public = {n for n in dir(AUVParams) if not n.startswith("_")}
    public |= {n for n in dir(ParamSymbols(np.zeros(16))) if not n.startswith("_")} - set(
        PAPER.names)
    assert public <= RESERVED, public - RESERVED


def test_readable_text_and_default_tex():
    a, b, c = ca.SX.sym("v"), ca.SX.sym("r"), ca.SX.sym("u")
    from auvctl.vehicle import to_text
    assert to_text(a * b / c) == "v*r/u"
    assert to_text(a / (b + c)) == "v/(r + u)"
    lift = load_vehicle(LIFT)
    assert lift.tex("N_vr_2") == "N_{vr,2}" and lift.tex("Nur") == "N_{ur}"


def test_describe_rejects_unknown_format():
    with pytest.raises(ValueError, match="allowed: text, latex, json"):
        describe(PAPER, "html")
    assert resolve("paper") is PAPER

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
    assert main(["simulate", "--config", str(out / "config.json"), "--quiet"]) == 2
    assert "--trust-config" in capsys.readouterr().err
    assert main(["simulate", "--config", str(out / "config.json"), "--quiet",
                 "--trust-config"]) == 0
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


# ------------------------------------- vehicle-aware defaults and the pre-run checks (prerun)

TORPEDO = MODELS / "torpedo_like.py"
REMUS_GAINS = MODELS / "remus100_gains.json"


def test_prerun_warning_names_d_max_the_limits_and_what_to_change():
    run = RunSpec(model=str(TORPEDO), duration=150.0).build()
    assert len(run.warnings) == 1
    w = run.warnings[0]
    assert isinstance(w, auvctl.errors.FieldError) and w.field == "gains"
    assert w.value == "the paper's built-in gains"
    assert w.why.startswith("D_max = (110, 50, 50) exceeds 0.5 × the input limits (40, 5, 5)"
                            " of vehicle 'torpedo-like' in surge, pitch, yaw (give --gains "
                            "with D_max ≤ (20, 2.5, 2.5))")
    # the inertias (32 kg, 8.3 kg·m², 8.3 kg·m²: 0.149, 0.104, 0.104 × the paper's)
    assert "(0.149, 0.104, 0.104) × the paper's, beyond 2× in surge, pitch, yaw" in w.why
    # Disturbance 1 along the helical dive peaks at 73.3 N and 41.2 N·m
    assert "--disturbance 1: the disturbance peaks at (73.3, 41.2, 41.2)" in w.why
    assert w.why.endswith('see docs/vehicles.md, "Gains and disturbance for a new vehicle"')
    assert "\n" not in w.why


def test_strict_raises_the_warning_from_build():
    with pytest.raises(auvctl.prerun.SetupWarning) as info:
        RunSpec(model=str(TORPEDO), duration=150.0, strict=True).build()
    assert info.value.field == "gains" and "D_max = (110, 50, 50)" in info.value.why
    assert str(RunSpec(model=str(TORPEDO), duration=150.0).build().warnings[0]) == \
        str(info.value)


@pytest.mark.parametrize("fields", [
    {}, {"trajectory": "combined"}, {"disturbance": "2"},
    {"trajectory": "combined", "disturbance": "2", "controller": ("diarc", "larc")},
    {"model": str(LIFT)},
    {"model": str(REMUS)},                              # its declared gains and disturbance
    {"model": str(REMUS), "disturbance": f"{REMUS}:current",
     "gains": json.loads(REMUS_GAINS.read_text())},
    {"model": str(REMUS), "disturbance": "none"},
], ids=["paper", "combined", "d2", "larc", "yaw-lift", "remus", "remus-explicit",
        "remus-none"])
def test_no_warning_for_the_tuned_setups(fields):
    run = RunSpec(duration=150.0, strict=True, **fields).build()     # strict: would raise
    assert run.warnings == []


def test_the_factor_and_the_ratio_are_the_stated_bounds():
    at = RunSpec(duration=150.0, gains={"diarc": {"D_max": [400, 100, 100]}}).build()
    assert at.warnings == []                                # exactly 0.5 × (800, 200, 200)
    over = RunSpec(duration=150.0, gains={"diarc": {"D_max": [400, 100.5, 100]}}).build()
    assert over.warnings[0].field == "gains" and " in pitch (" in over.warnings[0].why
    assert over.warnings[0].value == "the given gains"
    assert RunSpec(duration=150.0, vehicle={"m11": 429.0}).build().warnings == []
    heavy = RunSpec(duration=150.0, vehicle={"m11": 431.0}).build().warnings
    assert len(heavy) == 1 and "beyond 2× in surge (" in heavy[0].why
    light = RunSpec(duration=150.0, vehicle={"m55": 39.0}).build().warnings
    assert "beyond 2× in pitch (" in light[0].why
    # given DIARC gains: the inertia check is about the built-in ones only
    assert RunSpec(duration=150.0, vehicle={"m11": 431.0}, controller=("diarc",),
                   gains={"diarc": {"k": [2, 90, 12.5]}}).build().warnings == []


def test_a_disturbance_beyond_the_limits_is_named():
    w = RunSpec(model=str(REMUS), duration=150.0, disturbance="1").build().warnings
    assert len(w) == 1 and w[0].field == "disturbance" and w[0].value == "1"
    assert "above 0.5 × the input limits (40, 5, 5) in surge, pitch, yaw" in w[0].why


def test_gains_for_another_vehicle_are_named():
    gains = json.loads(REMUS_GAINS.read_text())
    assert gains["vehicle"] == "remus100"
    w = RunSpec(duration=150.0, gains=gains).build().warnings
    assert len(w) == 1 and w[0].why.startswith("they are for vehicle 'remus100', not 'paper'")
    with pytest.raises(auvctl.errors.FieldError, match="vehicle must be the name"):
        RunSpec(gains={"vehicle": 3})


def test_model_file_gains_and_disturbance_are_its_defaults(tmp_path):
    gains = json.loads(REMUS_GAINS.read_text())
    run = RunSpec(model=str(REMUS), duration=150.0, controller=("diarc", "ismc")).build()
    assert run.spec.gains == gains                          # recorded inline (config.json)
    assert run.spec.disturbance == f"{REMUS.resolve()}:current"
    assert run.files["disturbance"]["function"] == "current"
    assert run.laws[0].gains.k == (0.3, 9.4, 1.3) and run.laws[0].gains.D_max == (4, 1.5, 1.5)
    assert run.laws[1].gains.D_max == (4, 1.5, 1.5)        # ISMC by the stated rule
    assert "gains: the model file's (remus100_gains.json)" in run.notes
    assert RunSpec(model=str(REMUS)).base_law().gains.eps == (440, 312, 312)
    # the user's gains and disturbance win; the paper's vehicle declares none
    mine = RunSpec(model=str(REMUS), duration=150.0, disturbance="none",
                   gains={"diarc": {**gains["diarc"], "k": [0.2, 9.0, 1.0]}}).build()
    assert mine.laws and mine.spec.gains["diarc"]["k"] == [0.2, 9.0, 1.0]
    assert mine.spec.disturbance == "none" and "gains: the model" not in " ".join(mine.notes)
    paper = RunSpec(duration=150.0).build()
    assert paper.spec.gains is None and paper.spec.disturbance == "1"
    # an inline dict works as the file does, and a re-run of the resolved spec is the same
    model = write_model(tmp_path, REMUS.read_text().replace(
        'gains = "remus100_gains.json"', f"gains = {gains!r}"), "inline.py")
    again = RunSpec(model=str(model), duration=150.0).build()
    assert again.spec.gains == gains
    assert RunSpec.from_dict(again.spec.to_dict()).build().spec == again.spec


@pytest.mark.parametrize("line,why", [
    ('gains = "missing.json"', "gains = 'missing.json': no such file"),
    ("gains = 3", "gains = 3; allowed: a dict"),
    ('gains = {"diarc": {"kk": [1, 2, 3]}}', "its gains: diarc must be an object with keys"),
    ('gains = {"lqr": {}}', "allowed: a dict"),
    ('disturbance = "gust"', "disturbance = 'gust': the file defines no function 'gust'"),
    ("disturbance = 3", "disturbance = 3; allowed: none, 1, 2 or the name of a function"),
])
def test_bad_default_declarations_are_refused_in_one_line(tmp_path, capsys, line, why):
    declared = {"gains": '    gains = "remus100_gains.json"',
                "disturbance": '    disturbance = "current"'}[line.split()[0]]
    text = REMUS.read_text().replace(declared, f"    {line}")
    assert text != REMUS.read_text()
    model = write_model(tmp_path, text, "bad_defaults.py")
    code = main(["simulate", "--model", str(model), "--duration", "5", "--dt", "0.05",
                 "--sim-path", "vm", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("auvctl simulate: error: --model: ") and why in err, err


def test_a_model_with_a_gains_file_pickles_without_it(tmp_path):
    path = write_model(tmp_path, REMUS.read_text(), "remus_copy.py")
    (tmp_path / "remus100_gains.json").write_text(REMUS_GAINS.read_text())
    vehicle = load_vehicle(path)
    assert vehicle.default_gains() == json.loads(REMUS_GAINS.read_text())
    blob = pickle.dumps(vehicle)
    (tmp_path / "remus100_gains.json").unlink()
    path.unlink()
    assert pickle.loads(blob).sizes == (4, 5, 4)

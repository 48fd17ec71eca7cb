"""Case datasets (netCDF) and replotting a saved folder without simulating."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from auvctl import files  # noqa: E402
from auvctl.reproduce import decimate, iter_cases  # noqa: E402


@pytest.fixture(scope="module")
def short_case():
    """combined-d1 for 120 s, one learning trial, stored every sample."""
    (case,) = iter_cases(("ismc", "diarc", "larc"), ("combined-d1",), duration=120.0,
                         iterations=1)
    return case


def test_decimate_keeps_full_rate_metrics_and_rows(short_case):
    r = short_case.results[1]
    d = decimate(r, 7)
    np.testing.assert_array_equal(d.state, r.state[::7])
    np.testing.assert_array_equal(d.internals["theta_hat1"], r.internals["theta_hat1"][::7])
    assert d.metrics == r.metrics and d.info["log_every"] == 7 * r.info.get("log_every", 1)
    assert d.info["saturation_fraction"] == pytest.approx(r.saturation_fraction())
    with pytest.raises(ValueError, match="positive integer"):
        decimate(r, 0)


def test_netcdf_round_trip_at_decimated_samples(short_case, tmp_path):
    every = 5
    cfg = {"format": files.CONFIG_FORMAT, "note": "round trip"}
    small = [decimate(r, every) for r in short_case.results]
    ds = files.case_dataset(small, cfg)
    assert ds["state"].dims == ("controller", "iteration", "time", "state_var")
    assert list(ds["controller"].values) == ["ismc", "diarc", "larc"]
    assert list(ds["iteration"].values) == [0, 1]
    path = files.write_netcdf(tmp_path / "ts.nc", files.case_layout(small, cfg))  # streamed
    back = files.read_dataset(path)
    via_xr = files.read_dataset(files.write_netcdf(tmp_path / "xr.nc", ds))
    assert set(back.data_vars) == set(via_xr.data_vars) == set(ds.data_vars)
    assert back.attrs == via_xr.attrs
    for v in ds.data_vars:                    # the two writers give the same dataset
        assert back[v].dims == ds[v].dims
        np.testing.assert_array_equal(back[v].values, via_xr[v].values)
    assert back.attrs["case"] == "combined-d1" and back.attrs["log_every"] == every
    assert back.attrs["dt"] == 0.01 and '"round trip"' in back.attrs["config_json"]
    runs = {(r.controller, r.iteration): r for r in files.dataset_runs(back)}
    assert set(runs) == {("ismc", 0), ("diarc", 0), ("larc", 0), ("larc", 1)}
    for full in short_case.results:
        got = runs[(full.controller, full.iteration)]
        np.testing.assert_array_equal(got.t, full.t[::every])
        for name in ("state", "tau", "errors", "nu_d"):
            np.testing.assert_array_equal(getattr(got, name), getattr(full, name)[::every])
        for k, v in full.internals.items():
            np.testing.assert_array_equal(got.internals[k], v[::every])
        assert got.metrics.total_mae == full.metrics.total_mae      # full-rate metrics kept
        assert got.metrics.mse == full.metrics.mse
    # ISMC never learned: its iteration-1 slot is empty
    assert np.all(np.isnan(back["state"].sel(controller="ismc", iteration=1).values))
    np.testing.assert_allclose(back["reference"].values,
                               short_case.scenario.trajectory.position(full.t[::every]))


def test_learning_runs_see_every_sample(short_case):
    """learn_stored's trials equal ilc.learn's (the update uses full-rate errors)."""
    from auvctl.ilc import learn

    ref = learn(short_case.scenario, 1, base="diarc", name="larc")
    (case,) = iter_cases(("larc",), ("combined-d1",), duration=120.0, iterations=1,
                         log_every=4)
    for a, b in zip(case.results, ref.trials, strict=True):
        assert a.metrics == b.metrics
        np.testing.assert_array_equal(a.errors, b.errors[::4])
    # decimated runs keep the next shift decimated too; a full-rate store keeps it to resume
    np.testing.assert_array_equal(case.learning.feedforward, ref.feedforward[::4])
    from auvctl.reproduce import learn_stored
    full = learn_stored(short_case.scenario, 1, log_every=4, keep_feedforward=True)
    np.testing.assert_array_equal(full.feedforward, ref.feedforward)


# --------------------------------------------------------------------------- one output format

def _pngs(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.png"))}


def test_reproduce_case_folder_round_trip_and_plot(short_case, tmp_path, capsys):
    """A reproduce-style case folder (save_case) holds the learning run and redraws to the
    same PNGs; LARC-0 (= DIARC) is stored once."""
    from auvctl.cli import main
    from auvctl.spec import RunSpec

    folder = tmp_path / "combined-d1"
    cfg = files.make_config(RunSpec(trajectory="combined", duration=120.0), short_case.results,
                            command="reproduce")
    files.save_case(folder, short_case, cfg)
    case = files.read_case(folder)
    assert case.command == "reproduce"
    assert case.dataset.attrs["format_version"] == files.LAYOUT_VERSION
    assert np.all(np.isnan(case.dataset["state"].sel(controller="larc", iteration=0).values))
    runs = {(r.controller, r.iteration): r for r in case.runs}
    live = {(r.controller, r.iteration): r for r in short_case.results}
    assert set(runs) == set(live)
    for key, r in live.items():
        np.testing.assert_array_equal(runs[key].state, r.state)
        assert runs[key].metrics == r.metrics
    lrn = case.learning["larc"]
    assert lrn.base == "diarc" and lrn.info["method"] == "serial"
    for got, want in zip(lrn.inputs, short_case.learning.inputs, strict=True):
        np.testing.assert_array_equal(got, want[:, :3])
    np.testing.assert_array_equal(lrn.feedforward_full, short_case.learning.feedforward)
    before = _pngs(folder)
    assert "learning_curve.png" in before and any(n.startswith("fig03") for n in before)
    for p in folder.glob("*.png"):
        p.unlink()
    assert main(["plot", str(folder), "--quiet"]) == 0, capsys.readouterr().err
    assert _pngs(folder) == before


def test_save_run_thins_to_4_hz_and_reads_back(short_case, tmp_path):
    """save_run (the examples' writer) stores every STORED_DT s of full-rate results; the
    metrics and the learned feedforward stay full-rate."""
    from auvctl.spec import RunSpec

    cfg = files.make_config(RunSpec(trajectory="combined", duration=120.0), short_case.results)
    files.save_run(tmp_path / "r", short_case.results, cfg, figures=False,
                   learning=[short_case.learning])
    case = files.read_case(tmp_path / "r")
    every = files.stored_every(0.01)
    assert every == 25 and case.command == "simulate"
    runs = {(r.controller, r.iteration): r for r in case.runs}
    for r in short_case.results:
        got = runs[(r.controller, r.iteration)]
        np.testing.assert_array_equal(got.t, r.t[::every])
        np.testing.assert_array_equal(got.errors, r.errors[::every])
        assert got.metrics == r.metrics
    np.testing.assert_array_equal(case.learning["larc"].feedforward_full,
                                  short_case.learning.feedforward)
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == [
        "config.json", "metrics.json", files.TIMESERIES_FILE]


def test_plot_needs_no_model_file(tmp_path, capsys, monkeypatch):
    """A run of a vehicle from a model file redraws after the file is gone: the folder
    carries the vehicle's name, θ entries, bounds and limits."""
    import shutil

    import auvctl.plots.tracking
    from auvctl.cli import main

    model = tmp_path / "lift.py"
    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "models"
                / "paper_with_yaw_lift.py", model)
    out = tmp_path / "run"
    code = main(["simulate", "--model", str(model), "--controller", "diarc", "--duration",
                 "20", "--dt", "0.05", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    before = _pngs(out)
    assert "parameter_estimates_diarc.png" in before
    theta = json.loads(files.read_dataset(out / files.TIMESERIES_FILE).attrs["theta_json"])
    assert "Nur" in theta["names"][2] and theta["vehicle"] == "paper + yaw lift"
    model.unlink()

    def boom(*a, **k):
        raise AssertionError("auvctl plot must not load a model file")

    monkeypatch.setattr(auvctl.plots.tracking, "vehicle_from_record", boom)
    for p in out.glob("*.png"):
        p.unlink()
    assert main(["plot", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert _pngs(out) == before

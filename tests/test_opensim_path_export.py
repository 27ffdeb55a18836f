"""``export_paths`` never writes a bad path (issue 24, item 5): on the tiny planar model,
a muscle whose fit misses the tolerance, or whose exported length misses the original
model's in the self-check, keeps its GeometryPath; ``force`` exports it anyway; the table
(returned and written as CSV) says which and why, with the self-check in mm."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from test_opensim import tiny  # noqa: F401 (the fixture)

from ocp.opensim import (
    ExportTolerance,
    FitAccuracy,
    OpenSimKinematics,
    decide,
    export_paths,
    load_osim,
    opensim_kinematics,
)
from ocp.polynomials.fit import MusclePolynomial
from ocp.polynomials.sampling import SamplingConfig
from ocp.polynomials.whole_model import fit_muscles, polynomial_set, sample_muscles


@pytest.fixture(scope="module")
def fits(tiny):  # noqa: F811
    """m1 (q1, q2) and m2 (q2 through the coupler): exact fits on 7-point grids, and m1
    again with power 1 (a plane through a curved length: outside the tolerance)."""
    model = load_osim(tiny)
    datasets = sample_muscles(
        model, SamplingConfig(grid_points=7), None, False, OpenSimKinematics(model, cache=False)
    )
    good = fit_muscles(datasets, "exact")
    low = fit_muscles(datasets[:1], "exact", max_power_length=1)[0]
    return model, good, low


def _classes(path, model) -> list[str]:
    q = np.zeros((1, len(model.dof_names)))
    return opensim_kinematics(path, ["m1", "m2"], model.dof_names, q)[2]


def test_a_too_low_order_is_kept_and_force_exports_it(tiny, fits, tmp_path):  # noqa: F811
    model, good, low = fits
    assert low.info["rmse_length_test"] > 0.005  # the premise: outside 0.5 %
    pset = polynomial_set(model, [low, good[1]])
    result = export_paths(tiny, pset, tmp_path / "out.osim", check_postures=20)
    assert result.exported == ["m2"] and result.kept == ["m1"]
    assert _classes(result.path, model) == ["GeometryPath", "FunctionBasedPath"]
    table = result.table.set_index("muscle")
    assert "test length RMSE" in table.reason["m1"] and "> 0.5%" in table.reason["m1"]
    assert np.isnan(table.check_worst_mm["m1"])  # not exported: nothing to check
    assert table.check_postures["m2"] == 21  # the default pose and 20 random postures
    assert 0 < table.check_worst_mm["m2"] < 0.1 and table.check_median_mm["m2"] <= 0.1
    assert table.check_default_pose_mm["m2"] <= table.check_worst_mm["m2"]
    assert result.table_path == tmp_path / "out_export.csv"
    written = pd.read_csv(result.table_path, dtype={"unfitted_dofs": str})
    written["unfitted_dofs"] = written.unfitted_dofs.fillna("")  # CSV: "" reads back as NaN
    pd.testing.assert_frame_equal(written, result.table, check_dtype=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.osim", "out_export.csv"]

    forced = export_paths(tiny, pset, tmp_path / "forced.osim", force=True, check_postures=20)
    assert forced.exported == ["m1", "m2"]
    assert _classes(forced.path, model) == ["FunctionBasedPath", "FunctionBasedPath"]
    row = forced.table.set_index("muscle").loc["m1"]
    assert row.forced and row.reason.startswith("forced: test length RMSE")
    # the plane misses the geometry by millimetres, which the self-check measures
    assert row.check_worst_mm > 1.0 and row.check_median_mm > 0.1


def test_a_corrupted_coefficient_is_caught_by_the_self_check(tiny, fits, tmp_path):  # noqa: F811
    """Its recorded test errors still pass; OpenSim's length of the written path does not."""
    model, good, _ = fits
    bad = MusclePolynomial.from_dict(good[1].to_dict())
    bad.length_coefficients = bad.length_coefficients.copy()
    bad.length_coefficients[0] += 0.05  # 5 % of m2's length range
    shift_mm = 1e3 * 0.05 * bad.length_scale
    assert shift_mm > 1.0
    result = export_paths(tiny, [good[0], bad], tmp_path / "out.osim", check_postures=10)
    assert result.exported == ["m1"] and result.kept == ["m2"]
    assert _classes(result.path, model) == ["FunctionBasedPath", "GeometryPath"]
    row = result.table.set_index("muscle").loc["m2"]
    assert row.reason.startswith("self-check worst length difference")
    assert row.check_worst_mm == pytest.approx(shift_mm, rel=0.05)
    assert row.check_median_mm == pytest.approx(shift_mm, rel=0.05)
    assert result.table.set_index("muscle").check_worst_mm["m1"] < 0.1
    forced = export_paths(tiny, [good[0], bad], tmp_path / "f.osim", force=True, check_postures=5)
    assert forced.exported == ["m1", "m2"] and forced.table.forced.tolist() == [False, True]


def test_no_recorded_test_errors_keeps_a_muscle_and_accuracy_can_be_given(fits):
    _, good, _ = fits
    bare = MusclePolynomial.from_dict({**good[0].to_dict(), "info": {}})
    [dec] = decide([bare], ExportTolerance())
    assert not dec.exported and "no test errors recorded" in dec.reason
    given = {"m1": FitAccuracy(0.4, 4.9)}
    [dec] = decide([bare], ExportTolerance(), given)
    assert dec.exported and "0.4% <= 0.5%" in dec.reason
    [dec] = decide([bare], ExportTolerance(), {"m1": FitAccuracy(0.1, 5.1)})
    assert not dec.exported and "worst moment-arm DOF test RMSE 5.1% > 5%" in dec.reason
    [dec] = decide([bare], dataclasses.replace(ExportTolerance(), moment_arm_worst_dof_pct=6))
    assert not dec.exported  # still no errors
    with pytest.raises(ValueError, match="tolerance.length_rmse_pct"):
        ExportTolerance(length_rmse_pct=-1)


def test_the_export_refuses_to_write_over_its_model(tiny, fits):  # noqa: F811
    _, good, _ = fits
    with pytest.raises(ValueError, match="is the model itself"):
        export_paths(tiny, good, tiny)


def test_experiments_export_of_a_polynomials_result(tiny, tmp_path, monkeypatch, capsys):  # noqa: F811
    """``experiments export DIR --format opensim`` on a polynomials run of the tiny model at
    power 2 (both muscles outside 0.5 %, from its fit_summary): both kept, the table
    written beside the model; ``--force`` replaces that export with both exported."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    from experiments.cli import main

    sets = [f"model={tiny}", "modes=[exact]", "benchmark_modes=[exact]", "structure=false"]
    sets += ["max_power_length=2", "max_power_moment_arm=1", "benchmark_postures=5"]
    sets += ["benchmark_repeats=1", "sampling.grid_points=7"]
    args = ["run", "polynomials.yaml", "--out", str(tmp_path / "r"), "--quiet"]
    assert main(args + [x for s in sets for x in ("--set", s)]) == 0
    result = tmp_path / "r" / "polynomials"
    capsys.readouterr()
    assert main(["export", str(result), "--format", "opensim"]) == 0
    printed = capsys.readouterr().out
    assert "0 of 2 muscles on FunctionBasedPaths" in printed and "kept m1: test length" in printed
    folder = result / "opensim"
    names = sorted(p.name for p in folder.iterdir())
    assert names == [
        "export.json",
        "tiny_polynomial_paths.osim",
        "tiny_polynomial_paths_export.csv",
    ]
    table = pd.read_csv(folder / "tiny_polynomial_paths_export.csv").set_index("muscle")
    summary = pd.read_parquet(result / "fit_summary.parquet").set_index("muscle")
    exact = summary[summary.method == "exact"]
    assert table.status.tolist() == ["kept", "kept"]
    np.testing.assert_allclose(
        table.rmse_length_test_pct, exact.rmse_length_test_pct.loc[table.index]
    )
    model = load_osim(tiny)
    assert _classes(folder / "tiny_polynomial_paths.osim", model) == ["GeometryPath"] * 2

    assert main(["export", str(result), "--format", "opensim", "--force"]) == 0
    table = pd.read_csv(folder / "tiny_polynomial_paths_export.csv")
    assert table.status.tolist() == ["exported"] * 2 and table.forced.all()
    assert (table.check_postures == 101).all() and (table.check_worst_mm > 0).all()
    assert _classes(folder / "tiny_polynomial_paths.osim", model) == ["FunctionBasedPath"] * 2
    assert main(["export", str(result), "--format", "opensim", "--mode", "constrained"]) == 2


def test_a_dof_held_when_fitting_is_named_in_the_table(tiny, tmp_path):  # noqa: F811
    """m1 spans q1 and q2; fitted with q1 held at 0, its exported path ignores q1."""
    model = load_osim(tiny, held_dofs=["q1"])
    datasets = sample_muscles(
        model, SamplingConfig(grid_points=7), ["m1"], False, OpenSimKinematics(model, cache=False)
    )
    result = export_paths(
        tiny, fit_muscles(datasets, "exact"), tmp_path / "o.osim", check_postures=5
    )
    row = result.table.set_index("muscle").loc["m1"]
    assert row.dofs == "q2" and row.unfitted_dofs == "q1" and row.status == "exported"
    assert row.check_worst_mm < 0.1  # q1 stays at its default, 0, where it was held

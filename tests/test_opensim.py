"""OpenSim interop (ocp/opensim): a tiny planar .osim built in a subprocess is sampled,
checked against its own planar kinematics, fitted, exported as FunctionBasedPaths and
reloaded in OpenSim. Skipped where opensim (the ``opensim`` extra) is not installed."""

from __future__ import annotations

import ast
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.model import ModelError
from ocp.opensim import (
    AAH_MODEL,
    OpenSimKinematics,
    load_osim,
    moment_arm_discrepancy,
    opensim_available,
    opensim_python,
)
from ocp.opensim.client import WORKER
from ocp.opensim.export import coordinate_polynomial, export_paths, opensim_kinematics
from ocp.polynomials.fit import normalise_postures
from ocp.polynomials.terms import design_matrix, monomials
from ocp.polynomials.whole_model import fit_muscles, polynomial_set, sample_muscles

needs_opensim = pytest.mark.skipif(
    not opensim_available(), reason="opensim is not installed (pip install '.[opensim]')"
)

# Three pins about z: q1 (ground-b1), q2 (b1-b2), q3 (b2-b3) coupled to q3 = 0.5 q2, and
# a locked pin q4 (b3-b4). m1: ground -> b1 -> b2 (spans q1, q2); m2: b1 -> b3 (q2 only,
# through the coupler); m3 on b4 only (spans nothing).
TINY = r"""
import sys
import opensim as osim
m = osim.Model()
m.setName("tiny")
def body(name):
    b = osim.Body(name, 1.0, osim.Vec3(0), osim.Inertia(0.01))
    m.addBody(b)
    return b
b1, b2, b3, b4 = body("b1"), body("b2"), body("b3"), body("b4")
def pin(name, parent, at, child, coord, lo, hi):
    j = osim.PinJoint(name, parent, osim.Vec3(*at), osim.Vec3(0), child, osim.Vec3(0), osim.Vec3(0))
    c = j.updCoordinate()
    c.setName(coord)
    c.setRangeMin(lo)
    c.setRangeMax(hi)
    m.addJoint(j)
    return c
pin("j1", m.getGround(), (0, 0, 0), b1, "q1", -1.0, 1.2)
pin("j2", b1, (0, -0.3, 0), b2, "q2", 0.0, 1.5)
pin("j3", b2, (0, -0.2, 0), b3, "q3", -5.0, 5.0)
c4 = pin("j4", b3, (0, -0.1, 0), b4, "q4", -1.0, 1.0)
c4.setDefaultLocked(True)
cc = osim.CoordinateCouplerConstraint()
cc.setName("q3_follows_q2")
names = osim.ArrayStr()
names.append("q2")
cc.setIndependentCoordinateNames(names)
cc.setDependentCoordinateName("q3")
cc.setFunction(osim.LinearFunction(0.5, 0.0))
m.addConstraint(cc)
def muscle(name, points):
    a = osim.PathActuator()
    a.setName(name)
    a.setOptimalForce(100.0)
    for k, (frame, p) in enumerate(points):
        a.addNewPathPoint(f"{name}_p{k}", frame, osim.Vec3(*p))
    m.addForce(a)
muscle("m1", [(m.getGround(), (0.05, 0.1, 0)), (b1, (0.04, -0.1, 0)), (b2, (0.03, -0.05, 0))])
muscle("m2", [(b1, (-0.04, -0.15, 0)), (b3, (-0.02, -0.05, 0))])
muscle("m3", [(b4, (0.01, 0, 0)), (b4, (0.02, 0.03, 0))])
m.finalizeConnections()
m.printToXML(sys.argv[1])
"""


def _rot(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def planar_lengths(q: np.ndarray) -> np.ndarray:
    """The tiny model's m1 and m2 lengths by plane geometry (independent of OpenSim)."""
    q1, q2 = q[:, 0], q[:, 1]
    q3 = 0.5 * q2
    r1, r2, r3 = _rot(q1), _rot(q1 + q2), _rot(q1 + q2 + q3)
    o2 = np.einsum("nij,j->ni", r1, [0, -0.3])
    o3 = o2 + np.einsum("nij,j->ni", r2, [0, -0.2])
    g = np.array([0.05, 0.1])
    p1 = np.einsum("nij,j->ni", r1, [0.04, -0.1])
    p2 = o2 + np.einsum("nij,j->ni", r2, [0.03, -0.05])
    m1 = np.linalg.norm(p1 - g, axis=1) + np.linalg.norm(p2 - p1, axis=1)
    a = np.einsum("nij,j->ni", r1, [-0.04, -0.15])
    b = o3 + np.einsum("nij,j->ni", r3, [-0.02, -0.05])
    return np.stack([m1, np.linalg.norm(b - a, axis=1)], 1)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    if not opensim_available():
        pytest.skip("opensim is not installed (pip install '.[opensim]')")
    path = tmp_path_factory.mktemp("tiny") / "tiny.osim"
    subprocess.run([opensim_python(), "-c", TINY, str(path)], check=True, capture_output=True)
    return path


def test_ci_runs_the_opensim_tests():
    """On CI (``CI`` set, as .ci/run runs) opensim must be importable by the worker's
    interpreter: otherwise every test below would skip and CI would pass without them
    (a 3.10 interpreter, or pip installing into another Python than pytest runs)."""
    if not os.environ.get("CI"):
        pytest.skip("not on CI (the CI variable is unset)")
    assert opensim_available(), (
        f"CI is set but {opensim_python()} cannot import opensim: the OpenSim tests would "
        "skip; install the opensim extra into this interpreter (pip install '.[opensim]')"
    )


def test_the_worker_imports_only_numpy_and_opensim():
    tree = ast.parse(WORKER.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add((node.module or "").split(".")[0])
    allowed = {"numpy", "opensim", "__future__"} | set(sys.stdlib_module_names)
    assert names <= allowed, names - allowed
    assert "casadi" not in names and "ocp" not in names


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 4), st.integers(1, 5), st.integers(0, 10_000))
def test_coordinate_polynomial_equals_the_normalised_polynomial(d, power, seed):
    rng = np.random.default_rng(seed)
    terms = monomials(d, power)
    coefs = rng.normal(size=len(terms))
    lo = rng.uniform(-2, 1, d)
    hi = lo + rng.uniform(0.2, 3, d)
    q = rng.uniform(lo, hi, (20, d))
    ours = 0.3 + 0.05 * design_matrix(normalise_postures(q, lo, hi), terms) @ coefs
    expanded = coordinate_polynomial(terms, coefs, lo, hi, scale=0.05, offset=0.3)
    theirs = sum(c * np.prod(q ** np.array(t), axis=1) for t, c in expanded.items())
    assert max(sum(t) for t in expanded) <= power
    # equal up to the round-off of the expanded sum: eps x sum_t |c_t| |q|^t
    conditioning = sum(
        abs(c) * np.prod(np.abs(q) ** np.array(t), axis=1) for t, c in expanded.items()
    )
    assert np.all(np.abs(theirs - ours) <= 1e-14 * (1.0 + conditioning))


def test_a_missing_osim_file_is_a_one_line_model_error(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_osim(tmp_path / "nothing.osim")


@needs_opensim
def test_tiny_model_dofs_couplers_and_structure(tiny):
    model = load_osim(tiny)
    assert model.dof_names == ["q1", "q2"]  # q3 follows its coupler, q4 is locked
    assert model.locked == ["q4"]
    assert [c["dependent"] for c in model.couplers] == ["q3"]
    assert model.structural_dofs == {"m1": ["q1", "q2"], "m2": ["q2"], "m3": []}
    np.testing.assert_allclose(model.dof_range, [[-1.0, 1.2], [0.0, 1.5]])
    with pytest.raises(ModelError, match="hold_dofs"):
        load_osim(tiny, held_dofs=["q3"])
    with pytest.raises(ModelError, match="unknown muscle"):
        load_osim(tiny, muscles=["m9"])


@needs_opensim
def test_lengths_and_moment_arms_match_plane_geometry(tiny):
    model = load_osim(tiny)
    exact = OpenSimKinematics(model, cache=False)
    q = np.random.default_rng(1).uniform(model.dof_range[:, 0], model.dof_range[:, 1], (25, 2))
    lengths, moment_arms = exact.evaluate(q)
    np.testing.assert_allclose(lengths[:, :2], planar_lengths(q), rtol=0, atol=1e-12)
    h = 1e-6
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (planar_lengths(q + e) - planar_lengths(q - e)) / (2 * h)
        np.testing.assert_allclose(moment_arms[:, :2, i], fd, rtol=0, atol=1e-8)
    assert np.all(moment_arms[:, 1, 0] == 0.0)  # m2 does not cross q1: exactly 0
    assert np.all(moment_arms[:, 2] == 0.0) and np.ptp(lengths[:, 2]) < 1e-15
    check = moment_arm_discrepancy(model, ["m1", "m2"], q[:5])
    np.testing.assert_allclose(check["central"], moment_arms[:5, :2], rtol=0, atol=1e-9)
    # without wrapping, OpenSim's computeMomentArm (coupler included) is -dL/dq too
    np.testing.assert_allclose(check["opensim"], check["central"], rtol=0, atol=1e-7)


@needs_opensim
@pytest.mark.parametrize("mode", ["exact", "constrained"])
def test_fit_export_and_reload_in_opensim(tiny, tmp_path, mode):
    from ocp.polynomials.sampling import SamplingConfig

    model = load_osim(tiny)
    exact = OpenSimKinematics(model, cache=False)
    datasets = sample_muscles(model, SamplingConfig(grid_points=7), None, False, exact)
    assert [d.muscle for d in datasets] == ["m1", "m2"]  # m3 spans nothing
    assert datasets[1].dof_names == ["q2"]
    pset = polynomial_set(model, fit_muscles(datasets, mode))
    result = export_paths(tiny, pset, tmp_path / f"tiny_{mode}.osim")
    assert result.exported == ["m1", "m2"], result.table.reason.tolist()
    out = result.path
    q = np.random.default_rng(2).uniform(model.dof_range[:, 0], model.dof_range[:, 1], (30, 2))
    lengths, moment_arms, classes = opensim_kinematics(out, ["m1", "m2"], model.dof_names, q)
    assert classes == ["FunctionBasedPath", "FunctionBasedPath"]
    ours_l, ours_m = pset.evaluate(q)
    np.testing.assert_allclose(lengths, ours_l, rtol=0, atol=1e-9)
    np.testing.assert_allclose(moment_arms, ours_m, rtol=0, atol=1e-9)
    # and the fit is close to the geometry it was sampled from
    assert np.abs(lengths - planar_lengths(q)).max() < 1e-4


@needs_opensim
def test_polynomials_experiment_runs_on_an_osim_file(tiny, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    from experiments.cli import main

    code = main(
        [
            "run",
            "polynomials.yaml",
            "--out",
            str(tmp_path / "r"),
            "--quiet",
            "--set",
            f"model={tiny}",
            "--set",
            "modes=[exact, constrained]",
            "--set",
            "benchmark_modes=[exact]",
            "--set",
            "benchmark_postures=20",
            "--set",
            "benchmark_repeats=1",
            "--set",
            "structure=false",
        ]
    )
    assert code == 0
    import pandas as pd

    fit = pd.read_csv(tmp_path / "r" / "polynomials" / "fit_summary.csv")
    assert set(fit.muscle) == {"m1", "m2"}
    bench = pd.read_csv(tmp_path / "r" / "polynomials" / "benchmark.csv")
    assert bench.method.iloc[0] == "opensim_lengths_and_moment_arms"
    assert "speedup_vs_opensim" in bench


@needs_opensim
def test_aah_wrist_coupler_and_dofs():
    model = load_osim(AAH_MODEL)
    assert len(model.dof_names) == 31 and len(model.muscle_names) == 50
    wrist = {c["dependent"]: c["independent"] for c in model.couplers}
    assert wrist["ra_proximal_distal_r1_d"] == ["ra_wr_rd_ud"]
    assert wrist["ra_proximal_distal_r3_d"] == ["ra_wr_e_f"]
    assert "ra_el_e_f" not in model.structural_dofs["RA_FDP2"]  # FDP arises on the ulna
    assert {"ra_wr_e_f", "ra_mcp2_e_f", "ra_pip2_e_f", "ra_dip2_e_f"} <= set(
        model.structural_dofs["RA_FDP2"]
    )


def test_aah_names_map_to_the_seeds_functional_groups():
    from ocp.polynomials.structure import functional_group

    assert functional_group("RA_FDP3") == "finger flexors"
    assert functional_group("RA_ED4") == functional_group("EDC4_r") == "finger extensors"
    assert functional_group("RA_EPL") == "thumb"
    assert functional_group("RA_PT") == "wrist pronators"
    assert functional_group("RA_BIClong") == "other"


@needs_opensim
def test_polynomials_kind_end_to_end_on_an_osim(tiny, tmp_path, monkeypatch):
    """The ``polynomials`` kind on a .osim, as ``experiments run`` runs it: sampled in the
    worker, fitted, validated, benchmarked against OpenSim (seconds: 2 DOFs, coarse)."""
    import pandas as pd
    import yaml

    from experiments.core.runner import run_experiment

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    config = tmp_path / "tiny_osim.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "name": "tiny_osim",
                "kind": "polynomials",
                "model": str(tiny),
                "modes": ["exact"],
                "sampling": {"grid_points": 5},
                "structure": False,
                "benchmark_modes": ["exact"],
                "benchmark_postures": 20,
                "benchmark_repeats": 1,
            }
        )
    )
    folder = run_experiment(str(config), out=tmp_path / "out", quiet=True)
    fit = pd.read_parquet(folder / "fit_summary.parquet")
    exact = fit[fit.method == "exact"].set_index("muscle")
    assert sorted(exact.index) == ["m1", "m2"]  # m3 spans nothing: no polynomial
    assert (exact.rmse_length_test_pct < 0.5).all(), exact.rmse_length_test_pct
    assert "Targets against the seed" in (folder / "report.md").read_text()

"""Muscle-path discontinuities of .osim models (ocp/opensim/paths.py, path_repair.py, the
``experiments paths`` command): a tiny model (tests/wrap_model.py), whose wrap cylinder's quadrant
makes a path jump, is checked and repaired, and the repaired lengths are continuous; the
same model with a quadrant that does not jump gives nothing. AAH's detection is slow.
Skipped with a reason where opensim (the ``opensim`` extra) is not installed."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pandas as pd
import pytest
from wrap_model import build

from ocp.opensim import AAH_MODEL, load_osim, opensim_available
from ocp.opensim.client import worker
from ocp.opensim.path_repair import repair_paths
from ocp.opensim.paths import check_paths
from ocp.path_discontinuities import ScanSettings

pytestmark = pytest.mark.skipif(
    not opensim_available(), reason="opensim is not installed (pip install '.[opensim]')"
)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("wrap")
    return {
        "jump": build(folder / "jump.osim", "+x", via=True),
        "smooth": build(folder / "smooth.osim", "all"),
    }


def lengths(model, muscles, q):
    """OpenSim's own lengths on the whole model (the worker's ``lengths`` request)."""
    w = worker()
    out = str(w.file("lengths"))
    w.request(
        "lengths",
        model=str(model),
        muscles=list(muscles),
        dofs=["q1"],
        postures=w.save("q", q=np.asarray(q, float).reshape(-1, 1)),
        output=out,
    )
    return w.load(out)["lengths"]


def long_way_round(q: float) -> float:
    """m1's length the long way round the cylinder, by plane geometry: the tangents from
    its two points and the arc between their tangent points, clockwise from the origin's
    upper tangent point to the insertion's lower one (325 degrees at q1 = pi/6)."""
    a, b, r = np.array([-0.1, 0.05]), 0.1 * np.array([math.cos(q), math.sin(q)]), 0.02
    da, db = np.linalg.norm(a), np.linalg.norm(b)
    theta = math.atan2(a[1], a[0]) - math.atan2(b[1], b[0])  # the origin's angle beyond
    arc = 2 * math.pi + theta - math.acos(r / da) - math.acos(r / db)
    return math.sqrt(da**2 - r**2) + math.sqrt(db**2 - r**2) + r * arc


def test_the_quadrant_jump_and_the_via_point_are_found(models):
    check = check_paths(models["jump"])
    table = check.table()
    assert set(table.muscle) == {"m1", "m3"}  # m2 wraps the same cylinder smoothly
    m1 = table[table.muscle == "m1"].iloc[0]
    assert len(table[table.muscle == "m1"]) == 1 and m1.kind == "length_jump"
    assert (m1.wrap_object, m1.wrap_change, m1.wraps_before, m1.wraps_after) == (
        "cyl",
        "on",
        "",
        "cyl",
    )
    # before the jump the path is straight, after it the long way round the cylinder
    straight = math.dist((-0.1, 0.05), (0.1 * math.cos(m1.q), 0.1 * math.sin(m1.q)))
    assert m1.jump_mm == pytest.approx(1e3 * (long_way_round(m1.q) - straight), abs=1e-4)
    assert m1.q == pytest.approx(math.pi / 6, abs=1e-6)
    m3 = table[table.muscle == "m3"].iloc[0]
    assert (m3.kind, m3.path_point, m3.wrap_object) == ("length_jump", "m3_via", "")
    assert m3.q == pytest.approx(0.2 - 1e-5, abs=1e-7)  # OpenSim widens the range by 1e-5
    summary = check.summary().set_index("muscle")
    assert summary.loc["m1", "biggest_jump_mm"] == pytest.approx(m1.jump_mm)
    assert summary.loc["m2", "discontinuities"] == 0


def test_nothing_is_found_where_the_wrap_does_not_jump(models):
    """Quadrant "all": the path leaves the cylinder near q1 = -0.05 (a smooth onset,
    continuous in L and dL/dq), and nothing is reported for either muscle."""
    check = check_paths(models["smooth"])
    assert check.table().empty
    assert (check.summary().discontinuities == 0).all()
    # the onset is in the scanned range: the wrap is active at one end only
    active = check.scans["m1"].active[0][:, 0]
    assert active[0] and not active[-1]


def test_the_repair_makes_m1_continuous_and_leaves_every_other_path_alone(models, tmp_path):
    original = models["jump"].read_bytes()
    out = tmp_path / "repaired.osim"
    result = repair_paths(models["jump"], out)
    assert models["jump"].read_bytes() == original  # never over the original
    assert result.counts() == {"repaired": 1, "left": 1, "untouched": 1}
    status = result.muscle_table().set_index("muscle")
    assert status.loc["m1", "status"] == "repaired"
    assert status.loc["m1", "discontinuities_after"] == 0
    assert status.loc["m3", "status"] == "left" and "m3_via" in status.loc["m3", "reason"]
    diff = result.diff()
    assert list(diff.muscle) == ["m1"] and diff.written_as.iloc[0] == "cyl_m1"
    assert diff.property.iloc[0] == "quadrant" and json.loads(diff.before.iloc[0]) == "+x"
    assert abs(diff.default_length_change_mm.iloc[0]) <= 1.0
    assert diff.worst_moment_arm_change_pct.iloc[0] <= 5.0
    # the repaired file loads in OpenSim; m1 is continuous: on a grid 100 times finer
    # than the scan no step exceeds its max |dL/dq| times the spacing
    q = np.linspace(-0.4, 1.2, 16001)
    new, old = lengths(out, ["m1", "m2", "m3"], q), lengths(models["jump"], ["m1", "m2", "m3"], q)
    steps = np.abs(np.diff(new[:, 0]))  # |dL/dq| <= the insertion's 0.1 m from the pin
    assert steps.max() <= 0.1 * (q[1] - q[0])
    assert np.abs(np.diff(old[:, 0])).max() > 0.1  # the original jumps by 135 mm
    # on its main branch (before the jump) m1 is unchanged; m2 and m3 are unchanged
    assert np.abs(new[q < 0.5, 0] - old[q < 0.5, 0]).max() < 1e-12
    assert np.array_equal(new[:, 1:], old[:, 1:])
    assert result.after is not None and result.after.table().empty
    lengths_at_default = result.default_lengths.set_index("muscle")
    assert (lengths_at_default.repaired_m - lengths_at_default.original_m).abs().max() < 1e-3
    text = out.read_text()
    assert "<wrap_object>cyl_m1</wrap_object>" in text and text.count("<wrap_object>cyl<") == 1


def test_a_muscle_that_cannot_be_repaired_within_tolerance_is_left_unchanged(tmp_path):
    """With the default pose on the long-way branch (q1 = 0.8, as AAH's ED3 has its
    default inside an island), every fix moves the default-pose length by about 135 mm:
    m1 is left, with the reason, and no file is written when nothing is repaired."""
    model = build(tmp_path / "default_after.osim", "+x", default=0.8)
    out = tmp_path / "never.osim"
    result = repair_paths(model, out, ["m1"])
    row = result.muscle_table().iloc[0]
    assert row.status == "left" and row.discontinuities_after == row.discontinuities_before == 1
    assert "default-pose length by" in row.reason and "(allowed 1)" in row.reason
    assert result.output is None and not out.exists() and result.diff().empty
    tried = result.candidates()
    assert len(tried) == row.candidates_tried > 10
    assert (tried.default_length_change_mm.abs() > 100).any()


def test_the_repair_refuses_to_write_over_the_original(models):
    from ocp.errors import InputError

    with pytest.raises(InputError, match="original"):
        repair_paths(models["jump"], models["jump"])


def run_cli(args, capsys):
    from experiments.cli import main

    code = main(["--quiet", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_paths_commands_write_their_tables(models, tmp_path, capsys):
    folder = tmp_path / "check"
    code, out, _ = run_cli(["paths", "check", str(models["jump"]), "--out", str(folder)], capsys)
    assert code == 0 and "m1: 1 discontinuity" in out
    table = pd.read_parquet(folder / "discontinuities.parquet")
    csv = pd.read_csv(folder / "discontinuities.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == len(table) == 2
    marker = json.loads((folder / "paths.json").read_text())
    assert marker["sha256"] == hashlib.sha256(models["jump"].read_bytes()).hexdigest()
    # an earlier paths folder is replaced; any other folder is not
    assert run_cli(["paths", "check", str(models["smooth"]), "--out", str(folder)], capsys)[0] == 0
    assert pd.read_parquet(folder / "discontinuities.parquet").empty
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    code, _, err = run_cli(["paths", "check", str(models["jump"]), "--out", str(other)], capsys)
    assert code == 2 and "not replaced" in err and (other / "notes.txt").exists()

    new = tmp_path / "fixed.osim"
    code, out, _ = run_cli(["paths", "repair", str(models["jump"]), "--out", str(new)], capsys)
    assert code == 0 and "repaired 1, left 1, untouched 1" in out
    diff = pd.read_csv(tmp_path / "fixed_repair" / "repair_diff.csv")
    assert list(diff.written_as) == ["cyl_m1"] and new.is_file()


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["paths", "check", "missing.osim"], "model"),
        (["paths", "check", "{jump}", "--muscle", "nope"], "muscles"),
        (["paths", "check", "{jump}", "--hold", "nope"], "hold_dofs"),
        (["paths", "check", "{jump}", "--step-deg", "0"], "--step-deg"),
        (["paths", "repair", "{jump}", "--out", "{jump}"], "--out"),
        (["paths", "repair", "{jump}", "--length-tolerance-mm", "0"], "--length-tolerance-mm"),
        (["paths", "repair", "{jump}", "--moment-arm-tolerance-pct", "100"], "--moment-arm"),
        (["paths", "repair", "{jump}", "--out", "new.txt"], "--out"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    models, tmp_path, capsys, monkeypatch, args, field
):
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in models["jump"].parent.iterdir())
    code, _, err = run_cli([a.format(jump=models["jump"]) for a in args], capsys)
    assert code == 2
    assert err.startswith(f"error: {field}") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # no results folder, no model file
    assert sorted(p.name for p in models["jump"].parent.iterdir()) == before


@pytest.mark.slow
def test_aah_detection_finds_the_eight_known_muscles():
    """The 29 muscles of polynomials_aah.yaml over its 18 DOFs (minutes): at least
    ED3, ECRL, SUP, BIClong, BICshort, PT, ECRB and FPL have discontinuities
    (docs/opensim.md)."""
    import yaml

    from experiments.core.experiment_files import resolve_experiment

    config = yaml.safe_load(resolve_experiment("polynomials_aah.yaml").read_text())
    model = load_osim(AAH_MODEL, config["sampling"]["hold_dofs"], config["muscles"])
    check = check_paths(model, settings=ScanSettings())
    known = {"RA_ED3", "RA_ECRL", "RA_SUP", "RA_BIClong", "RA_BICshort", "RA_PT"}
    known |= {"RA_ECRB", "RA_FPL"}
    assert known <= set(check.flagged), known - set(check.flagged)
    summary = check.summary().set_index("muscle")
    assert summary.loc["RA_ED3", "biggest_jump_mm"] > 50
    assert summary.loc["RA_SUP", "wrap_objects"] == "RA_SUP"


def test_a_conditional_via_point_is_kept_on_the_path_where_that_keeps_the_default_pose(
    tmp_path,
):
    """m3's via point joins its path at q1 = 0.2 (a jump of millimetres). With the default
    pose where the point is on the path (q1 = 0.5) and that branch the longer one (0.2 to
    1.2 against -0.4 to 0.2), widening the point's range to q1's whole range removes the
    jump: the repaired m3 is continuous and unchanged wherever the point was active."""
    model = build(tmp_path / "via_on.osim", "+x", via=True, default=0.5)
    out = tmp_path / "via_repaired.osim"
    result = repair_paths(model, out, ["m3"])
    row = result.muscle_table().iloc[0]
    assert row.status == "repaired" and row.discontinuities_after == 0, row.reason
    diff = result.diff()
    assert list(diff.path_point) == ["m3_via"] and list(diff.property) == ["range"]
    assert json.loads(diff.after.iloc[0]) == pytest.approx([-0.4, 1.2])
    assert diff.written_as.iloc[0] == "m3/m3_via"
    q = np.linspace(-0.4, 1.2, 16001)
    new, old = lengths(out, ["m3"], q)[:, 0], lengths(model, ["m3"], q)[:, 0]
    assert np.abs(np.diff(old)).max() > 1e-3  # the original jumps
    assert np.abs(np.diff(new)).max() <= 0.2 * (q[1] - q[0])  # |dL/dq| <= 0.2 m
    assert np.abs(new[q > 0.21] - old[q > 0.21]).max() < 1e-12

"""``experiments export DIR --format opensim``: .mot/.sto files that our reader and OpenSim
read back with the same labels and values; bad folders fail with one line, writing nothing."""

import json
import subprocess

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from experiments.cli import main
from ocp.movements.storage_files import read_storage, write_storage
from ocp.opensim.client import opensim_available, opensim_python

needs_opensim = pytest.mark.skipif(
    not opensim_available(), reason="opensim is not installed (pip install '.[opensim]')"
)

DOFS = ["pro_sup_r", "mcp2_flexion_r", "cmc_flexion_r"]
MUSCLES = ["FDP2_r", "EDC2_r"]
MOVEMENTS = ["grasp/neutral", "pinch"]
CASES = [("sequential", "any"), ("sequential", "1"), ("ocp", "1")]


def _folder(root, rng):
    """A movement_cmes result folder with synthetic trajectories and cmes tables."""
    folder = root / "res"
    folder.mkdir()
    time = np.arange(7) * 0.01
    traj, cmes = [], []
    truth = {}
    for movement in MOVEMENTS:
        q = rng.normal(size=(time.size, len(DOFS)))
        truth[movement] = q
        for method, level in CASES:
            for i, t in enumerate(time):
                for j, dof in enumerate(DOFS):
                    traj.append((t, movement, level, method, dof, q[i, j], q[i, j] + 0.1))
            u = rng.uniform(size=(time.size, len(MUSCLES)))
            a = rng.uniform(size=(time.size, len(MUSCLES)))
            truth[(movement, method, level)] = (u, a)
            for i, t in enumerate(time):
                for j, muscle in enumerate(MUSCLES):
                    cmes.append((t, movement, level, method, muscle, u[i, j], a[i, j]))
    pd.DataFrame(
        traj,
        columns=["time", "movement", "stiffness", "method", "dof", "q_desired", "q_simulated"],
    ).to_parquet(folder / "trajectories.parquet")
    pd.DataFrame(
        cmes,
        columns=["time", "movement", "stiffness", "method", "muscle", "excitation", "activation"],
    ).to_parquet(folder / "cmes.parquet")
    manifest = {"kind": "movement_cmes", "tables": ["trajectories", "cmes"]}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    (folder / "config.yaml").write_text("name: res\nkind: movement_cmes\n")
    return folder, time, truth


def _expected(truth):
    """file name -> (labels, values) the export must write."""
    out = {}
    for movement in MOVEMENTS:
        stem = movement.replace("/", "-")
        out[f"{stem}.mot"] = (DOFS, truth[movement])
        for method, level in CASES:
            u, a = truth[(movement, method, level)]
            out[f"{stem}_{method}_{level}_controls.sto"] = (MUSCLES, u)
            out[f"{stem}_{method}_{level}_activations.sto"] = (MUSCLES, a)
    return out


def test_export_round_trips_through_our_reader(tmp_path, capsys):
    folder, time, truth = _folder(tmp_path, np.random.default_rng(0))
    assert main(["export", str(folder), "--format", "opensim"]) == 0
    out = folder / "opensim"
    expected = _expected(truth)
    assert sorted(p.name for p in out.iterdir()) == sorted([*expected, "export.json"])
    for name, (labels, values) in expected.items():
        table = read_storage(out / name)
        assert table.labels == labels and not table.in_degrees
        np.testing.assert_allclose(table.time, time, atol=1e-9, rtol=0)
        np.testing.assert_allclose(table.values, values, atol=1e-9, rtol=0)
    # a second export replaces the first (it is an earlier export); --out elsewhere
    assert main(["export", str(folder), "--format", "opensim"]) == 0
    assert main(["export", str(folder), "--format", "opensim", "--out", str(tmp_path / "x")]) == 0
    assert (tmp_path / "x" / "pinch.mot").is_file()
    assert not [p for p in tmp_path.rglob(".*partial*")]


@needs_opensim
def test_export_reads_in_opensim(tmp_path):
    folder, time, truth = _folder(tmp_path, np.random.default_rng(1))
    assert main(["export", str(folder), "--format", "opensim"]) == 0
    expected = _expected(truth)
    script = (
        "import json, sys\nimport opensim as osim\nout = {}\n"
        "for f in sys.argv[1:]:\n"
        "    t = osim.TimeSeriesTable(f)\n"
        "    s = osim.Storage(f)\n"
        "    out[f] = [list(t.getColumnLabels()), list(t.getIndependentColumn()),\n"
        "        [[t.getDependentColumnAtIndex(j)[i] for j in range(t.getNumColumns())]\n"
        "         for i in range(t.getNumRows())], s.getSize(), s.isInDegrees()]\n"
        "print(json.dumps(out))\n"
    )
    files = [str(folder / "opensim" / name) for name in expected]
    done = subprocess.run(
        [opensim_python(), "-c", script, *files], capture_output=True, text=True, check=True
    )
    read = json.loads(done.stdout.strip().splitlines()[-1])
    for name, (labels, values) in expected.items():
        got_labels, got_time, got_values, n_rows, in_degrees = read[str(folder / "opensim" / name)]
        assert got_labels == labels and n_rows == time.size and not in_degrees
        np.testing.assert_allclose(got_time, time, atol=1e-9, rtol=0)
        np.testing.assert_allclose(np.array(got_values), values, atol=1e-9, rtol=0)


def test_bad_folders_exit_2_with_one_line_and_write_nothing(tmp_path, capsys):
    folder, _, _ = _folder(tmp_path, np.random.default_rng(2))
    cases = {}
    other = tmp_path / "other"
    other.mkdir()
    cases["not a result folder"] = other
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    (wrong / "manifest.json").write_text(json.dumps({"kind": "static_postures", "tables": []}))
    (wrong / "config.yaml").write_text("name: w\nkind: static_postures\n")
    cases["kind 'static_postures'"] = wrong
    mujoco = tmp_path / "mujoco"  # a polynomials result exports only on an .osim model
    mujoco.mkdir()
    (mujoco / "manifest.json").write_text(json.dumps({"kind": "polynomials", "tables": []}))
    (mujoco / "config.yaml").write_text("name: m\nkind: polynomials\nmodel: myohand_r\n")
    cases["model 'myohand_r' is not an OpenSim .osim file"] = mujoco
    missing = tmp_path / "missing"
    missing.mkdir()
    for name in ("manifest.json", "config.yaml", "trajectories.parquet"):
        (missing / name).write_bytes((folder / name).read_bytes())
    cases["no cmes table"] = missing
    for what, path in cases.items():
        before = sorted(p.name for p in tmp_path.rglob("*"))
        assert main(["export", str(path), "--format", "opensim"]) == 2
        err = capsys.readouterr().err
        assert what in err and len(err.strip().splitlines()) == 1
        assert sorted(p.name for p in tmp_path.rglob("*")) == before
    # an --out that exists and is not an earlier export is never replaced
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "mine.txt").write_text("x")
    assert main(["export", str(folder), "--format", "opensim", "--out", str(keep)]) == 2
    assert "not an earlier export" in capsys.readouterr().err
    assert sorted(p.name for p in keep.iterdir()) == ["mine.txt"]


def test_export_out_with_an_export_json_and_a_file_of_the_users_is_not_deleted(tmp_path, capsys):
    """``--out DIR`` used to be replaced (deleted) whenever it held a file named
    export.json, with the user's thesis.tex beside it."""
    folder, _, _ = _folder(tmp_path, np.random.default_rng(3))
    fake = tmp_path / "fakeexp"
    fake.mkdir()
    (fake / "export.json").write_text("{}")
    (fake / "thesis.tex").write_text("x")
    assert main(["export", str(folder), "--format", "opensim", "--out", str(fake)]) == 2
    assert "not an earlier export" in _one_line(capsys.readouterr().err)
    assert sorted(p.name for p in fake.iterdir()) == ["export.json", "thesis.tex"]
    # an earlier export with the user's file added: kept too, naming the file
    real = tmp_path / "real"
    assert main(["export", str(folder), "--format", "opensim", "--out", str(real)]) == 0
    capsys.readouterr()
    listed = json.loads((real / "export.json").read_text())
    assert listed["toolkit"] == "inverse-motor-control"
    (real / "thesis.tex").write_text("x")
    assert main(["export", str(folder), "--format", "opensim", "--out", str(real)]) == 2
    assert "'thesis.tex'" in _one_line(capsys.readouterr().err)
    assert (real / "thesis.tex").is_file() and (real / "pinch.mot").is_file()
    (real / "thesis.tex").unlink()
    assert main(["export", str(folder), "--format", "opensim", "--out", str(real)]) == 0


def test_export_names_that_collide_are_refused(tmp_path, capsys):
    """A movement ``a-b`` and a movement ``a/b`` were both written as ``a-b.*``, and the
    export listed ``a-b.mot`` twice: one movement was lost."""
    folder, _, _ = _folder(tmp_path, np.random.default_rng(4))
    for name in ("trajectories", "cmes"):
        table = pd.read_parquet(folder / f"{name}.parquet")
        table["movement"] = table["movement"].replace({"grasp/neutral": "a-b", "pinch": "a/b"})
        table.to_parquet(folder / f"{name}.parquet")
    assert main(["export", str(folder), "--format", "opensim"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "movement 'a/b' and movement 'a-b' would both be written as a-b.mot" in line, line
    assert not (folder / "opensim").exists()
    assert not [p for p in tmp_path.rglob(".*partial*")]


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 6),
    st.integers(1, 4),
    st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False),
    st.booleans(),
)
def test_storage_round_trip_is_exact(n, m, scale, degrees):
    import tempfile
    from pathlib import Path

    rng = np.random.default_rng(n * 10 + m)
    time = np.cumsum(rng.uniform(0.001, 1.0, n))
    values = scale * rng.normal(size=(n, m))
    labels = [f"c{j}" for j in range(m)]
    with tempfile.TemporaryDirectory() as d:
        path = write_storage(Path(d) / "t.sto", time, labels, values, in_degrees=degrees)
        table = read_storage(path)
    assert table.labels == labels and table.in_degrees == degrees and table.name == "t"
    assert np.array_equal(table.time, time) and np.array_equal(table.values, values)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"labels": ["a", "a"]}, "labels"),
        ({"labels": ["time", "b"]}, "labels"),
        ({"time": np.array([0.0, 0.0, 1.0])}, "time"),
        ({"values": np.full((3, 2), np.nan)}, "finite"),
        ({"values": np.zeros((2, 2))}, "shape"),
    ],
)
def test_write_storage_refuses_bad_input(tmp_path, kwargs, message):
    args = {"time": np.arange(3.0), "labels": ["a", "b"], "values": np.zeros((3, 2)), **kwargs}
    with pytest.raises(ValueError, match=message):
        write_storage(tmp_path / "t.sto", **args)
    with pytest.raises(ValueError, match="allowed"):
        write_storage(tmp_path / "t.csv", np.arange(3.0), ["a"], np.zeros((3, 1)))


@pytest.mark.slow
def test_export_of_a_real_movement_cmes_run(tmp_path, capsys):
    path = tmp_path / "exp.yaml"
    path.write_text(
        "name: tiny\nkind: movement_cmes\nmovements: [grasp]\nstiffness: [1]\ndiagnostics: false\n"
    )
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    folder = tmp_path / "out" / "tiny"
    assert main(["export", str(folder), "--format", "opensim"]) == 0
    traj = pd.read_parquet(folder / "trajectories.parquet")
    cmes = pd.read_parquet(folder / "cmes.parquet")
    mot = read_storage(folder / "opensim" / "grasp-neutral.mot")
    dofs = list(dict.fromkeys(traj.dof))
    assert mot.labels == dofs
    q = traj.pivot(index="time", columns="dof", values="q_desired")[dofs].to_numpy()
    np.testing.assert_allclose(mot.values, q, atol=1e-9, rtol=0)
    controls = read_storage(folder / "opensim" / "grasp-neutral_sequential_1_controls.sto")
    muscles = list(dict.fromkeys(cmes.muscle))
    u = cmes.pivot(index="time", columns="muscle", values="excitation")[muscles].to_numpy()
    assert controls.labels == muscles
    np.testing.assert_allclose(controls.values, u, atol=1e-9, rtol=0)

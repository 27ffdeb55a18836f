"""``repair_paths: true`` in the ``polynomials`` kind (experiments/kinds/polynomials/repair.py,
ocp/opensim/repaired_model.py): on the tiny wrap model whose cylinder quadrant makes m1's
path jump by 135 mm, the run repairs the path first, fits the repaired model, fits m1's raw
path too, and the report shows both; a second run reads the repair from the cache; a
MuJoCo model with ``repair_paths`` is one line naming the field. Skipped with a reason
where opensim (the ``opensim`` extra) is not installed."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml
from wrap_model import build

from ocp.opensim import opensim_available

pytestmark = pytest.mark.skipif(
    not opensim_available(), reason="opensim is not installed (pip install '.[opensim]')"
)


def experiment(tmp_path, model, **fields):
    config = tmp_path / "repair.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "name": "repair",
                "kind": "polynomials",
                "model": str(model),
                "modes": ["exact"],
                "sampling": {"grid_points": 9},
                "structure": False,
                "benchmark_modes": ["exact"],
                "benchmark_postures": 20,
                "benchmark_repeats": 1,
                "repair_paths": True,
                **fields,
            }
        )
    )
    return config


def test_a_fit_on_repaired_paths_beside_the_raw_ones(tmp_path, monkeypatch):
    from experiments.core.runner import run_experiment

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    model = build(tmp_path / "jump.osim", "+x")
    original = model.read_bytes()
    folder = run_experiment(str(experiment(tmp_path, model)), out=tmp_path / "out", quiet=True)
    assert model.read_bytes() == original  # never over the original
    status = pd.read_parquet(folder / "repair_muscles.parquet").set_index("muscle").status
    assert status.to_dict() == {"m1": "repaired", "m2": "untouched"}
    repaired = folder / "jump_repaired.osim"
    assert "<wrap_object>cyl_m1</wrap_object>" in repaired.read_text()
    fit = pd.read_parquet(folder / "fit_summary.parquet")
    fit = fit[fit.method == "exact"].set_index("muscle")
    raw = pd.read_parquet(folder / "raw_paths.parquet").set_index("muscle")
    assert list(raw.index) == ["m1"] and list(raw.method) == ["exact"]
    # the raw path jumps by 135 mm over its 9-point grid; the repaired one is smooth
    assert raw.loc["m1", "rmse_length_test_pct"] > 1.0
    assert fit.loc["m1", "rmse_length_test_pct"] < 0.1
    report = (folder / "report.md").read_text()
    assert "Muscle paths repaired before fitting" in report
    assert "cyl" in report and "quadrant" in report
    # the same run again reads the repair from the cache and writes the same tables
    again = run_experiment(str(experiment(tmp_path, model)), out=tmp_path / "again", quiet=True)
    assert "(cached)" in (again / "log.txt").read_text()
    pd.testing.assert_frame_equal(
        pd.read_parquet(again / "repair_diff.parquet"),
        pd.read_parquet(folder / "repair_diff.parquet"),
    )
    assert (again / "jump_repaired.osim").read_bytes() == repaired.read_bytes()


def test_repair_paths_on_a_mujoco_model_is_one_line_naming_the_field(tmp_path, capsys):
    from experiments.cli import main

    config = experiment(tmp_path, "myoelbow")
    code = main(["--quiet", "validate", str(config)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "repair_paths" in err and ".osim" in err


def test_a_stopped_repair_resumes_from_its_finished_muscles(tmp_path, monkeypatch):
    """A repair interrupted after its first muscle keeps that muscle's outcome; the next
    call reads it instead of searching again and writes the same repaired model."""
    import ocp.opensim.path_repair as path_repair
    from ocp.opensim.repaired_model import repaired_model

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    model = build(tmp_path / "jump.osim", "+x", via=True)  # m1 repaired, m3 left
    searched = []
    real = path_repair._MuscleSearch.run

    def stop_after_the_first(self):
        if searched:
            raise KeyboardInterrupt
        searched.append(self.muscle)
        return real(self)

    monkeypatch.setattr(path_repair._MuscleSearch, "run", stop_after_the_first)
    with pytest.raises(KeyboardInterrupt):
        repaired_model(model, None)
    assert searched == ["m1"]
    kept = list((tmp_path / "xdg").rglob("*.muscles/*.json"))
    assert [p.name for p in kept] == ["m1.json"]

    searched.clear()
    monkeypatch.setattr(
        path_repair._MuscleSearch, "run", lambda self: (searched.append(self.muscle), real(self))[1]
    )
    resumed = repaired_model(model, None)
    assert searched == ["m3"]  # m1 was read back, not searched again
    assert resumed.counts == {"repaired": 1, "left": 1, "untouched": 1}
    assert not list((tmp_path / "xdg").rglob("*.muscles"))  # folded into the entry
    fresh = path_repair.repair_paths(model, tmp_path / "fresh.osim")
    assert resumed.path.read_text() == fresh.output.read_text()

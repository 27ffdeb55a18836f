"""Every cache entry is keyed on the content of the model, never on its name alone
(issue 23, item 1): an MJCF file edited at the same path refits and resamples, and a
sweep's chunks are not reused for an edited model or muscle table."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from probe_mjcf import write_probe

from experiments.core.runner import run_experiment
from ocp.model import load_model, model_content_key
from ocp.polynomials.cache import cached_polynomial_set
from ocp.polynomials.sampling import SamplingConfig

COARSE = SamplingConfig(grid_points=5, min_grid_points=3, max_grid_size=200)


@pytest.fixture
def xdg(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg"


def test_content_key_follows_the_model_not_its_name(tmp_path):
    path = write_probe(tmp_path / "m.xml", 2)
    first = load_model(str(path)).cache_key
    assert load_model(str(path)).cache_key == first  # the same file: the same key
    assert "mujoco " in first and "myo-sim " in first
    write_probe(path, 3)
    assert load_model(str(path)).cache_key != first  # a muscle added
    write_probe(path, 3, third_site=0.03)
    moved = load_model(str(path)).cache_key
    write_probe(path, 3, third_site=0.02)
    assert moved != load_model(str(path)).cache_key  # one site moved by 1 cm
    elbow = load_model("myoelbow")
    assert model_content_key(elbow.mj_model) == model_content_key(load_model("myoelbow").mj_model)


def test_an_edited_mjcf_refits_its_polynomial_set(xdg, tmp_path):
    path = write_probe(tmp_path / "m.xml", 2)
    two = cached_polynomial_set(load_model(str(path)), "exact", COARSE, 3, 2)
    assert two.muscle_names == ["m_flex", "m_ext"]
    write_probe(path, 3)  # a third muscle, same path
    model = load_model(str(path))
    three = cached_polynomial_set(model, "exact", COARSE, 3, 2)
    assert three.muscle_names == ["m_flex", "m_ext", "m_third"]
    write_probe(path, 3, third_site=-0.06)  # the third muscle's path edited
    moved = cached_polynomial_set(load_model(str(path)), "exact", COARSE, 3, 2)
    q = np.array([[0.3, -0.2], [-0.5, 0.4]])
    before, after = three.evaluate(q)[0][:, 2], moved.evaluate(q)[0][:, 2]
    from ocp.kinematics import ExactKinematics

    exact = ExactKinematics(load_model(str(path))).evaluate(q)[0][:, 2]
    assert np.all(np.abs(before - exact) > 4e-3)  # the old fit is off the edited path ...
    assert np.all(np.abs(after - exact) < 2.5e-3)  # ... the refit follows it (power 3)


def test_polynomials_rerun_after_adding_a_muscle(xdg, tmp_path):
    """The issue's reproduction: fit, add a third muscle to the same file, run again."""
    path = write_probe(tmp_path / "m.xml", 2)
    config = tmp_path / "p.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "name": "probe",
                "kind": "polynomials",
                "model": str(path),
                "modes": ["exact"],
                "sampling": {"grid_points": 5},
                "structure": False,
                "benchmark_postures": 20,
                "benchmark_repeats": 1,
            }
        )
    )
    import pandas as pd

    folder = run_experiment(str(config), out=tmp_path / "a", quiet=True)
    assert set(pd.read_parquet(folder / "fit_summary.parquet").muscle) == {"m_flex", "m_ext"}
    write_probe(path, 3)
    folder = run_experiment(str(config), out=tmp_path / "b", quiet=True)
    fit = pd.read_parquet(folder / "fit_summary.parquet")
    assert set(fit.muscle) == {"m_flex", "m_ext", "m_third"}
    assert (fit[fit.method == "exact"].rmse_length_test_pct < 1.0).all()


@pytest.mark.parametrize("kind", ["static_postures", "movement_cmes"])
def test_sweep_chunk_key_follows_the_model_file_and_tables(tmp_path, kind):
    import importlib

    Config = importlib.import_module(f"experiments.kinds.{kind}.config").Config
    path = write_probe(tmp_path / "m.xml", 2)
    fields = {"name": "c", "kind": kind, "model": str(path)}
    first = Config.model_validate(fields).fingerprint()
    assert Config.model_validate(fields).fingerprint() == first
    write_probe(path, 3)
    assert Config.model_validate(fields).fingerprint() != first  # same path, another model
    table = tmp_path / "dofs.csv"
    table.write_text("dof,k_star_nm_per_rad\nelbow,1.0\n")
    with_table = Config.model_validate({**fields, "dof_table": str(table)}).fingerprint()
    table.write_text("dof,k_star_nm_per_rad\nelbow,2.0\n")
    edited = Config.model_validate({**fields, "dof_table": str(table)}).fingerprint()
    assert edited != with_table  # the table's content counts, not its name

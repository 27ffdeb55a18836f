"""Experiment kind ``cpg``: config validation and a tiny end-to-end run."""

from __future__ import annotations

import pandas as pd
import pytest
from pydantic import ValidationError

from experiments.cpg import Config
from experiments.runner import run_experiment


def test_config_rejects_unknown_fields_and_analyses():
    with pytest.raises(ValidationError):
        Config(name="x", kind="cpg", nlp_start=3)
    with pytest.raises(ValidationError):
        Config(name="x", kind="cpg", analyses=["hopping"])
    assert "fit" in Config(name="x", kind="cpg").analyses


def test_tiny_run_writes_report_and_tables(tmp_path):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "name: tiny\nkind: cpg\nseed: 1\n"
        "analyses: [phenomenology, throughput, sensitivity, fit]\n"
        "velocity_inputs: 4\nthroughput_sets: 200\nsensitivity_sets: 50\nnlp_starts: 2\n"
        "scipy: {n_seeds: 1, n_brute: 2, niter: 0, local_maxiter: 2}\n"
    )
    folder = run_experiment(str(cfg), out=tmp_path / "out", quiet=True)
    report = (folder / "report.md").read_text()
    assert "Fit: CasADi NLP" in report and "velocity hypothesis" in report
    runs = pd.read_csv(folder / "fit_runs.csv")
    nlp = runs[runs.route == "nlp_ipopt"]
    assert len(nlp) == 2 and nlp.valid.any()
    assert set(runs.route) >= {"basinhopping+COBYLA", "basinhopping+TNC"}
    gait = pd.read_csv(folder / "gait_seed.csv")
    assert len(gait) == 4 and (gait.speed > 0).all()

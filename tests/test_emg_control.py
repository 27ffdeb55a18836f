"""Experiment kind ``emg_control``: config validation and a tiny end-to-end run."""

from __future__ import annotations

import pandas as pd
import pytest

from experiments.config import ConfigError
from experiments.runner import run_experiment

TINY = """name: tiny_emg
kind: emg_control
movements: [grasp/neutral, thumb_opposition/neutral]
subject: {repetitions: 4, dropout_probability: DROPOUT}
processing: {nan_policy: POLICY}
test_repetitions: [4]
selection: {drop_worst_movements: 1, drop_worst_repetitions: 1}
sweep: {movements: [grasp/neutral], levels: {motor_noise: [0.0, 0.5], crosstalk: [0.3]}}
timing: {decoder_frames: 200, repeats: 1}
"""


def _write(tmp_path, dropout=0.0, policy="interpolate", extra=""):
    path = tmp_path / "tiny.yaml"
    text = TINY.replace("DROPOUT", str(dropout)).replace("POLICY", policy)
    path.write_text(text + extra)
    return path


def test_tiny_run_writes_tables_and_a_synthetic_report(tmp_path):
    folder = run_experiment(str(_write(tmp_path, 0.25, "reject")), tmp_path / "out", quiet=True)
    report = (folder / "report.md").read_text()
    assert "synthetic" in report.lower() and "9.77" in report and "18.99" in report
    tracking = pd.read_csv(folder / "emg_tracking.csv")
    assert {"movement", "repetition", "dof", "dof_kind", "deviation_pct_rom", "selection"} <= set(
        tracking.columns
    )
    assert set(tracking.dof_kind) == {"static", "dynamic"}
    assert set(tracking.selection) == {"none", "seed"} and set(tracking.split) == {"train", "test"}
    grasp = tracking[(tracking.movement == "grasp/neutral") & (tracking.selection == "none")]
    assert set(grasp[grasp.dof_kind == "static"].dof) == {"pro_sup_r", "flexion_r"}
    assert tracking.deviation_pct_rom.notna().all() and (tracking.deviation_pct_rom >= 0).all()
    nan = pd.read_csv(folder / "nan_segments.csv")
    assert len(nan) > 0 and set(nan.outcome) == {"rejected"}
    rejected = set(zip(nan.movement, nan.repetition, strict=True))
    seen = set(zip(tracking.movement, tracking.repetition, strict=True))
    assert not rejected & seen  # rejected repetitions are listed, never decoded
    selection = pd.read_csv(folder / "selection.csv")
    assert (selection.dropped == "movement").sum() == 1
    assert set(tracking[tracking.selection == "seed"].movement) == {
        k
        for k in ("grasp/neutral", "thumb_opposition/neutral")
        if k not in set(selection.movement[selection.dropped == "movement"])
    }
    timing = pd.read_csv(folder / "loop_timing.csv")
    assert timing.component.iloc[-1] == "loop = decoder + forward step"
    assert (timing.ms_per_frame_median > 0).all()
    sweep = pd.read_csv(folder / "noise_sweep.csv")
    assert list(sweep.parameter) == ["motor_noise", "motor_noise", "crosstalk"]
    floor = pd.read_csv(folder / "decoder_floor.csv")
    assert list(floor.case)[:2] == ["CMEs (no decoding)", "CMEs through their PCA"]
    assert floor.reconstruction_mean_pct.iloc[0] == 0.0
    example = pd.read_csv(folder / "synthetic_emg_example.csv")
    assert set(example.data) == {"synthetic"} and example.shape[1] == 18
    for figure in ("fig3_10a_trace", "fig3_10bc_deviation_histograms", "noise_sweep"):
        assert (folder / f"{figure}.png").is_file()


def test_bad_configs(tmp_path):
    with pytest.raises(ConfigError, match="test_repetitions: \\[9\\] exceed subject.repetitions"):
        run_experiment(str(_write(tmp_path, extra="test_repetitions: [9]\n")), tmp_path, quiet=True)
    with pytest.raises(ConfigError, match="processing.nan_policy"):
        run_experiment(str(_write(tmp_path, policy="drop")), tmp_path, quiet=True)
    with pytest.raises(
        ConfigError, match="field 'sweep.levels': unknown subject parameters \\['noise'\\]"
    ):
        run_experiment(
            str(_write(tmp_path, extra="sweep: {levels: {noise: [1.0]}}\n")), tmp_path, quiet=True
        )
    with pytest.raises(ValueError, match="trace_movement"):
        run_experiment(
            str(_write(tmp_path, extra="trace_movement: wrist_fe/neutral\n")), tmp_path, quiet=True
        )

"""``ocp.emg.decoding`` and ``solvers.emg_regression.fit_decoder`` on hand-made data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ocp.emg.decoding import (
    deviation_medians,
    error_pct_peak,
    select_worst,
    split_pairs,
)
from solvers.emg_regression import RegressionSettings, fit_decoder


def test_error_pct_peak_by_hand():
    decoded = np.array([[0.1, 0.0, 0.5], [0.3, 0.0, 0.5]])
    cme = np.array([[0.2, 0.0, 0.5], [0.2, 0.0, 0.1]])
    peak = np.array([0.5, 0.0, 0.4])
    error = error_pct_peak(decoded, cme, peak)
    assert error[0] == pytest.approx(100 * 0.1 / 0.5)
    assert error[1] == 0.0  # an unrecruited muscle divides by RECRUITED, not by 0
    assert error[2] == pytest.approx(100 * 0.2 / 0.4)
    assert error_pct_peak(cme, cme, peak) == pytest.approx(np.zeros(3))


def test_split_pairs_keeps_order_and_partitions():
    pairs = [("b", 2), ("a", 1), ("a", 3), ("b", 1)]
    train, test = split_pairs(pairs, [1])
    assert train == [("b", 2), ("a", 3)] and test == [("a", 1), ("b", 1)]
    assert sorted(train + test) == sorted(pairs)


def _tracking(deviation: dict[tuple[str, int], float]) -> pd.DataFrame:
    rows = [
        {"movement": m, "repetition": r, "dof": d, "deviation_pct_rom": v + i}
        for (m, r), v in deviation.items()
        for i, d in enumerate(("x", "y"))
    ]
    return pd.DataFrame(rows)


def test_select_worst_drops_the_worst_movement_then_repetitions():
    deviation = {("a", 1): 1.0, ("a", 2): 5.0, ("a", 3): 2.0, ("b", 1): 9.0, ("b", 2): 8.0}
    deviation |= {("c", 1): 3.0, ("c", 2): 0.0, ("c", 3): 4.0}
    kept, pairs, dropped = select_worst(_tracking(deviation), ["a", "b", "c"], 1, 1)
    assert kept == ["a", "c"]
    assert pairs == [("a", 1), ("a", 3), ("c", 1), ("c", 2)]
    movement = dropped[dropped.dropped == "movement"]
    assert list(movement.movement) == ["b"]
    assert movement.mean_deviation_pct_rom.iloc[0] == pytest.approx(8.5 + 0.5)
    reps = dropped[dropped.dropped == "repetition"]
    assert list(zip(reps.movement, reps.repetition, strict=True)) == [("a", 2), ("c", 3)]
    kept, _, _ = select_worst(_tracking(deviation), ["a", "b", "c"], 0, 0, ["a"])
    assert kept == ["b", "c"]
    with pytest.raises(ValueError, match=r"drop_movements: \['z'\] are not in movements"):
        select_worst(_tracking(deviation), ["a", "b", "c"], 0, 0, ["z"])
    with pytest.raises(ValueError, match="every movement would be dropped"):
        select_worst(_tracking(deviation), ["a", "b", "c"], 3, 0)


def test_deviation_medians_by_hand():
    track = pd.DataFrame(
        {"dof_kind": ["static", "static", "dynamic"], "deviation_pct_rom": [1.0, 3.0, 7.0]}
    )
    recon = pd.DataFrame({"recruited": [True, True, False], "error_pct_peak": [2.0, 4.0, 99.0]})
    out = deviation_medians([track], [recon])
    assert out["static_median_pct_rom"] == 2.0 and out["dynamic_median_pct_rom"] == 7.0
    assert out["reconstruction_mean_pct"] == 3.0
    assert out["reconstruction_sd_pct"] == pytest.approx(np.std([2.0, 4.0], ddof=1))
    assert all(np.isnan(v) for v in deviation_medians([], []).values())


def test_fit_decoder_recovers_a_linear_map():
    """EMG made from the excitations by a known full-rank mixing: the fitted decoder
    returns the excitations (no clipping inside [0, 1])."""
    rng = np.random.default_rng(3)
    excitation = {k: 0.2 + 0.6 * rng.random((50, 3)) for k in ("a", "b")}
    mixing = rng.standard_normal((3, 5))
    emg = {(k, r): excitation[k] @ mixing for k in excitation for r in (1, 2)}
    settings = RegressionSettings(variance=1.0)
    problem, decoder, result = fit_decoder(emg, excitation, sorted(emg), settings)
    assert result.success and problem.emg.n_components == 3
    assert decoder.decode(emg["a", 1]) == pytest.approx(excitation["a"], abs=1e-9)
    with pytest.raises(ValueError, match="pairs: no training"):
        fit_decoder(emg, excitation, [], settings)

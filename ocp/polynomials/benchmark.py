"""Benchmark of muscle-kinematics evaluators: MuJoCo, exact kinematics, polynomial sets.

Single calls are timed one by one (``time.perf_counter_ns``) and summarised by their
median and IQR, so that preemption on a loaded machine does not shift the figures; batch
calls by their time per posture; compiled code also by its own loop inside C.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import pandas as pd

from ocp.kinematics import ExactKinematics
from ocp.model import MusculoskeletalModel
from ocp.polynomials.codegen import CompiledPolynomialSet, compile_set
from ocp.polynomials.sets import PolynomialSet

__all__ = [
    "timing_row",
    "time_single",
    "time_batch",
    "time_inside_c",
    "benchmark_evaluators",
    "reference_row",
]


def reference_row(table: pd.DataFrame) -> tuple[str, str]:
    """(method, speed-up column) of the exact reference of a benchmark table: MuJoCo's
    ``mj_fwdPosition``, or OpenSim's lengths and moment arms for an ``.osim`` model."""
    if "speedup_vs_mujoco" in table:
        return "mujoco_mj_fwdPosition", "speedup_vs_mujoco"
    return "opensim_lengths_and_moment_arms", "speedup_vs_opensim"


def timing_row(method: str, samples_us: np.ndarray, kind: str, memory_kb: float) -> dict:
    """Median, IQR and throughput of timing samples, one benchmark row.

    Parameters
    ----------
    method
        The evaluator's label.
    samples_us
        Microseconds per posture, one per sample.
    kind
        How it was called: "single", "batch" or "inside_c".
    memory_kb
        Coefficient memory of the evaluator.

    Returns
    -------
    dict
        method, call, median_us_per_posture, iqr_us, throughput_postures_per_s, memory_kb.
    """
    q1, med, q3 = np.percentile(samples_us, [25, 50, 75])
    return {
        "method": method,
        "call": kind,
        "median_us_per_posture": float(med),
        "iqr_us": float(q3 - q1),
        "throughput_postures_per_s": 1e6 / float(med),
        "memory_kb": memory_kb,
    }


def time_single(fn: Callable[[np.ndarray], Any], postures: np.ndarray, repeats: int) -> np.ndarray:
    """Per-call microseconds of ``fn(q)`` for every posture, ``repeats`` times over.

    Parameters
    ----------
    fn
        The evaluator of one posture.
    postures
        (N, n_dofs) postures.
    repeats
        Passes over the postures.

    Returns
    -------
    ndarray
        N * repeats samples (us).
    """
    out = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        for q in postures:
            t0 = clock()
            fn(q)
            out.append(clock() - t0)
    return np.asarray(out, dtype=float) / 1000.0


def time_batch(fn: Callable[[np.ndarray], Any], postures: np.ndarray, repeats: int) -> np.ndarray:
    """Microseconds per posture of one batch call ``fn(postures)``, ``repeats`` times.

    Parameters
    ----------
    fn
        The evaluator of a batch of postures.
    postures
        (N, n_dofs) postures.
    repeats
        Calls.

    Returns
    -------
    ndarray
        ``repeats`` samples (us per posture).
    """
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(postures)
        out.append(1e6 * (time.perf_counter() - t0) / len(postures))
    return np.asarray(out)


def time_inside_c(
    comp: CompiledPolynomialSet, postures: np.ndarray, repeats: int, block: int = 50
) -> np.ndarray:
    """Microseconds per call of the C timing loop, one sample per block of postures.

    Short blocks (about 0.1 ms) make the median robust to preemption on a loaded machine,
    like the median of single calls timed from Python.

    Parameters
    ----------
    comp
        The compiled evaluator (its ``bench_ns`` loop, 2 passes per block).
    postures
        (N, n_dofs) postures.
    repeats
        Passes over the postures.
    block
        Postures per sample.

    Returns
    -------
    ndarray
        repeats * ceil(N / block) samples (us).
    """
    starts = range(0, len(postures), block)
    return np.array(
        [comp.bench_ns(postures[s : s + block], 2) / 1000.0 for _ in range(repeats) for s in starts]
    )


def benchmark_evaluators(
    model: MusculoskeletalModel,
    exact: ExactKinematics,
    sets: dict[str, PolynomialSet],
    n_postures: int,
    repeats: int,
    seed: int = 0,
    log: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """Evaluation time of all muscles' kinematics at one posture and in batch.

    Evaluators: MuJoCo's ``mj_fwdPosition`` (with the dense moment-arm matrix), the exact
    kinematics (single and batch) or, for an OpenSim model, its lengths and
    ``computeMomentArm`` about the structurally spanned DOFs timed inside the worker on
    ``OPENSIM_POSTURES`` postures, and per polynomial set its numpy evaluation (single,
    batch), its CasADi function (single) and, where a C compiler is found, its compiled
    library (single call from Python, batch, and the timing loop inside C, with the
    largest difference from numpy).

    Parameters
    ----------
    model
        The model.
    exact
        Its exact kinematics.
    sets
        Polynomial sets by label (the fitting mode).
    n_postures
        Random postures, uniform in the joint ranges (single calls of numpy and CasADi
        use the first 200).
    repeats
        Repetitions of every timing.
    seed
        Seed of the postures.
    log
        Called with a line when the compiled evaluator is unavailable.

    Returns
    -------
    pandas.DataFrame
        One row per evaluator and call (``timing_row``), with ``speedup_vs_mujoco``
        against single calls of ``mj_fwdPosition`` (``speedup_vs_opensim`` against
        OpenSim's lengths and moment arms for an OpenSim model).
    """
    rng = model.dof_range
    u = np.random.default_rng(seed).random((n_postures, model.n_dofs))
    postures = rng[:, 0] + u * (rng[:, 1] - rng[:, 0])
    reps = repeats
    if getattr(model, "mj_model", None) is None:  # OpenSim: timed inside its worker
        times = exact.time_single(postures[:OPENSIM_POSTURES])
        rows = [
            timing_row(
                "opensim_lengths_and_moment_arms",
                times["lengths_and_moment_arms_us"],
                "single",
                0.0,
            ),
            timing_row("opensim_lengths", times["lengths_us"], "single", 0.0),
        ]
    else:
        rows = _mujoco_rows(model, exact, postures, reps)
    for mode, pset in sets.items():
        kb = pset.coefficient_kilobytes
        rows.append(
            timing_row(
                f"polynomial_{mode}_numpy",
                time_single(pset.evaluate, postures[:200], reps),
                "single",
                kb,
            )
        )
        rows.append(
            timing_row(
                f"polynomial_{mode}_numpy", time_batch(pset.evaluate, postures, reps), "batch", kb
            )
        )
        fun = pset.casadi_function()
        rows.append(
            timing_row(
                f"polynomial_{mode}_casadi_function",
                time_single(fun, postures[:200], reps),
                "single",
                kb,
            )
        )
        try:
            comp = compile_set(pset)
        except RuntimeError as err:
            if log is not None:
                log(f"compiled evaluator unavailable: {err}")
            continue
        l_np, m_np = pset.evaluate(postures)
        l_c, m_c = comp.evaluate(postures)
        agree = max(np.abs(l_c - l_np).max(), np.abs(m_c - m_np).max())
        lib_kb = comp.library_kilobytes
        for row in (
            timing_row(
                f"polynomial_{mode}_compiled",
                time_single(comp.evaluate_one, postures, reps),
                "single",
                kb,
            ),
            timing_row(
                f"polynomial_{mode}_compiled",
                time_batch(comp.evaluate, postures, reps),
                "batch",
                kb,
            ),
            timing_row(
                f"polynomial_{mode}_compiled",
                time_inside_c(comp, postures, reps),
                "inside_c",
                kb,
            ),
        ):
            row["library_kb"] = lib_kb
            row["compile_seconds"] = comp.compile_seconds
            row["max_abs_diff_vs_numpy"] = float(agree)
            rows.append(row)
    table = pd.DataFrame(rows)
    method = rows[0]["method"]
    ref = table.loc[
        (table.method == method) & (table.call == "single"), "median_us_per_posture"
    ].iloc[0]
    column = "speedup_vs_mujoco" if method == "mujoco_mj_fwdPosition" else "speedup_vs_opensim"
    table[column] = ref / table["median_us_per_posture"]
    return table


#: postures timed on an OpenSim model (milliseconds each on AAH)
OPENSIM_POSTURES = 20


def _mujoco_rows(
    model: MusculoskeletalModel, exact: ExactKinematics, postures: np.ndarray, reps: int
) -> list[dict]:
    """MuJoCo's ``mj_fwdPosition`` and the exact kinematics, single and batch."""
    mj, data = model.mj_model, mujoco.MjData(model.mj_model)
    dense = np.zeros((mj.nu, mj.nv))

    def fwd(q: np.ndarray) -> None:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(mj, data)
        mujoco.mju_sparse2dense(
            dense, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind
        )
        data.actuator_length.copy()

    rows = [timing_row("mujoco_mj_fwdPosition", time_single(fwd, postures, reps), "single", 0.0)]
    rows.append(
        timing_row("mujoco_exact_kinematics", time_single(exact.at, postures, reps), "single", 0.0)
    )
    rows.append(
        timing_row("mujoco_exact_kinematics", time_batch(exact.evaluate, postures, 3), "batch", 0.0)
    )
    return rows

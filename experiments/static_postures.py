"""Experiment kind ``static_postures``: static CMEs over the postures (docs/spec.md, section 2).

Every posture of the 5^8 grid (``problems.static_dataset``), or a seeded random subset of
it, is solved at every stiffness level ("any", 0, 0.5, 1, 1.5, 2 x K*). Inverse dynamics
(``static_inverse_dynamics`` = ``mj_inverse`` at rest, gravity on, forearm fixed as
MyoHand is compiled) run once per posture for all levels. The rows come from the
polynomial kinematics with the exact stiffness derivative (``problems.static_stiffness``),
or from MuJoCo with the seed's central differences. The QPs go through the fast path
(``solvers.batch_qp.solve_static_levels``: all levels of a chunk in one native C call,
warm-started along the grid's neighbour chain and the levels, ``problem_sources``).
Chunks run on a process pool (``experiments.executor``), are written atomically and
resumed; a chunk's tables do not depend on the chunking.

Stages: setup, sweep (chunks), write, analysis, reference (fast path vs the CVXPY
reference, solver timings), derivative (exact vs central-difference stiffness rows),
figures. The last one is ``report(config, tables, ctx)``: figures and report text from the
tables alone (``experiments report DIR`` calls it on a result folder's saved tables).
Facts only the run knows go to tables first: ``static_meta`` (grid size, supinating group,
CME regression) and the ``timing`` table's ``note`` (recomputed chunks).
"""

from __future__ import annotations

import contextlib
import hashlib
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from experiments.config import ExperimentConfig, Weights
from experiments.executor import (
    ChunkStore,
    ExecutorConfig,
    config_fingerprint,
    make_executor,
    read_sweep,
    run_sweep,
)
from experiments.runner import RunContext, SavedTables
from problems.static_dataset import (
    STIFFNESS_LEVELS,
    PostureGrid,
    chunk_bounds,
    level_label,
    parse_stiffness_level,
)

SEED = {  # the seed's published values (chapter 3, static part)
    "torque_error_pct": 0.15,
    "cme_max_unloaded_pct": 50.0,
    "cme_median_2k_pct": 20.0,
    "coactivation_stiffness_r": 0.60,
}
PRONATORS = ("PT_r", "PQ_r")
SUPINATION_DOF = "pro_sup_r"
WARM_FROM_POSTURE = ("any", "0", "0.5")  # measured: docs/static_postures.md
Tables = Mapping[str, pd.DataFrame] | SavedTables  # what report() reads


class Config(ExperimentConfig):
    kind: Literal["static_postures"]
    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    kinematics: Literal["polynomial", "exact"] = "polynomial"
    polynomial_mode: Literal["exact", "constrained", "unconstrained"] = "exact"
    polynomial_file: str | None = Field(
        None, description="PolynomialSet JSON (e.g. polynomials_exact.json); default: cached fit"
    )
    stiffness_derivative: Literal["exact", "central_difference"] = "exact"
    n_levels: int = Field(5, ge=1, le=9, description="levels per cDOF")
    level_fraction: float = Field(0.9, ge=0.0, le=1.0, description="levels span this of the ROM")
    levels: dict[str, list[float]] | None = Field(None, description="explicit levels per cDOF")
    stiffness_levels: list[str | float] = Field(default_factory=lambda: list(STIFFNESS_LEVELS))
    gravity: bool = Field(True, description="False: unloaded postures (gravity off)")
    full: bool = Field(False, description="all n_levels^8 postures (overrides n_postures)")
    n_postures: int = Field(20_000, ge=1, description="seeded random subset when not full")
    chunk_size: int = Field(2_500, ge=1, description="postures per chunk")
    executor: ExecutorConfig = ExecutorConfig()
    solver: Literal["auto", "native", "daqp", "bvls"] = "auto"
    weights: Weights = Weights()
    resume: bool = True
    chunk_dir: str | None = Field(None, description="chunk folder (default: user cache)")
    reference_postures: int = Field(60, ge=0, description="postures checked against CVXPY")
    derivative_postures: int = Field(2_000, ge=0, description="exact vs central differences")
    figure_sample: int = Field(20_000, ge=100, description="points per scatter plot")

    @field_validator("stiffness_levels")
    @classmethod
    def _levels_ok(cls, value: list[str | float]) -> list[str | float]:
        if not value:
            raise ValueError("at least one stiffness level is needed")
        labels = [level_label(parse_stiffness_level(v)) for v in value]
        if len(set(labels)) != len(labels):
            raise ValueError("stiffness levels must be distinct")
        return value

    @model_validator(mode="after")
    def _derivative_ok(self) -> Config:
        if self.kinematics == "exact" and self.stiffness_derivative == "exact":
            raise ValueError(
                "stiffness_derivative: 'exact' needs kinematics 'polynomial' (MuJoCo gives no "
                "second derivative); use 'central_difference'"
            )
        return self

    def multiples(self) -> list[float | None]:
        return [parse_stiffness_level(v) for v in self.stiffness_levels]

    def fingerprint(self) -> str:
        """Hash of everything that determines the chunk contents: the config (less the
        fields that only say how or where to run), the polynomial file, and the source of
        this module and of every toolkit module it imports."""
        extra = {}
        if self.polynomial_file:
            content = Path(self.polynomial_file).read_bytes()
            extra["polynomial_file"] = hashlib.sha256(content).hexdigest()
        exclude = {
            "name",
            "description",
            "executor",
            "resume",
            "chunk_dir",
            "reference_postures",
            "derivative_postures",
            "figure_sample",
        }
        return config_fingerprint(self, exclude, __name__, extra)


@dataclass
class Setup:
    """What every worker builds once: model, parameters, kinematics, grid, scales."""

    model: Any
    params: Any
    grid: PostureGrid
    indices: np.ndarray
    k_star: np.ndarray
    torque_scale: np.ndarray
    derivatives: Any = None  # PolynomialDerivatives
    kinematics: Any = None  # a KinematicsProvider for central differences


def build_setup(config: Config) -> Setup:
    """Load the model and everything the chunks need (deterministic from the config)."""
    from ocp.kinematics import ExactKinematics
    from ocp.model import load_model
    from ocp.parameters import k_star, load_muscle_parameters
    from problems.static_cme import max_static_torque

    model = load_model(config.model)
    if not config.gravity:
        model.mj_model.opt.gravity[:] = 0.0
    params = load_muscle_parameters(model)
    grid = PostureGrid.from_model(model, config.n_levels, config.level_fraction, config.levels)
    indices = grid.subset(None if config.full else config.n_postures, config.seed)
    c = model.controlled_index
    exact = ExactKinematics(model)
    scale = max_static_torque(params, exact.at(model.neutral_posture)[1], c)
    setup = Setup(model, params, grid, indices, k_star(model), scale)
    if config.kinematics == "polynomial":
        from ocp.polynomials.cache import cached_polynomial_set
        from problems.static_stiffness import PolynomialDerivatives

        if config.polynomial_file:
            from ocp.polynomials.sets import PolynomialSet

            pset = PolynomialSet.from_json(Path(config.polynomial_file).read_text())
        else:
            pset = cached_polynomial_set(model, config.polynomial_mode)
        setup.derivatives = PolynomialDerivatives(pset, c)
        setup.kinematics = pset
    else:
        setup.kinematics = exact
    return setup


def posture_rows(config: Config, setup: Setup, q: np.ndarray, timing: dict[str, float]):
    """Inverse dynamics and the static rows of a batch of postures (BatchRows; its
    ``moment_arms`` are those at the cDOFs, all the measures need)."""
    from problems.static_dataset import static_inverse_dynamics
    from problems.static_stiffness import central_difference_rows, exact_rows

    c = setup.model.controlled_index
    t0 = time.process_time()
    tau = static_inverse_dynamics(setup.model, q)[:, c]
    t1 = time.process_time()
    if config.stiffness_derivative == "exact":
        lengths, moments, dmom = setup.derivatives.evaluate_controlled(q)
        rows = exact_rows(setup.params, lengths, moments, dmom, tau, np.arange(len(c)))
    else:
        rows = central_difference_rows(
            setup.kinematics, setup.params, q, tau, c, setup.model.range_of_motion
        )
    t2 = time.process_time()
    timing["inverse_dynamics"] = timing.get("inverse_dynamics", 0.0) + t1 - t0
    timing["rows"] = timing.get("rows", 0.0) + t2 - t1
    return rows


def level_problem(config: Config, setup: Setup, rows, multiple: float | None):
    """C, d of one stiffness level for the batch (``solvers.batch_qp.stack_problems``)."""
    from problems.static_cme import CMEWeights
    from solvers.batch_qp import stack_problems

    w = CMEWeights(**config.weights.model_dump())
    if multiple is None:
        return stack_problems(
            rows.torque_matrix, rows.torque_target, setup.torque_scale, setup.params.f_max, w
        )
    return stack_problems(
        rows.torque_matrix,
        rows.torque_target,
        setup.torque_scale,
        setup.params.f_max,
        w,
        rows.stiffness_matrix,
        rows.stiffness_target(multiple * setup.k_star),
        setup.k_star,
    )


@dataclass
class StaticSweepTask:
    """One chunk = ``chunk_size`` consecutive entries of the (sorted) posture index list."""

    config: Config
    _setup: Setup | None = field(default=None, repr=False)

    def setup(self) -> None:
        if self._setup is None:
            self._setup = build_setup(self.config)

    def __getstate__(self) -> dict:  # the heavy state is rebuilt in each worker
        return {"config": self.config, "_setup": None}

    def n_chunks(self) -> int:
        self.setup()
        return len(chunk_bounds(len(self._setup.indices), self.config.chunk_size))

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        from problems.static_cme import CMEWeights
        from solvers.batch_qp import check_batch_solver, solve_static_levels

        self.setup()
        s, cfg = self._setup, self.config
        start, stop = chunk_bounds(len(s.indices), cfg.chunk_size)[chunk]
        index = s.indices[start:stop]
        multiples = cfg.multiples()
        n_lev = len(multiples)
        backend = check_batch_solver(cfg.solver)
        if backend == "native":  # warm starts along the grid's fixed neighbour chain
            postures, source = s.grid.warm_chain(index, s.indices)
        else:
            postures, source = index, np.full(len(index), -1)
        keep = np.searchsorted(postures, index)
        q_all = s.grid.postures(postures)
        timing: dict[str, float] = {}
        rows = posture_rows(cfg, s, q_all, timing)
        t0 = time.process_time()
        sol = solve_static_levels(
            rows.torque_matrix,
            rows.torque_target,
            s.torque_scale,
            s.params.f_max,
            multiples,
            CMEWeights(**cfg.weights.model_dump()),
            rows.stiffness_matrix,
            rows.passive_stiffness,
            s.k_star,
            problem_sources(source, multiples),
            backend,
        )
        t_qp = time.process_time() - t0
        rows, q = rows.take(keep), q_all[keep]
        shape = (len(postures), n_lev)
        pick = {
            name: getattr(sol, name).reshape(*shape, *getattr(sol, name).shape[1:])[keep]
            for name in ("x", "objective", "status", "success", "iterations")
        }
        c = s.model.controlled_index
        names = s.model.controlled_dofs
        t1 = time.process_time()
        x = pick["x"]  # (N, L, n)
        torque = np.einsum("nim,nlm->nli", rows.torque_matrix, x)
        err_pct = 100.0 * np.abs(torque - rows.torque_target[:, None]) / s.torque_scale
        k_meas = -(
            np.einsum("nim,nlm->nli", rows.stiffness_matrix, x) + rows.passive_stiffness[:, None]
        )
        omega = coactivation_levels(x, rows.moment_arms)
        cme_median = np.median(x, axis=2)
        tables = []
        for lev, multiple in enumerate(multiples):
            a = x[:, lev]
            table = {
                "posture": index,
                "stiffness": level_label(multiple),
                "multiple": np.nan if multiple is None else multiple,
                "status": pick["status"][:, lev],
                "success": pick["success"][:, lev],
                "objective": pick["objective"][:, lev],
                "iterations": pick["iterations"][:, lev],
                "torque_error_max_pct": err_pct[:, lev].max(axis=1),
                "cme_mean": a.mean(axis=1),
                "cme_max": a.max(axis=1),
                "cme_median": cme_median[:, lev],
            }
            for k, dof in enumerate(names):
                table[f"q_{dof}"] = q[:, c[k]]
            for k, dof in enumerate(names):
                table[f"torque_error_pct_{dof}"] = err_pct[:, lev, k]
                table[f"k_measured_{dof}"] = k_meas[:, lev, k]
                table[f"k_desired_{dof}"] = np.full(
                    len(index), np.nan if multiple is None else multiple * s.k_star[k]
                )
                table[f"coactivation_{dof}"] = omega[:, lev, k]
            for j, muscle in enumerate(s.model.muscle_names):
                table[f"u_{muscle}"] = a[:, j].astype(np.float32)
            tables.append(pd.DataFrame(table))
        out = pd.concat(tables, ignore_index=True)
        per_row = 1.0 / (len(index) * n_lev)
        out["seconds_qp"] = t_qp * per_row
        out["seconds_measures"] = (time.process_time() - t1) * per_row
        out["seconds_inverse_dynamics"] = timing["inverse_dynamics"] * per_row
        out["seconds_rows"] = timing["rows"] * per_row
        return out


def coactivation_levels(activation: np.ndarray, moment_arms: np.ndarray) -> np.ndarray:
    """Eq. 3-11 (``ocp.measures.coactivation``) for all levels at once: activation
    (N, L, n_muscles), moment_arms (N, n_muscles, n_c) at the cDOFs -> (N, L, n_c); the
    masks of agonists and antagonists are built once per posture. NaN where a side is empty.
    """
    from ocp.parameters import SPAN_THRESHOLD_M

    shortening = (moment_arms < -SPAN_THRESHOLD_M).astype(float)
    lengthening = (moment_arms > SPAN_THRESHOLD_M).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_neg = np.einsum("nlm,nmi->nli", activation, shortening) / shortening.sum(1)[:, None]
        mean_pos = np.einsum("nlm,nmi->nli", activation, lengthening) / lengthening.sum(1)[:, None]
    return np.minimum(mean_neg, mean_pos)


def problem_sources(posture_source: np.ndarray, multiples: list[float | None]) -> np.ndarray:
    """Warm-start sources of the posture-major problems (posture p at level l = p L + l).

    Levels in ``WARM_FROM_POSTURE`` start from the same level of the posture's grid
    neighbour when it is solved (its active set changes by ~0-4 muscles there), the others
    from the previous level of the same posture (~0-2 changes from 1 x K* up), the first
    level of a posture without a neighbour cold. Fixed by the grid, never by the chunking.
    """
    n_lev = len(multiples)
    ids = np.arange(len(posture_source) * n_lev).reshape(-1, n_lev)
    src = np.full(ids.shape, -1, dtype=np.int64)
    has_nb = np.asarray(posture_source) >= 0
    for lev, multiple in enumerate(multiples):
        if lev > 0:
            src[:, lev] = ids[:, lev - 1]
        if level_label(multiple) in WARM_FROM_POSTURE or lev == 0:
            src[has_nb, lev] = ids[posture_source[has_nb], lev]
    return src.ravel()


def default_chunk_dir(config: Config) -> Path:
    from ocp.native.cache import cache_root

    return cache_root("static_postures") / config.fingerprint()


def sweep(
    config: Config, ctx: RunContext | None = None
) -> tuple[pd.DataFrame, Any, StaticSweepTask]:
    """Run (or resume) the chunked sweep; return the concatenated table and the sweep log."""
    task = StaticSweepTask(config)
    n = task.n_chunks()
    folder = Path(config.chunk_dir) if config.chunk_dir else default_chunk_dir(config)
    store = ChunkStore(folder, config.fingerprint())
    executor = make_executor(config.executor)

    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(ctx.progress_bar("sweep chunks", n)) if ctx else None

        def progress(chunk: int, done: int, total: int) -> None:
            if bar is not None:
                bar.advance(done - bar.done)

        log = run_sweep(task, range(n), store, executor, resume=config.resume, on_chunk=progress)
        progress(-1, len(log.reused) + len(log.computed), n)  # reused chunks count as done
    if ctx is not None:
        ctx.record("sweep", log.as_dict())
        if log.recomputed:
            ctx.log(f"  recomputed chunks: {log.recomputed}")
    return read_sweep(store, range(n)), log, task


# ----------------------------------------------------------------------------- analysis


def _regress(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan"), float("nan"), float("nan")
    dx, dy = x - x.mean(), y - y.mean()  # the least-squares line in closed form
    sxx, sxy, syy = float(dx @ dx), float(dx @ dy), float(dy @ dy)
    slope = sxy / sxx
    return slope, float(y.mean() - slope * x.mean()), sxy / np.sqrt(sxx * syy)


def summarize(table: pd.DataFrame, dofs: list[str]) -> pd.DataFrame:
    """``static_summary``: one row per stiffness level."""
    rows = []
    for level, g in table.groupby("stiffness", sort=False):
        ok = g[g["success"]]
        err = ok["torque_error_max_pct"].to_numpy()
        u = ok[[c for c in ok.columns if c.startswith("u_")]].to_numpy()
        u_pct = np.percentile(u, [50, 95]) if u.size else None
        neg = (ok[[f"k_measured_{d}" for d in dofs]] < 0).to_numpy()
        rows.append(
            {
                "stiffness": level,
                "solutions": len(g),
                "failures": int((~g["success"]).sum()),
                "fallbacks": int((g["status"] == "optimal_fallback").sum()),
                "torque_error_p50_pct": float(np.percentile(err, 50)) if len(err) else np.nan,
                "torque_error_p99_pct": float(np.percentile(err, 99)) if len(err) else np.nan,
                "torque_error_max_pct": float(err.max()) if len(err) else np.nan,
                "unreachable_postures": int((err >= SEED["torque_error_pct"]).sum()),
                "cme_mean_pct": 100.0 * float(u.mean(dtype=np.float64)) if u.size else np.nan,
                "cme_median_pct": 100.0 * float(u_pct[0]) if u.size else np.nan,
                "cme_p95_pct": 100.0 * float(u_pct[1]) if u.size else np.nan,
                "cme_max_pct": 100.0 * float(u.max()) if u.size else np.nan,
                "posture_mean_cme_median_pct": 100.0 * float(ok["cme_mean"].median()),
                "negative_stiffness_fraction": float(neg.any(axis=1).mean()) if len(neg) else 0.0,
                "iterations_median": float(ok["iterations"].median()),
            }
        )
    return pd.DataFrame(rows)


def stiffness_regressions(table: pd.DataFrame, dofs: list[str], k_star: np.ndarray):
    """Fig. 3-6 and 3-7: measured vs desired stiffness, coactivation vs measured stiffness."""
    rows = []
    with_k = table[table["success"] & table["multiple"].notna()]
    for k, d in enumerate(dofs):
        slope, intercept, r = _regress(
            with_k[f"k_desired_{d}"].to_numpy(), with_k[f"k_measured_{d}"].to_numpy()
        )
        c_slope, c_int, c_r = _regress(
            with_k[f"k_measured_{d}"].to_numpy(), with_k[f"coactivation_{d}"].to_numpy()
        )
        rows.append(
            {
                "dof": d,
                "k_star_nm_per_rad": float(k_star[k]),
                "slope": slope,
                "intercept_nm_per_rad": intercept,
                "r": r,
                "coactivation_vs_stiffness_r": c_r,
                "coactivation_vs_stiffness_slope": c_slope,
            }
        )
    return pd.DataFrame(rows)


def coactivation_by_level(table: pd.DataFrame, dofs: list[str]) -> pd.DataFrame:
    rows = []
    for level, g in table[table["success"]].groupby("stiffness", sort=False):
        for d in dofs:
            v = g[f"coactivation_{d}"].to_numpy()
            rows.append(
                {
                    "stiffness": level,
                    "dof": d,
                    "coactivation_mean": float(np.nanmean(v)),
                    "coactivation_median": float(np.nanmedian(v)),
                }
            )
    return pd.DataFrame(rows)


# ------------------------------------------------------------------- reference and FD


FAST_PATH = "fast path: native, levels in one call"
BASELINE = "cvxpy+clarabel (default)"
REFERENCE = "cvxpy+clarabel (reference)"
CERTIFY_MAX = 40  # 40-digit certificates per run (about 0.3 s each)
TIMING_BATCH = 25  # problems per timed call of the stacked batch solvers


def reference_check(config: Config, setup: Setup, rng: np.random.Generator, backend: str):
    """Every solver on the same random postures and levels, against the CVXPY reference.

    - The postures are random aligned blocks of n_levels^2 grid postures (the last two
      cDOFs over all their levels), so that, as in the sweep, every posture but the first
      of a block has its grid neighbour solved before it.
    - The fast path runs as in the sweep (``solve_static_levels``: all levels of a block in
      one call, warm-started along the grid's neighbours and the levels), timed per block.
    - The stacked batch backends (native cold, DAQP + polish, BVLS) per level, timed per
      call of ``TIMING_BATCH`` problems.
    - CVXPY (DPP ``StaticCMEProblem``, re-solved per posture; the parameter update is not
      timed) with Clarabel and OSQP at their defaults, and the reference: Clarabel with the
      objective scaled by alpha^2 (all block weights x alpha; the minimizer is unchanged)
      and tight tolerances (``solvers.batch_qp.reference_settings``), because at the
      default scale the optimal objective is ~1e-13 ("any") to ~1e-5 and Clarabel's
      absolute gap tolerance would dominate it.

    Returns (per-problem table, per-call timing table in µs per QP).
    """
    from problems.static_cme import CMEWeights, StaticCMEProblem, StaticRows
    from solvers.batch_qp import reference_settings, solve_box_lsq_batch, solve_static_levels
    from solvers.qp import solve_qp

    grid = setup.grid
    block = min(grid.n_levels**2, grid.n_postures)
    n_blocks = min(-(-config.reference_postures // block), grid.n_postures // block)
    starts = block * np.sort(rng.choice(grid.n_postures // block, size=n_blocks, replace=False))
    idx = (starts[:, None] + np.arange(block)[None, :]).ravel()
    n = len(idx)
    q = grid.postures(idx)
    rows = posture_rows(config, setup, q, {})
    multiples = config.multiples()
    n_lev = len(multiples)
    weights = CMEWeights(**config.weights.model_dump())
    out, timing = [], []
    parts = []
    certified = 0
    for b in range(n_blocks):  # one call per block, warm-started inside it as in the sweep
        sel = np.arange(b * block, (b + 1) * block)
        part = rows.take(sel)
        t0 = time.perf_counter()
        parts.append(
            solve_static_levels(
                part.torque_matrix,
                part.torque_target,
                setup.torque_scale,
                setup.params.f_max,
                multiples,
                weights,
                part.stiffness_matrix,
                part.passive_stiffness,
                setup.k_star,
                problem_sources(grid.warm_chain(idx[sel], idx[sel])[1], multiples),
                backend,
            )
        )
        per = (time.perf_counter() - t0) / (block * n_lev)
        timing.append({"solver": FAST_PATH, "stiffness": "all", "us_per_qp": 1e6 * per})
    fast_x = np.concatenate([p.x for p in parts]).reshape(n, n_lev, -1)
    fast_obj = np.concatenate([p.objective for p in parts]).reshape(n, n_lev)
    fast_status = np.concatenate([p.status for p in parts]).reshape(n, n_lev)

    def record(label, level, k, status, x, obj, violation):
        act = lambda v: (v <= 1e-6).astype(int) + 2 * (v >= 1 - 1e-6)  # noqa: E731
        out.append(
            {
                "solver": label,
                "stiffness": level_label(multiples[level]),
                "posture": int(idx[k]),
                "status": str(status),
                "objective_fast": float(fast_obj[k, level]),
                "objective_solver": float(obj),
                "objective_rel_gap": float((obj - fast_obj[k, level]) / fast_obj[k, level]),
                "max_abs_activation_diff": float(np.abs(x - fast_x[k, level]).max()),
                "active_set_equal": bool(np.array_equal(act(x), act(fast_x[k, level]))),
                "max_bound_violation": violation,
            }
        )

    for lev, multiple in enumerate(multiples):
        matrix, target = level_problem(config, setup, rows, multiple)
        for k in range(n):
            record(FAST_PATH, lev, k, fast_status[k, lev], fast_x[k, lev], fast_obj[k, lev], 0.0)
        labels = {
            "native": "native, stacked C, cold",
            "daqp": "daqp+polish",
            "bvls": "scipy bvls (no polish)",
        }
        for solver, label in labels.items():
            try:
                results = []
                for s in range(0, n, TIMING_BATCH):
                    t0 = time.perf_counter()
                    results.append(
                        solve_box_lsq_batch(
                            matrix[s : s + TIMING_BATCH],
                            target[s : s + TIMING_BATCH],
                            solver=solver,
                            polish=solver != "bvls",
                        )
                    )
                    per = (time.perf_counter() - t0) / len(results[-1].x)
                    timing.append(
                        {
                            "solver": label,
                            "stiffness": level_label(multiple),
                            "us_per_qp": 1e6 * per,
                        }
                    )
            except ValueError:  # backend not available here
                continue
            for k, (status, x, obj) in enumerate(
                zip(
                    np.concatenate([r.status for r in results]),
                    np.concatenate([r.x for r in results]),
                    np.concatenate([r.objective for r in results]),
                    strict=True,
                )
            ):
                record(label, lev, k, status, x, obj, 0.0)
        alpha, tight = reference_settings(multiple is not None)
        ks = None if multiple is None else setup.k_star
        w = config.weights
        for label, solver, opts, scale in (
            (REFERENCE, "clarabel", tight, alpha),
            (BASELINE, "clarabel", {}, 1.0),
            ("cvxpy+osqp (default)", "osqp", {}, 1.0),
        ):
            prob = StaticCMEProblem(
                setup.params,
                setup.torque_scale,
                ks,
                CMEWeights(scale * w.torque, scale * w.metabolic, scale * w.stiffness),
            )
            for k in range(n):
                st = rows.stiffness_target(multiple * setup.k_star)[k] if ks is not None else None
                prob.set_rows(
                    StaticRows(
                        rows.torque_matrix[k],
                        rows.torque_target[k],
                        rows.passive_torque[k],
                        rows.stiffness_matrix[k] if ks is not None else None,
                        st,
                    )
                )
                t0 = time.perf_counter()
                res = solve_qp(prob, solver=solver, options=opts)
                per = time.perf_counter() - t0
                timing.append(
                    {"solver": label, "stiffness": level_label(multiple), "us_per_qp": 1e6 * per}
                )
                x = np.clip(np.nan_to_num(res.x), 0.0, 1.0)
                viol = (
                    float(np.max(np.maximum(0, np.maximum(-res.x, res.x - 1))))
                    if np.all(np.isfinite(res.x))
                    else np.nan
                )
                obj = float(np.sum((matrix[k] @ x - target[k]) ** 2))
                record(label, lev, k, res.status, x, obj, viol)
                if label == REFERENCE:
                    certified += _certify_disagreement(
                        out[-1], matrix[k], target[k], fast_x[k, lev], x, certified < CERTIFY_MAX
                    )
    table = pd.DataFrame(out)
    best = table.groupby(["stiffness", "posture"])["objective_solver"].transform("min")
    table["objective_gap_vs_best"] = (table["objective_solver"] - best) / best
    return table, pd.DataFrame(timing)


def meets_criteria(row: dict | pd.Series) -> bool:
    """The issue's check against the reference: objective to 1e-6 relative, the same active
    set (bounds at 1e-6) and activations to 1e-5."""
    return bool(
        abs(row["objective_rel_gap"]) <= 1e-6
        and row["active_set_equal"]
        and row["max_abs_activation_diff"] <= 1e-5
    )


def _certify_disagreement(row: dict, matrix, target, fast_x, ref_x, allowed: bool) -> bool:
    """Where the reference reports optimal but misses the criteria, decide who is right by
    a 40-digit solve on the fast path's active set (``solvers.kkt_certificate``); fills the
    row's certificate columns and returns whether a certificate was computed."""
    from solvers import kkt_certificate

    row["certified_fast_optimal"] = None
    row["certified_fast_x_error"] = np.nan
    row["certified_reference_x_error"] = np.nan
    if row["status"] != "optimal" or meets_criteria(row) or not allowed:
        return False
    if not kkt_certificate.available():
        return False
    cert = kkt_certificate.certify(matrix, target, fast_x)
    row["certified_fast_optimal"] = cert.optimal
    row["certified_fast_x_error"] = cert.x_error
    row["certified_reference_x_error"] = float(np.abs(ref_x - cert.exact).max())
    return True


def solver_comparison(ref: pd.DataFrame, timing: pd.DataFrame) -> pd.DataFrame:
    """One row per solver: µs per QP (median, IQR), QPs/s, worst objective gap against the
    best of all solvers on the same problem (over the problems it reports optimal),
    activation difference to the fast path, bound violation, problems not reported optimal,
    and speed-up against CVXPY + Clarabel (ratio of the medians)."""
    rows = []
    for solver, t in timing.groupby("solver", sort=False):
        r = ref[ref["solver"] == solver]
        ok = r[r["status"].isin(["optimal", "optimal_fallback"])]
        us = t["us_per_qp"].to_numpy()
        rows.append(
            {
                "solver": solver,
                "problems": len(r),
                "us_per_qp_median": float(np.median(us)),
                "us_per_qp_p25": float(np.percentile(us, 25)),
                "us_per_qp_p75": float(np.percentile(us, 75)),
                "qps_per_s": 1e6 / float(np.mean(us)),
                "max_objective_gap_vs_best": float(ok["objective_gap_vs_best"].max()),
                "max_activation_diff_vs_fast": float(r["max_abs_activation_diff"].max()),
                "max_bound_violation": float(r["max_bound_violation"].max()),
                "not_optimal": int((~r["status"].isin(["optimal", "optimal_fallback"])).sum()),
            }
        )
    table = pd.DataFrame(rows)
    base = table.loc[table["solver"] == BASELINE, "us_per_qp_median"]
    table["speedup_vs_cvxpy_clarabel"] = (
        float(base.iloc[0]) / table["us_per_qp_median"] if len(base) else np.nan
    )
    return table


def derivative_comparison(config: Config, setup: Setup, table: pd.DataFrame, rng) -> pd.DataFrame:
    """Exact vs central-difference stiffness rows on the same kinematics, per cDOF."""
    from problems.static_stiffness import central_difference_rows, exact_rows

    if setup.derivatives is None:
        return pd.DataFrame()
    n = min(config.derivative_postures, len(setup.indices))
    idx = np.sort(rng.choice(setup.indices, size=n, replace=False))
    q = setup.grid.postures(idx)
    c = setup.model.controlled_index
    tau = np.zeros((n, len(c)))
    lengths, moments, dmom = setup.derivatives.evaluate(q)
    ex = exact_rows(setup.params, lengths, moments, dmom, tau, c)
    fd = central_difference_rows(
        setup.kinematics, setup.params, q, tau, c, setup.model.range_of_motion
    )
    sol = table[(table["stiffness"] == "1") & table["posture"].isin(idx)].set_index("posture")
    u_cols = [f"u_{m}" for m in setup.model.muscle_names]
    a = sol.loc[idx, u_cols].to_numpy(dtype=float) if len(sol) == n else None
    rows = []
    for k, d in enumerate(setup.model.controlled_dofs):
        diff = np.abs(ex.stiffness_matrix[:, k] - fd.stiffness_matrix[:, k])
        ref = np.abs(ex.stiffness_matrix[:, k]).max(axis=1)
        pdiff = np.abs(ex.passive_stiffness[:, k] - fd.passive_stiffness[:, k])
        row = {
            "dof": d,
            "postures": n,
            "row_rel_diff_median": float(np.median(diff.max(axis=1) / ref)),
            "row_rel_diff_max": float((diff.max(axis=1) / ref).max()),
            "passive_diff_median_nm_per_rad": float(np.median(pdiff)),
            "passive_diff_max_nm_per_rad": float(pdiff.max()),
        }
        if a is not None:
            ke, kf = ex.measured_stiffness(a)[:, k], fd.measured_stiffness(a)[:, k]
            rel = np.abs(ke - kf) / setup.k_star[k]
            row["k_measured_diff_median_pct_kstar"] = 100.0 * float(np.median(rel))
            row["k_measured_diff_max_pct_kstar"] = 100.0 * float(rel.max())
        rows.append(row)
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- meta


def supinating_group(model) -> list[str]:
    """MyoHand has no supinator: every muscle whose moment arm on ``pro_sup_r`` at the
    neutral posture opposes PT/PQ (> 1e-4 m) stands in for it in Fig. 3-5."""
    from ocp.kinematics import ExactKinematics

    j_ps = model.dof_names.index(SUPINATION_DOF)
    _, m0 = ExactKinematics(model).at(model.neutral_posture)
    return [n for n, v in zip(model.muscle_names, m0[:, j_ps], strict=True) if v > 1e-4]


def cme_regression(table: pd.DataFrame) -> tuple[float, float, float]:
    """Fig. 3-4: posture mean CME (%) against the stiffness multiple (slope, intercept, r),
    over the successful solutions with stiffness rows."""
    with_k = table[table["success"] & table["multiple"].notna()]
    return _regress(with_k["multiple"].to_numpy(), 100 * with_k["cme_mean"].to_numpy())


def static_meta(setup: Setup, table: pd.DataFrame) -> pd.DataFrame:
    """``static_meta``: the one-row facts the report needs beside the tables: the full
    grid's size, the supinating group of Fig. 3-5 and the CME regression of Fig. 3-4."""
    slope, intercept, r = cme_regression(table)
    return pd.DataFrame(
        [
            {
                "grid_postures": setup.grid.n_postures,
                "supinating_group": ",".join(supinating_group(setup.model)),
                "cme_slope_pct_per_kstar": slope,
                "cme_intercept_pct": intercept,
                "cme_r": r,
            }
        ]
    )


def timing_table(
    config: Config, n_post: int, n_qp: int, cpu: dict[str, float], log, sweep_s: float, grid_n: int
) -> pd.DataFrame:
    """``timing``: sweep counts, wall time, throughput and CPU seconds per stage; the
    ``note`` column names the recomputed chunks and why (wall times and run history live
    here only, so every other table is reproducible)."""
    throughput = n_post / sweep_s if log.computed else float("nan")
    projected = grid_n / throughput if log.computed else float("nan")
    rows = [
        {"quantity": "postures", "value": n_post},
        {"quantity": "qps", "value": n_qp},
        {"quantity": "chunks_computed", "value": len(log.computed)},
        {"quantity": "chunks_reused", "value": len(log.reused)},
        {"quantity": "chunks_recomputed_corrupt", "value": len(log.recomputed)},
        {"quantity": "workers", "value": config.executor.workers},
        {"quantity": "sweep_wall_s", "value": sweep_s},
        {"quantity": "postures_per_s", "value": throughput},
        {"quantity": "qps_per_s", "value": n_qp / sweep_s},
        {"quantity": "projected_full_sweep_s", "value": projected},
        *({"quantity": f"cpu_s_{k}", "value": v} for k, v in cpu.items()),
    ]
    out = pd.DataFrame(rows).assign(note="")
    if log.recomputed:
        out.loc[out["quantity"] == "chunks_recomputed_corrupt", "note"] = str(log.recomputed)
    return out


# ----------------------------------------------------------------------------- run


def run(config: Config, ctx: RunContext) -> None:
    from solvers.batch_qp import check_batch_solver

    backend = check_batch_solver(config.solver)
    with ctx.stage("setup"):
        setup = build_setup(config)
    n_post = len(setup.indices)
    ctx.log(f"{n_post} postures x {len(config.stiffness_levels)} levels, backend {backend}")
    with ctx.stage("sweep"):
        t0 = time.perf_counter()
        table, log, _ = sweep(config, ctx)
        sweep_s = time.perf_counter() - t0
    dofs = setup.model.controlled_dofs
    seconds = [c for c in table.columns if c.startswith("seconds_")]
    cpu = {c.removeprefix("seconds_"): float(table[c].sum()) for c in seconds}
    with ctx.stage("write"):  # wall times go to the `timing` table, so this one is reproducible
        table = table.drop(columns=seconds)
        ctx.write_table("static_cmes", table, csv=False)
    tables = {"static_cmes": table}
    with ctx.stage("analysis"):
        unreachable = table[table["success"] & (table["torque_error_max_pct"] >= 0.15)]
        tables |= _write(
            ctx,
            {
                "static_summary": summarize(table, dofs),
                "stiffness_regression": stiffness_regressions(table, dofs, setup.k_star),
                "coactivation": coactivation_by_level(table, dofs),
                "unreachable": unreachable[
                    ["posture", "stiffness", "torque_error_max_pct"] + [f"q_{d}" for d in dofs]
                ],
                "static_meta": static_meta(setup, table),
            },
        )
    rng = np.random.default_rng(config.seed + 1)
    with ctx.stage("reference"):
        if config.reference_postures:
            ref, timing = reference_check(config, setup, rng, backend)
            if len(ref):
                tables |= _write(
                    ctx,
                    {
                        "reference_check": ref,
                        "solver_timing": timing,
                        "solver_comparison": solver_comparison(ref, timing),
                    },
                )
    with ctx.stage("derivative"):
        deriv = derivative_comparison(config, setup, table, rng)
        if len(deriv):
            tables |= _write(ctx, {"stiffness_derivative": deriv})
    tables |= _write(
        ctx,
        {
            "timing": timing_table(
                config, n_post, len(table), cpu, log, sweep_s, setup.grid.n_postures
            )
        },
    )
    with ctx.stage("figures"):
        report(config, tables, ctx)


def _write(ctx: RunContext, tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """Write each table (in this order) and return them for ``report``."""
    for name, df in tables.items():
        ctx.write_table(name, df)
    return tables


# ----------------------------------------------------------------------------- report


def report(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Figures and report text from the tables only (``experiments report DIR``)."""
    if "solver_comparison" in tables:
        _solver_figure(config, tables, ctx)
    _torque_error_figure(config, tables, ctx)
    _cme_figure(config, tables, ctx)
    _pronation_figure(config, tables, ctx)
    _stiffness_figures(config, tables, ctx)
    sections = (
        _setup_text,
        _throughput_text,
        _seed_text,
        _tables_text,
        _reference_text,
        _derivative_text,
    )
    ctx.report("\n".join(line for section in sections for line in section(config, tables)))
    ctx.summary(_summary_line(tables))


def _timing(tables: Tables) -> dict[str, float]:
    t = tables["timing"]
    return dict(zip(t["quantity"], t["value"], strict=True))


def _meta(tables: Tables) -> pd.Series:
    return tables["static_meta"].iloc[0]


def _supinators(tables: Tables) -> list[str]:
    return [m for m in str(_meta(tables)["supinating_group"]).split(",") if m]


def _solved(tables: Tables) -> pd.DataFrame:
    """The successful solutions of ``static_cmes``."""
    table = tables["static_cmes"]
    return table[table["success"]]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _solver_figure(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Bar chart: median µs per QP (log scale) with the IQR, labelled with the speed-up."""
    plt = _pyplot()
    c = tables["solver_comparison"].sort_values("us_per_qp_median")
    fig, ax = plt.subplots(figsize=(9, 0.5 * len(c) + 1.5))
    y = np.arange(len(c))
    med = c["us_per_qp_median"].to_numpy()
    err = [med - c["us_per_qp_p25"].to_numpy(), c["us_per_qp_p75"].to_numpy() - med]
    colors = ["tab:green" if s == FAST_PATH else "tab:gray" for s in c["solver"]]
    colors = [
        "tab:red" if s == BASELINE else col for s, col in zip(c["solver"], colors, strict=True)
    ]
    ax.barh(y, med, xerr=err, color=colors, capsize=3)
    ax.set_yticks(y, c["solver"])
    ax.set_xscale("log")
    right = c["us_per_qp_p75"].to_numpy()
    for k, (m, sp) in enumerate(zip(med, c["speedup_vs_cvxpy_clarabel"], strict=True)):
        ax.text(right[k] * 1.4, k, f"{m:.3g} µs ({sp:.3g}x)", va="center", fontsize=8)
    ax.set_xlim(med.min() / 2, right.max() * 40)
    ax.set_xlabel("µs per QP (median, IQR whiskers; log scale)")
    ax.set_title("Static CME solvers, same problems: µs per QP (x speed-up vs CVXPY + Clarabel)")
    fig.tight_layout()
    ctx.add_figure("solver_comparison", fig)


def _torque_error_figure(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-3: histogram of the worst-cDOF torque error per level."""
    plt = _pyplot()
    ok = _solved(tables)
    fig, ax = plt.subplots(figsize=(7, 4))
    for level in tables["static_summary"]["stiffness"]:
        e = ok.loc[ok["stiffness"] == level, "torque_error_max_pct"].to_numpy()
        ax.hist(np.log10(np.maximum(e, 1e-12)), bins=60, histtype="step", label=f"{level}")
    ax.axvline(np.log10(SEED["torque_error_pct"]), color="k", ls="--", label="seed bound 0.15%")
    ax.set_xlabel("log10 torque error (% of max static torque, worst cDOF)")
    ax.set_ylabel("postures")
    ax.set_title("Fig. 3-3: torque error")
    ax.legend(fontsize=7, title="x K*")
    fig.tight_layout()
    ctx.add_figure("fig3_3_torque_error", fig)


def _cme_figure(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-4: posture mean CMEs per level with the regression on the multiple."""
    plt = _pyplot()
    ok = _solved(tables)
    levels = list(tables["static_summary"]["stiffness"])
    meta = _meta(tables)
    slope, intercept, r = (
        meta[k] for k in ("cme_slope_pct_per_kstar", "cme_intercept_pct", "cme_r")
    )
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [100 * ok.loc[ok["stiffness"] == lv, "cme_mean"].to_numpy() for lv in levels]
    ax.boxplot(data, tick_labels=levels, showfliers=False)
    pos = {lv: i + 1 for i, lv in enumerate(levels)}
    k_levels = [lv for lv in levels if lv != "any"]
    xs = np.array([float(lv) for lv in k_levels])
    ax.plot(
        [pos[lv] for lv in k_levels],
        intercept + slope * xs,
        "r-",
        label=f"regression: {slope:.2f}%/K*, r = {r:.2f}",
    )
    ax.set_xlabel("stiffness level (x K*)")
    ax.set_ylabel("mean CME per posture (%)")
    ax.set_title("Fig. 3-4: CME level vs K* (seed: < 50% unloaded, median ~20% at 2K*)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    ctx.add_figure("fig3_4_cme_vs_kstar", fig)


def _pronation_figure(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-5: pronator vs supinating-group CMEs over pro_sup_r; coactivation vs K*."""
    plt = _pyplot()
    ok = _solved(tables)
    coact = tables["coactivation"]
    supinators = _supinators(tables)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    qcol = f"q_{SUPINATION_DOF}"
    for level in tables["static_summary"]["stiffness"]:
        g = ok[ok["stiffness"] == level].groupby(qcol)
        pro = g[[f"u_{m}" for m in PRONATORS]].mean().mean(axis=1) * 100
        sup = g[[f"u_{m}" for m in supinators]].mean().mean(axis=1) * 100
        (line,) = axes[0].plot(pro.index, pro.values, "-o", label=f"pronators {level}")
        axes[0].plot(
            sup.index, sup.values, "--s", color=line.get_color(), label=f"supinating group {level}"
        )
    axes[0].set_xlabel(f"{SUPINATION_DOF} (rad; pronators pull toward +)")
    axes[0].set_ylabel("mean CME (%)")
    axes[0].set_title("pronator (PT, PQ) vs supinating-group CMEs")
    axes[0].legend(fontsize=6, ncol=2)
    for d in tables["stiffness_regression"]["dof"]:
        sub = coact[coact["dof"] == d]
        axes[1].plot(sub["stiffness"], sub["coactivation_mean"], "-o", label=d)
    axes[1].set_xlabel("stiffness level (x K*)")
    axes[1].set_ylabel("mean coactivation (eq. 3-11)")
    axes[1].set_title("coactivation vs K*")
    axes[1].legend(fontsize=6)
    fig.suptitle("Fig. 3-5")
    fig.tight_layout()
    ctx.add_figure("fig3_5_pronation_coactivation", fig)


def _stiffness_figures(config: Config, tables: Tables, ctx: RunContext) -> None:
    """Fig. 3-6 and 3-7 on a sample of ``figure_sample`` solutions with stiffness rows,
    drawn with the config seed (a rebuilt figure is identical)."""
    plt = _pyplot()
    ok = _solved(tables)
    with_k = ok[ok["multiple"].notna()]
    regress = tables["stiffness_regression"]
    dofs = list(regress["dof"])
    rng = np.random.default_rng(config.seed)
    sample = with_k.iloc[rng.permutation(len(with_k))[: config.figure_sample]]
    fig, axes = plt.subplots(2, 4, figsize=(13, 6))
    for ax, d, (_, reg) in zip(axes.ravel(), dofs, regress.iterrows(), strict=True):
        ax.scatter(sample[f"k_desired_{d}"], sample[f"k_measured_{d}"], s=2, alpha=0.3)
        kd = np.array([0, sample[f"k_desired_{d}"].max()])
        ax.plot(kd, kd, "k:", lw=1)
        ax.plot(kd, reg["intercept_nm_per_rad"] + reg["slope"] * kd, "r-")
        ax.set_title(
            f"{d}\nslope {reg['slope']:.2f}, b {reg['intercept_nm_per_rad']:.3f}, r {reg['r']:.2f}",
            fontsize=8,
        )
        ax.set_xlabel("desired K (N m/rad)", fontsize=7)
        ax.set_ylabel("measured K", fontsize=7)
    fig.suptitle("Fig. 3-6: measured vs desired stiffness (seed: wrist and thumb steeper)")
    fig.tight_layout()
    ctx.add_figure("fig3_6_stiffness", fig)

    fig, axes = plt.subplots(2, 4, figsize=(13, 6))
    for ax, d, (_, reg) in zip(axes.ravel(), dofs, regress.iterrows(), strict=True):
        ax.scatter(sample[f"k_measured_{d}"], sample[f"coactivation_{d}"], s=2, alpha=0.3)
        ax.set_title(f"{d}\nr = {reg['coactivation_vs_stiffness_r']:.2f}", fontsize=8)
        ax.set_xlabel("measured K (N m/rad)", fontsize=7)
        ax.set_ylabel("coactivation", fontsize=7)
    fig.suptitle("Fig. 3-7: coactivation vs stiffness (seed: mean r ~ 0.60)")
    fig.tight_layout()
    ctx.add_figure("fig3_7_coactivation_stiffness", fig)


def _first(df: pd.DataFrame, column: str) -> float:
    return float(df[column].iloc[0]) if len(df) else float("nan")


def _md(df: pd.DataFrame, fmt: str = ".4g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = [format(v, fmt) if isinstance(v, (float, np.floating)) else str(v) for v in r]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _setup_text(config: Config, tables: Tables) -> list[str]:
    t = _timing(tables)
    recomputed = tables["timing"].set_index("quantity").loc["chunks_recomputed_corrupt", "note"]
    return [
        "## Setup",
        "",
        f"- {t['postures']:.0f} postures ("
        + ("all" if config.full else f"seeded random subset, seed {config.seed}")
        + f" of {_meta(tables)['grid_postures']} = {config.n_levels}^8; levels evenly over "
        f"{100 * config.level_fraction:.0f}% of each cDOF's ROM, other DOFs at neutral), "
        f"{len(config.stiffness_levels)} stiffness levels, {t['qps']:.0f} QPs.",
        f"- Kinematics `{config.kinematics}`"
        + (f" ({config.polynomial_mode} polynomials)" if config.kinematics == "polynomial" else "")
        + f", stiffness derivative `{config.stiffness_derivative}`, gravity "
        + (
            "on: (0, 0, -9.81) m/s^2 in the world frame, forearm fixed in MyoHand's compiled "
            "orientation"
            if config.gravity
            else "off (unloaded)"
        )
        + ", inverse dynamics (= `mj_inverse` at rest) once per posture.",
        f"- Executor `{config.executor.kind}`, {config.executor.workers} workers, "
        f"chunks of {config.chunk_size} postures: {t['chunks_computed']:.0f} computed, "
        f"{t['chunks_reused']:.0f} reused, {t['chunks_recomputed_corrupt']:.0f} recomputed "
        "(corrupt or stale)" + (f": {recomputed}" if recomputed else "") + ".",
        "",
    ]


def _throughput_text(config: Config, tables: Tables) -> list[str]:
    t = _timing(tables)
    grid_n = _meta(tables)["grid_postures"]
    return [
        "## Throughput",
        "",
        f"Sweep wall time {t['sweep_wall_s']:.1f} s: {t['postures_per_s']:.0f} postures/s, "
        f"{t['qps_per_s']:.0f} QPs/s. Projected full sweep ({grid_n} x "
        f"{len(config.stiffness_levels)}): {t['projected_full_sweep_s']:.0f} s "
        f"({t['projected_full_sweep_s'] / 60:.1f} min) on {config.executor.workers} workers. "
        "CPU seconds by stage (summed over workers): "
        + ", ".join(
            f"{k.removeprefix('cpu_s_')} {v:.1f}" for k, v in t.items() if k.startswith("cpu_s_")
        )
        + ".",
        "",
    ]


def _seed_text(config: Config, tables: Tables) -> list[str]:
    summary, regress, meta = tables["static_summary"], tables["stiffness_regression"], _meta(tables)
    any_row = summary[summary["stiffness"] == "any"]
    two = summary[summary["stiffness"] == "2"]
    wrist = regress[regress["dof"].isin(["flexion_r", "pro_sup_r"])]["slope"].mean()
    thumb = regress[regress["dof"].str.startswith("cmc")]["slope"].mean()
    fingers = regress[regress["dof"].str.startswith("mcp")]["slope"].mean()
    r_mean = float(regress["coactivation_vs_stiffness_r"].mean())
    p99 = float(summary["torque_error_p99_pct"].max())
    lines = [
        "## Seed vs ours",
        "",
        "| finding | seed | ours |",
        "|---|---|---|",
        f"| torque error (Fig. 3-3) | < 0.15% | p99 over levels <= {p99:.3g}% (worst level), "
        f"{int(summary['unreachable_postures'].sum())} solutions >= 0.15% (table "
        "`unreachable`) |",
        f"| CMEs, no stiffness rows | < 50% unloaded | max {_first(any_row, 'cme_max_pct'):.1f}%, "
        f"p95 {float(any_row['cme_p95_pct'].iloc[0]):.1f}% (gravity "
        f"{'on' if config.gravity else 'off'}) |"
        if len(any_row)
        else "| CMEs | < 50% | n/a |",
        f"| CMEs at 2K* (Fig. 3-4) | median ~20% | median {_first(two, 'cme_median_pct'):.1f}%, "
        f"median of posture means {float(two['posture_mean_cme_median_pct'].iloc[0]):.1f}% |"
        if len(two)
        else "| CMEs at 2K* | ~20% | n/a |",
        f"| CME vs K* regression | rises with K* | slope {meta['cme_slope_pct_per_kstar']:.2f} "
        f"%/K*, r = {meta['cme_r']:.2f} |",
        f"| measured vs desired slope (Fig. 3-6) | wrist, thumb steeper than fingers | wrist "
        f"{wrist:.2f}, thumb {thumb:.2f}, fingers {fingers:.2f} |",
        f"| coactivation vs stiffness (Fig. 3-7) | mean r ~ 0.60 | mean r = {r_mean:.2f} |",
        f"| negative stiffness ('any') | reported | "
        f"{100 * float(any_row['negative_stiffness_fraction'].iloc[0]):.1f}% of postures |"
        if len(any_row)
        else "",
        "",
        "MyoHand has no supinator (SUP and the biceps are in myoarm only). Fig. 3-5 uses "
        "instead the *supinating group*: every muscle whose torque on `pro_sup_r` opposes "
        f"PT/PQ at the neutral posture ({', '.join(_supinators(tables))}). The pronators "
        "pull `pro_sup_r` toward +.",
        "",
    ]
    return lines


def _tables_text(config: Config, tables: Tables) -> list[str]:
    return [
        "## static_summary",
        "",
        _md(tables["static_summary"]),
        "",
        "## Stiffness regressions (Fig. 3-6, 3-7)",
        "",
        _md(tables["stiffness_regression"]),
        "",
    ]


def _reference_text(config: Config, tables: Tables) -> list[str]:
    if "reference_check" not in tables:
        return []
    ref, comparison = tables["reference_check"], tables["solver_comparison"]
    agg = (
        ref.groupby(["solver", "stiffness"], sort=False)
        .agg(
            problems=("posture", "size"),
            optimal=("status", lambda s: int(s.isin(["optimal"]).sum())),
            max_rel_gap=("objective_rel_gap", "max"),
            min_rel_gap=("objective_rel_gap", "min"),
            max_activation_diff=("max_abs_activation_diff", "max"),
            active_set_equal=("active_set_equal", "mean"),
        )
        .reset_index()
    )
    okref = ref[(ref["solver"] == REFERENCE) & (ref["status"] == "optimal")]
    passed = okref.apply(meets_criteria, axis=1) if len(okref) else pd.Series(dtype=bool)
    cert = okref[okref["certified_fast_optimal"].notna()]
    cert_line = (
        f" For {len(cert)} of the {int((~passed).sum())} others a 40-digit solve on the "
        "fast path's active set (`solvers/kkt_certificate.py`) finds that active set "
        f"optimal in {int(cert['certified_fast_optimal'].astype(bool).sum())} and the "
        f"fast path's activations exact to {cert['certified_fast_x_error'].max():.1e}, "
        f"while the reference is off by up to {cert['certified_reference_x_error'].max():.1e}"
        " (cond(H) ~ 1e11 limits what an interior-point method resolves in double)."
        if len(cert)
        else ""
    )
    fast = comparison[comparison["solver"] == FAST_PATH]
    speedup = float(fast["speedup_vs_cvxpy_clarabel"].iloc[0]) if len(fast) else np.nan
    return [
        "## Fast path vs the CVXPY reference",
        "",
        f"{len(ref['posture'].unique())} postures (random blocks of the grid) x "
        f"{len(config.stiffness_levels)} levels. Gap = (objective of the solver - "
        "objective of the fast path)/fast; a negative gap would mean the fast path "
        "missed the optimum. Where the reference "
        f"reports `optimal`, {int(passed.sum())}/{len(okref)} problems meet all three "
        "criteria (objective 1e-6 relative, same active set at 1e-6, activations 1e-5)."
        + cert_line,
        "",
        _md(agg),
        "",
        "## Solver comparison (same problems, one run)",
        "",
        "µs per QP over timed calls (fast path: one call per block of grid postures, all "
        f"levels, as in the sweep; stacked batch solvers: calls of {TIMING_BATCH} "
        "problems, cold; CVXPY: one QP per call, parameter update not timed). The fast "
        "path's time includes weighting its rows. Gap vs best: against the lowest "
        "objective any solver reached on the problem, over the problems the solver "
        f"reports optimal. Fast path: **{speedup:.0f}x** CVXPY + Clarabel (target >= "
        "100x). See figure `solver_comparison`.",
        "",
        _md(comparison),
        "",
    ]


def _derivative_text(config: Config, tables: Tables) -> list[str]:
    if "stiffness_derivative" not in tables:
        return []
    return [
        "## Exact vs central-difference stiffness rows",
        "",
        "Same polynomial kinematics; rows dA_i/dq_i (relative to the row's largest "
        "entry) and dtau_pass/dq; measured stiffness of the 1 x K* solutions with each "
        "row set (% of K*).",
        "",
        _md(tables["stiffness_derivative"]),
        "",
    ]


def _summary_line(tables: Tables) -> str:
    t, summary = _timing(tables), tables["static_summary"]
    return (
        f"static_postures: {t['postures']:.0f} postures, {t['qps']:.0f} QPs in "
        f"{t['sweep_wall_s']:.1f} s ({t['postures_per_s']:.0f} postures/s); torque error p99 "
        f"<= {float(summary['torque_error_p99_pct'].max()):.3g}%; failures "
        f"{int(summary['failures'].sum())}"
    )

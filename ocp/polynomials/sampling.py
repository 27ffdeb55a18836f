"""Fitting and test datasets of exact muscle kinematics (docs/spec.md, section 1.6).

Per muscle: the DOFs it spans (``ocp.spans.spanned_dofs``, the rule the muscle table uses
too: |dL/dq| > 1e-4 m somewhere in the sampled range), a uniform
grid over them (9 points per DOF by default) with test data at the midpoints between grid
points, every other DOF at its neutral value. Muscles that span many DOFs get a coarser
grid or space-filling samples (Sobol or LHS, ``scipy.stats.qmc``), and a DOF subset can be
held at neutral. Muscles spanning the same DOFs share one batch of postures. Datasets are
cached on disk as ``.npz`` keyed by ``ocp.native.cache.cache_key`` (the model's
``cache_key``: its content and the versions that built it, not its name; configuration,
code), written atomically; a corrupt cache file is regenerated with a
warning. ``smooth_branches`` marks the postures that sit across a jump of the exact path (a
wrap-side switch), so that the experiments can report errors with and without them.
"""

from __future__ import annotations

import os
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy.stats import qmc

from ocp.errors import InputError
from ocp.native.cache import cache_key, cache_root
from ocp.polynomials.terms import design_matrix, monomials
from ocp.spans import spanned_dofs  # the one rule (the muscle table uses it too)

Design = Literal["auto", "grid", "sobol", "lhs"]


@dataclass(frozen=True)
class SamplingConfig:
    """How postures are sampled per muscle.

    Attributes:
        grid_points: points per DOF of the uniform grid (the seed: 9).
        min_grid_points: the coarsest grid ``auto`` falls back to before random samples.
        max_grid_size: ``auto`` coarsens the grid (down to ``min_grid_points``) until it has
            at most this many postures, then switches to ``random_design``.
        design: "auto", "grid", "sobol" or "lhs".
        random_design: "sobol" or "lhs", used by ``auto`` for many-DOF muscles.
        n_samples, n_test_samples: fitting and test postures of a random design.
        seed: seed of the random designs.
        span_threshold: |dL/dq| (m) above which a muscle spans a DOF.
        hold_dofs: DOFs never sampled (held at neutral) for any muscle.
        outlier_z: robust z-score above which a residual is an outlier ...
        outlier_abs: ... if it also exceeds this, in normalised units.
    """

    grid_points: int = 9
    min_grid_points: int = 5
    max_grid_size: int = 20_000
    design: Design = "auto"
    random_design: Literal["sobol", "lhs"] = "sobol"
    n_samples: int = 4096
    n_test_samples: int = 2048
    seed: int = 0
    span_threshold: float = 1e-4
    hold_dofs: tuple[str, ...] = ()
    outlier_z: float = 8.0
    outlier_abs: float = 0.01

    def __post_init__(self) -> None:
        if self.design not in ("auto", "grid", "sobol", "lhs"):
            raise InputError(
                f"design: unknown design {self.design!r}; allowed: auto, grid, sobol, lhs"
            )
        if self.random_design not in ("sobol", "lhs"):
            raise InputError(f"random_design: {self.random_design!r}; allowed: sobol, lhs")
        if self.grid_points < 2 or self.min_grid_points < 2:
            raise InputError("grid_points: need at least 2 points per DOF")
        if self.n_samples < 2 or self.n_test_samples < 1:
            raise InputError("n_samples: need at least 2 fitting and 1 test posture")


@dataclass
class MuscleDataset:
    """Exact kinematics of one muscle over the DOFs it spans.

    Attributes:
        muscle: muscle name.
        dof_names, dof_index: the spanned (sampled) DOFs and their model indices.
        q_min, q_max: (d,) their ranges.
        design: "grid", "sobol" or "lhs"; grid_points for a grid.
        q_fit, length_fit, moment_arms_fit: (N, d), (N,), (N, d) fitting data.
        q_test, length_test, moment_arms_test: the test data.
        outliers_fit, outliers_test: postures removed as outliers.
        path_jumps: grid steps where the exact length jumps (``path_jumps``; -1: not a grid).
        main_branch_fit, main_branch_test: masks of the postures on the main smooth branch
            (``smooth_branches``); the others sit across a jump of the exact path.
        sample_seconds: seconds spent in exact kinematics for this muscle's group.
    """

    muscle: str
    dof_names: list[str]
    dof_index: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    design: str
    grid_points: int
    q_fit: np.ndarray
    length_fit: np.ndarray
    moment_arms_fit: np.ndarray
    q_test: np.ndarray
    length_test: np.ndarray
    moment_arms_test: np.ndarray
    outliers_fit: int = 0
    outliers_test: int = 0
    path_jumps: int = -1
    sample_seconds: float = 0.0
    from_cache: bool = False
    main_branch_fit: np.ndarray | None = None
    main_branch_test: np.ndarray | None = None

    def main_branch(self) -> MuscleDataset:
        """This dataset restricted to the postures on the main smooth branch."""
        if self.main_branch_fit is None or self.main_branch_test is None:
            return self
        f, t = self.main_branch_fit, self.main_branch_test
        return replace(
            self,
            q_fit=self.q_fit[f],
            length_fit=self.length_fit[f],
            moment_arms_fit=self.moment_arms_fit[f],
            q_test=self.q_test[t],
            length_test=self.length_test[t],
            moment_arms_test=self.moment_arms_test[t],
            main_branch_fit=np.ones(int(f.sum()), dtype=bool),
            main_branch_test=np.ones(int(t.sum()), dtype=bool),
        )

    @property
    def off_branch_fit(self) -> int:
        """Fitting postures off the main smooth branch."""
        return 0 if self.main_branch_fit is None else int(np.sum(~self.main_branch_fit))

    @property
    def off_branch_test(self) -> int:
        """Test postures off the main smooth branch."""
        return 0 if self.main_branch_test is None else int(np.sum(~self.main_branch_test))

    @property
    def d(self) -> int:
        return len(self.dof_names)


def grid_postures(q_min: np.ndarray, q_max: np.ndarray, points: int) -> tuple[np.ndarray, ...]:
    """Uniform grid (points^d, d) and its midpoints ((points-1)^d, d)."""
    axes = [np.linspace(a, b, points) for a, b in zip(q_min, q_max, strict=True)]
    mids = [0.5 * (ax[1:] + ax[:-1]) for ax in axes]
    fit = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(axes))
    test = np.stack(np.meshgrid(*mids, indexing="ij"), -1).reshape(-1, len(axes))
    return fit, test


def random_postures(
    q_min: np.ndarray, q_max: np.ndarray, n: int, design: str, seed: int
) -> np.ndarray:
    """Sobol (scrambled, base-2 block) or LHS postures (n, d) inside [q_min, q_max]."""
    d = len(q_min)
    if design == "sobol":
        m = int(np.ceil(np.log2(max(n, 2))))
        u = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]
    else:
        u = qmc.LatinHypercube(d, seed=seed).random(n)
    return qmc.scale(u, q_min, q_max)


def choose_design(d: int, cfg: SamplingConfig) -> tuple[str, int]:
    """(design, grid points) for a muscle spanning d sampled DOFs."""
    if cfg.design in ("sobol", "lhs"):
        return cfg.design, 0
    if cfg.design == "grid":
        return "grid", cfg.grid_points
    for p in range(cfg.grid_points, min(cfg.min_grid_points, cfg.grid_points) - 1, -1):
        if p**d <= cfg.max_grid_size:
            return "grid", p
    return cfg.random_design, 0


def detect_outliers(
    q: np.ndarray,
    length: np.ndarray,
    moment_arms: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    z: float = 8.0,
    absolute: float = 0.01,
    power: int = 3,
) -> np.ndarray:
    """Mask (N,) of outlying postures (after Sartori et al. 2012, as in the seed).

    Each normalised target (length over its range, moment arms over their max |M|) is
    fitted by the full polynomial of power ``power``; a posture is an outlier when some
    residual has a robust z-score (median / 1.4826 MAD) above ``z`` and exceeds
    ``absolute`` normalised units.
    """
    x = 2.0 * (q - q_min) / (q_max - q_min) - 1.0
    d = q.shape[1]
    phi = design_matrix(x, monomials(d, power))
    if phi.shape[0] <= phi.shape[1]:
        return np.zeros(q.shape[0], dtype=bool)
    span = np.ptp(length)
    targets = [(length - length.min()) / (span if span > 1e-12 else 1.0)]
    scale = np.abs(moment_arms).max(axis=0)
    targets += [moment_arms[:, i] / (scale[i] if scale[i] > 1e-12 else 1.0) for i in range(d)]
    y = np.stack(targets, 1)
    coef, *_ = np.linalg.lstsq(phi, y, rcond=None)
    r = y - phi @ coef
    med = np.median(r, axis=0)
    mad = 1.4826 * np.median(np.abs(r - med), axis=0)
    robust = np.abs(r - med) / np.maximum(mad, 1e-15)
    return np.any((robust > z) & (np.abs(r) > absolute), axis=1)


def path_jumps(
    q: np.ndarray, length: np.ndarray, moment_arms: np.ndarray, points: int, tolerance: float = 0.02
) -> int:
    """Grid steps where the length jumps: |dL - trapezoid of M dq| > tolerance x range of L.

    On a smooth path the length change between neighbouring grid points equals the
    integral of the moment arm; a tendon switching sides of a wrapping surface breaks that.
    ``q`` must be a full ``points``^d grid in C order (``grid_postures``); -1 otherwise.
    """
    n, d = q.shape
    if points < 2 or n != points**d:
        return -1
    shape = (points,) * d
    lg = length.reshape(shape)
    span = float(np.ptp(length)) or 1.0
    jumps = 0
    for i in range(d):
        qi = q[:, i].reshape(shape)
        mi = moment_arms[:, i].reshape(shape)
        dl = np.diff(lg, axis=i)
        trap = 0.5 * (
            np.take(mi, range(1, points), axis=i) + np.take(mi, range(points - 1), axis=i)
        )
        trap = trap * np.diff(qi, axis=i)
        jumps += int(np.sum(np.abs(dl - trap) > tolerance * span))
    return jumps


@dataclass(frozen=True)
class Branches:
    """Smooth branches of a sampled path (``smooth_branches``).

    Attributes:
        main_fit, main_test: (N_fit,), (N_test,) masks of the postures on the main branch:
            the largest set of fitting postures connected by jump-free neighbour pairs,
            and the test postures joined to it by a jump-free pair.
    """

    main_fit: np.ndarray
    main_test: np.ndarray

    @property
    def off_fit(self) -> int:
        return int(np.sum(~self.main_fit))

    @property
    def off_test(self) -> int:
        return int(np.sum(~self.main_test))


def _jump_free(
    q_a: np.ndarray, l_a: np.ndarray, m_a: np.ndarray, q_b, l_b, m_b, limit: float
) -> np.ndarray:
    """|L_b - L_a - trapezoid of M along the segment| <= limit, elementwise over pairs."""
    trap = 0.5 * np.sum((m_a + m_b) * (q_b - q_a), axis=-1)
    return np.abs(l_b - l_a - trap) <= limit


def smooth_branches(
    q_fit: np.ndarray,
    length_fit: np.ndarray,
    moment_arms_fit: np.ndarray,
    q_test: np.ndarray,
    length_test: np.ndarray,
    moment_arms_test: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    tolerance: float = 0.02,
) -> Branches:
    """Split the samples of one muscle into its main smooth branch and the rest.

    On a smooth path the length change between two nearby postures equals the line
    integral of the moment arms (trapezoid rule, the same test as ``path_jumps``, with
    ``tolerance`` x the range of L). Each fitting posture is paired with its 2d nearest
    neighbours in normalised coordinates (the axis neighbours on a grid, any design
    otherwise); pairs that fail the test are jumps. The main branch is the largest
    connected component of the jump-free pairs; a test posture belongs to it when a
    jump-free pair joins it to one of its 2d nearest main-branch fitting postures.
    On coarse random designs a long, curved neighbour pair can fail the test without a
    jump; that only matters when it disconnects postures, which on MyoHand it does not.
    Postures off the main branch sit across a discontinuity of the exact path (on MyoHand:
    RI2_r's tendon on the other side of its wrapping surface).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n, d = q_fit.shape
    scale = 2.0 / (q_max - q_min)
    limit = tolerance * (float(np.ptp(length_fit)) or 1.0)
    k = min(2 * d, n - 1)
    if k < 1:
        return Branches(np.ones(n, bool), np.ones(len(q_test), bool))
    tree = cKDTree(q_fit * scale)
    _, nb = tree.query(q_fit * scale, k + 1)
    a = np.repeat(np.arange(n), k)
    b = nb[:, 1:].ravel()
    ok = _jump_free(
        q_fit[a],
        length_fit[a],
        moment_arms_fit[a],
        q_fit[b],
        length_fit[b],
        moment_arms_fit[b],
        limit,
    )
    graph = coo_matrix((np.ones(int(ok.sum())), (a[ok], b[ok])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    main_fit = labels == np.argmax(np.bincount(labels))
    main_test = np.zeros(len(q_test), dtype=bool)
    if len(q_test) and main_fit.any():
        main = np.nonzero(main_fit)[0]
        _, nt = cKDTree(q_fit[main] * scale).query(q_test * scale, min(k, len(main)))
        nt = main[np.asarray(nt).reshape(len(q_test), -1)]
        ok_t = _jump_free(
            q_test[:, None],
            length_test[:, None],
            moment_arms_test[:, None],
            q_fit[nt],
            length_fit[nt],
            moment_arms_fit[nt],
            limit,
        )
        main_test = ok_t.any(axis=1)
    return Branches(main_fit, main_test)


def _key(
    model_name: str,
    dof_names: Sequence[str],
    held: np.ndarray,
    cfg: SamplingConfig,
    design: str,
    points: int,
) -> str:
    """``ocp.native.cache.cache_key`` of a dataset: model, DOFs, held posture, sampling
    (less the outlier thresholds, applied after loading), design, and the source of this
    module and of the exact kinematics it samples."""
    inputs = {
        "model": model_name,
        "dofs": list(dof_names),
        "held": np.round(held, 12).tolist(),
        "config": {k: v for k, v in asdict(cfg).items() if k not in ("outlier_z", "outlier_abs")},
        "design": design,
        "points": points,
    }
    return cache_key(inputs, code=(__name__, "ocp.kinematics"))


def _save_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_FIELDS = ("q_fit", "l_fit", "m_fit", "q_test", "l_test", "m_test", "seconds")


def _load(path: Path) -> dict[str, np.ndarray] | None:
    """Arrays of a cache file, or None (with a warning) when it is unreadable."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            out = {k: np.array(data[k]) for k in _FIELDS}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        warnings.warn(f"cache: {path} is corrupt ({err}); regenerating it", stacklevel=3)
        path.unlink(missing_ok=True)
        return None
    return out


@dataclass
class KinematicsSampler:
    """Samples exact kinematics of a model's muscles, one batch per spanned-DOF set.

    Attributes:
        model: a ``MusculoskeletalModel`` (``dof_names``, ``dof_range``,
            ``neutral_posture``, ``muscle_names``, ``name``).
        evaluate: batch exact kinematics q (N, n_dofs) -> (L (N, n_m), M (N, n_m, n_dofs)).
        config: the sampling configuration.
        cache_dir: where ``.npz`` datasets go; None disables the cache.
        evaluate_muscles: optional q (N, n_dofs), muscle indices -> (L (N, k), M (N, k,
            n_dofs)) for those muscles only; when given, each spanned-DOF group is sampled
            for its own muscles (OpenSim, where every muscle costs a path computation).
            The model's ``cache_key`` (its content, ``ocp.model.model_content_key``, or
            an ``.osim`` file's hash) keys the datasets, never its name alone.
    """

    model: Any
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    config: SamplingConfig = field(default_factory=SamplingConfig)
    cache_dir: Path | None = field(default_factory=lambda: cache_root("datasets"))
    _spans: np.ndarray | None = None
    _model_key: str | None = None
    evaluate_muscles: (
        Callable[[np.ndarray, Sequence[int]], tuple[np.ndarray, np.ndarray]] | None
    ) = None

    def spans(self) -> np.ndarray:
        """(n_muscles, n_dofs) span mask, held DOFs removed."""
        if self._spans is None:
            mask = spanned_dofs(
                self.evaluate,
                np.asarray(self.model.dof_range, dtype=float),
                np.asarray(self.model.neutral_posture, dtype=float),
                self.config.span_threshold,
                seed=self.config.seed,
            )
            for name in self.config.hold_dofs:
                if name not in self.model.dof_names:
                    allowed = ", ".join(self.model.dof_names)
                    raise InputError(f"hold_dofs: unknown DOF {name!r}; allowed: {allowed}")
                mask[:, self.model.dof_names.index(name)] = False
            self._spans = mask
        return self._spans

    def _sample_group(
        self, dof_index: np.ndarray, members: Sequence[int] = ()
    ) -> tuple[dict[str, np.ndarray], str, int, bool]:
        import time

        cfg = self.config
        rng = np.asarray(self.model.dof_range, dtype=float)[dof_index]
        neutral = np.asarray(self.model.neutral_posture, dtype=float)
        design, points = choose_design(len(dof_index), cfg)
        names = [self.model.dof_names[j] for j in dof_index]
        path = None
        if self.cache_dir is not None:
            if self._model_key is None:  # once per sampler: hashing MyoHand takes 0.1 s
                self._model_key = str(self.model.cache_key)
            model_name = self._model_key
            if self.evaluate_muscles is not None:
                model_name += "|" + ",".join(self.model.muscle_names[k] for k in members)
            key = _key(model_name, names, neutral, cfg, design, points)
            path = Path(self.cache_dir) / f"{key}.npz"
            cached = _load(path)
            if cached is not None:
                return cached, design, points, True
        if design == "grid":
            q_fit, q_test = grid_postures(rng[:, 0], rng[:, 1], points)
        else:
            q_fit = random_postures(rng[:, 0], rng[:, 1], cfg.n_samples, design, cfg.seed)
            q_test = random_postures(rng[:, 0], rng[:, 1], cfg.n_test_samples, design, cfg.seed + 1)
        t0 = time.perf_counter()
        arrays: dict[str, np.ndarray] = {}
        for tag, qs in (("fit", q_fit), ("test", q_test)):
            full = np.tile(neutral, (qs.shape[0], 1))
            full[:, dof_index] = qs
            if self.evaluate_muscles is None:
                length, moments = self.evaluate(full)
            else:  # only the group's muscles; the other columns stay NaN (never read)
                n_m = len(self.model.muscle_names)
                length = np.full((len(full), n_m), np.nan)
                moments = np.full((len(full), n_m, full.shape[1]), np.nan)
                length[:, list(members)], moments[:, list(members)] = self.evaluate_muscles(
                    full, list(members)
                )
            arrays[f"q_{tag}"] = qs
            arrays[f"l_{tag}"] = length
            arrays[f"m_{tag}"] = moments[:, :, dof_index]
        arrays["seconds"] = np.array(time.perf_counter() - t0)
        if path is not None:
            _save_atomic(path, arrays)
        return arrays, design, points, False

    def datasets(
        self,
        muscles: Sequence[str] | None = None,
        progress: Callable[[list], Iterable] | None = None,
    ) -> list[MuscleDataset]:
        """One ``MuscleDataset`` per muscle (default all), outliers removed and counted.

        ``progress`` wraps the list of spanned-DOF groups (one sampling each), e.g. an
        experiment's ``ctx.progress`` bar.
        """
        names = list(self.model.muscle_names)
        chosen = list(muscles) if muscles is not None else names
        for m in chosen:
            if m not in names:
                raise InputError(f"muscles: unknown muscle {m!r}; allowed: {', '.join(names)}")
        spans = self.spans()
        groups: dict[tuple[int, ...], list[int]] = {}
        for m in chosen:
            k = names.index(m)
            ix = tuple(int(j) for j in np.nonzero(spans[k])[0])
            groups.setdefault(ix, []).append(k)
        out: dict[int, MuscleDataset] = {}
        rng = np.asarray(self.model.dof_range, dtype=float)
        items = list(groups.items())
        for ix, members in progress(items) if progress is not None else items:
            if not ix:
                continue  # spans nothing: a constant length, no polynomial needed
            dof_index = np.array(ix, dtype=int)
            arrays, design, points, cached = self._sample_group(dof_index, members)
            lo, hi = rng[dof_index, 0], rng[dof_index, 1]
            for k in members:
                parts = {}
                removed = {}
                for tag in ("fit", "test"):
                    q, length, m = (
                        arrays[f"q_{tag}"],
                        arrays[f"l_{tag}"][:, k],
                        arrays[f"m_{tag}"][:, k],
                    )
                    bad = detect_outliers(
                        q, length, m, lo, hi, self.config.outlier_z, self.config.outlier_abs
                    )
                    parts[tag] = (q[~bad], length[~bad], m[~bad])
                    removed[tag] = int(bad.sum())
                raw = arrays["q_fit"], arrays["l_fit"][:, k], arrays["m_fit"][:, k]
                jumps = path_jumps(*raw, points) if design == "grid" else -1
                branches = smooth_branches(*parts["fit"], *parts["test"], lo, hi)
                out[k] = MuscleDataset(
                    muscle=names[k],
                    dof_names=[self.model.dof_names[j] for j in dof_index],
                    dof_index=dof_index,
                    q_min=lo.copy(),
                    q_max=hi.copy(),
                    design=design,
                    grid_points=points,
                    q_fit=parts["fit"][0],
                    length_fit=parts["fit"][1],
                    moment_arms_fit=parts["fit"][2],
                    q_test=parts["test"][0],
                    length_test=parts["test"][1],
                    moment_arms_test=parts["test"][2],
                    outliers_fit=removed["fit"],
                    outliers_test=removed["test"],
                    path_jumps=jumps,
                    sample_seconds=float(arrays["seconds"]),
                    from_cache=cached,
                    main_branch_fit=branches.main_fit,
                    main_branch_test=branches.main_test,
                )
        return [out[names.index(m)] for m in chosen if names.index(m) in out]

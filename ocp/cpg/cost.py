"""The fitting cost Jc of the bilateral CPG (eq. 4-4) from the event simulator.

Jc = k1 H + k2 M + k3 O + k4 C with (k1, k2, k3, k4) = (1, 0.7, 2, 0.4), over the six
inputs u = 0.1..1.5 (docs/spec.md, section 3.7). The seed gives the parts only in
words; the normalisation used here (each part in [0, 1], a failed input counts as 1) is:

- H: per input and limb, h = ((swing - swing_H)/swing_H)^2 + ((stance - stance_H)/stance_H)^2
  with Halbertsma evaluated at the simulated cycle duration; H = mean of h / (1 + h).
- M: m = ((V_min - 0.1)^2 + (V_max - 1.5)^2) / 1.4^2 with Goslow speeds over the inputs
  (the "speed range" against the desired 0.1..1.5 m/s); M = m / (1 + m).
- O: mean over inputs of the fraction of the cycle with both flexors active.
- C: mean over inputs of ((V_left - V_right) / (V_left + V_right))^2.

The gait is the steady walking cycle (``ocp.cpg.oscillator.periodic_cycle``); if no
walking fixed point exists the iterated steady state of ``step_cycle`` is used, which
measures O. The CasADi declaration of the same fit is ``problems.cpg_fit``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ocp.cpg.batch import LimbPhases
from ocp.cpg.oscillator import PARAM_NAMES, CPGParams, Params, periodic_cycle, step_cycle
from ocp.cpg.phenomenology import (
    FIT_INPUTS,
    goslow_speed,
    halbertsma_stance,
    halbertsma_swing,
)

__all__ = [
    "BOUNDS",
    "FIT_NAMES",
    "V_RANGE",
    "CostWeights",
    "CostParts",
    "Gait",
    "simulate_gait",
    "cost_from_gait",
    "cost_arrays",
    "cost_jc",
    "params_from_fit_vector",
    "fit_bounds",
]

#: search box of the fit (and the "feasible range" of the precision study). Input gains
#: are only required non-negative: with guf >= 0.2 the stable optimum sat on that bound
#: and missed Halbertsma's swing (R^2 0.996 over the walking range); see docs/cpg.md.
BOUNDS: dict[str, tuple[float, float]] = {
    "x0f": (0.0, 0.9),
    "x0e": (0.0, 0.9),
    "guf": (0.0, 4.0),
    "gue": (0.0, 5.0),
    "glf": (-3.0, 1.0),
    "gle": (-1.0, 3.0),
    "u0f": (0.0, 5.0),
    "u0e": (-2.0, 2.0),
    "rfe": (-2.0, 2.0),
    "ref": (-1.0, 5.0),
    "ree": (-2.0, 2.0),
}
#: parameters the periodic cost depends on (x0f, x0e only set the transient)
FIT_NAMES = ("guf", "gue", "glf", "gle", "u0f", "u0e", "rfe", "ref", "ree")
V_RANGE = (0.1, 1.5)


@dataclass(frozen=True)
class CostWeights:
    """The weights (k1, k2, k3, k4) of Jc = k1 H + k2 M + k3 O + k4 C (eq. 4-4).

    Attributes
    ----------
    k1, k2, k3, k4
        Weights of the Halbertsma phase error H, the speed range M, the flexor overlap O
        and the left/right speed difference C; the seed's (1, 0.7, 2, 0.4) by default.
    """

    k1: float = 1.0
    k2: float = 0.7
    k3: float = 2.0
    k4: float = 0.4

    @classmethod
    def asymmetric(cls) -> CostWeights:
        """The weights of the asymmetric-gait study: the seed drops M and C (k2 = k4 = 0).

        Returns
        -------
        CostWeights
            (1, 0, 2, 0).
        """
        return cls(k2=0.0, k4=0.0)


@dataclass
class Gait(LimbPhases):
    """Per-input phases (s) of the steady walking cycle, arrays over ``inputs``.

    ``walking`` is True where the periodic walking orbit exists, ``ok`` where some steady
    cycle was found (NaN phases elsewhere). Speeds are Goslow's V = (1.84 Tc)^-1.68 of
    each limb's cycle duration (eq. 4-5 text).
    """

    inputs: np.ndarray
    swing_left: np.ndarray
    stance_left: np.ndarray
    swing_right: np.ndarray
    stance_right: np.ndarray
    flexor_overlap: np.ndarray
    walking: np.ndarray  # True where the periodic walking cycle exists
    ok: np.ndarray  # True where some steady cycle was found

    @property
    def speed_left(self) -> np.ndarray:
        """Goslow speed (m/s) of the left limb per input."""
        return goslow_speed(self.cycle_left)

    @property
    def speed_right(self) -> np.ndarray:
        """Goslow speed (m/s) of the right limb per input."""
        return goslow_speed(self.cycle_right)


def simulate_gait(
    params: Params,
    inputs: np.ndarray | None = None,
    method: str = "analytic",
    u_right: np.ndarray | None = None,
    y_guess: np.ndarray | None = None,
    cycle: str = "periodic",
) -> Gait:
    """Steady cycle per input (periodic walking orbit, else the iterated steady state).

    Parameters
    ----------
    params
        CPG parameters (coupled or uncoupled).
    inputs
        Inputs u of the left side (default: the six fit inputs 0.1..1.5).
    method
        Event-time solver of ``ocp.cpg.oscillator`` ("analytic", "maclaurin", "rk4").
    u_right
        Inputs of the right side (default: the same as the left).
    y_guess
        Per input, the start of the fixed-point search of the walking orbit.
    cycle
        "periodic" (the steady orbit) or "first" (the seed's first full step cycle from
        the initial state).

    Returns
    -------
    Gait
        The phases per input.

    Raises
    ------
    ValueError
        If ``cycle`` is neither "periodic" nor "first".
    """
    ul = FIT_INPUTS if inputs is None else np.asarray(inputs, dtype=float)
    ur = ul if u_right is None else np.asarray(u_right, dtype=float)
    n = ul.size
    if cycle == "first":
        return _first_cycle_gait(params, ul, ur, method)
    if cycle != "periodic":
        raise ValueError(f"cycle: must be 'periodic' or 'first', got {cycle!r}")
    out = {k: np.full(n, np.nan) for k in ("sl", "tl", "sr", "tr", "ov")}
    walking = np.zeros(n, dtype=bool)
    ok = np.zeros(n, dtype=bool)
    for k in range(n):
        u = (float(ul[k]), float(ur[k]))
        yg = None if y_guess is None else float(y_guess[k])
        cyc = periodic_cycle(params, u, method=method, y_guess=yg, with_multiplier=False)
        if cyc.status == "ok":
            vals = (cyc.left.swing, cyc.left.stance, cyc.right.swing, cyc.right.stance, 0.0)
            walking[k] = ok[k] = True
        else:
            st = step_cycle(params, u, method=method, max_time=20.0, tol=1e-6)
            if math.isnan(st.steady_left.swing) or math.isnan(st.steady_right.swing):
                continue
            ov = st.steady_flexor_overlap
            vals = (
                st.steady_left.swing,
                st.steady_left.stance,
                st.steady_right.swing,
                st.steady_right.stance,
                0.0 if math.isnan(ov) else ov,
            )
            ok[k] = True
        for key, v in zip(("sl", "tl", "sr", "tr", "ov"), vals, strict=True):
            out[key][k] = v
    return Gait(ul, out["sl"], out["tl"], out["sr"], out["tr"], out["ov"], walking, ok)


def _first_cycle_gait(params: Params, ul: np.ndarray, ur: np.ndarray, method: str) -> Gait:
    """Gait from the seed's first full step cycle (``step_cycle(steady=False)``)."""
    rows = []
    for a, b in zip(ul, ur, strict=True):
        st = step_cycle(params, (float(a), float(b)), method=method, steady=False)
        rows.append(
            (
                st.left.swing,
                st.left.stance,
                st.right.swing,
                st.right.stance,
                st.first_flexor_overlap,
                st.status == "ok",
            )
        )
    arr = np.array(rows, dtype=float).reshape(len(rows), 6)
    ok = arr[:, 5] > 0
    return Gait(ul, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], ok, ok)


@dataclass
class CostParts:
    """H, M, O, C of eq. 4-4 (each in [0, 1]), the weighted total Jc and its weights."""

    H: float
    M: float
    O: float  # noqa: E741 - the seed's name
    C: float
    total: float
    weights: CostWeights = field(default_factory=CostWeights)

    def as_dict(self) -> dict[str, float]:
        """The parts and the total as ``{"H", "M", "O", "C", "Jc"}``."""
        return {"H": self.H, "M": self.M, "O": self.O, "C": self.C, "Jc": self.total}


def _squash(x: np.ndarray | float) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x / (1.0 + x)


def cost_from_gait(gait: Gait, weights: CostWeights | None = None) -> CostParts:
    """Jc (eq. 4-4) of simulated phases; a failed input counts 1 in every part.

    Parameters
    ----------
    gait
        Phases per input (:func:`simulate_gait`).
    weights
        (k1, k2, k3, k4); the seed's by default.

    Returns
    -------
    CostParts
        H, M, O, C and Jc.
    """
    w = weights or CostWeights()
    parts = cost_arrays(
        gait.swing_left[None],
        gait.stance_left[None],
        gait.swing_right[None],
        gait.stance_right[None],
        gait.flexor_overlap[None],
        gait.ok[None],
        w,
    )
    H, M, O, C, total = (float(p[0]) for p in parts)  # noqa: E741
    return CostParts(H, M, O, C, total, w)


def cost_arrays(
    swing_left: np.ndarray,
    stance_left: np.ndarray,
    swing_right: np.ndarray,
    stance_right: np.ndarray,
    flexor_overlap: np.ndarray,
    ok: np.ndarray,
    weights: CostWeights | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorized eq. 4-4: (H, M, O, C, Jc), each (N,), from (N, n_inputs) phase arrays.

    Parameters
    ----------
    swing_left, stance_left, swing_right, stance_right
        Phase durations (s), one row per parameter set, one column per input.
    flexor_overlap
        Fraction of the cycle with both flexors active (NaN counts 1).
    ok
        Where a cycle was found; a failed input counts 1 in every part.
    weights
        (k1, k2, k3, k4); the seed's by default.

    Returns
    -------
    tuple of ndarray
        H, M, O, C and Jc = k1 H + k2 M + k3 O + k4 C, each of shape (N,).
    """
    w = weights or CostWeights()
    ok = np.asarray(ok, dtype=bool)
    h_parts = []
    speeds = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for sw, st in ((swing_left, stance_left), (swing_right, stance_right)):
            tc = sw + st
            hs, ht = halbertsma_swing(tc), halbertsma_stance(tc)
            h = ((sw - hs) / hs) ** 2 + ((st - ht) / ht) ** 2
            h_parts.append(np.where(ok & np.isfinite(h), _squash(np.abs(h)), 1.0))
            speeds.append(goslow_speed(tc))
        H = np.mean(np.concatenate(h_parts, axis=1), axis=1)
        vl, vr = speeds
        v = 0.5 * (vl + vr)
        good = ok.all(axis=1) & np.all(np.isfinite(v), axis=1)
        vv = np.where(np.isfinite(v), v, 0.0)
        m = ((vv.min(axis=1) - V_RANGE[0]) ** 2 + (vv.max(axis=1) - V_RANGE[1]) ** 2) / (
            V_RANGE[1] - V_RANGE[0]
        ) ** 2
        M = np.where(good, _squash(m), 1.0)
        O = np.mean(np.where(ok, np.nan_to_num(flexor_overlap, nan=1.0), 1.0), axis=1)  # noqa: E741
        c = ((vl - vr) / (vl + vr)) ** 2
        C = np.mean(np.where(ok & np.isfinite(c), c, 1.0), axis=1)
    total = w.k1 * H + w.k2 * M + w.k3 * O + w.k4 * C
    return H, M, O, C, total


def cost_jc(
    params: Params,
    weights: CostWeights | None = None,
    inputs: np.ndarray | None = None,
    method: str = "analytic",
    cycle: str = "periodic",
) -> CostParts:
    """Jc (eq. 4-4) of a parameter set, from the event simulator.

    Parameters
    ----------
    params
        CPG parameters.
    weights
        (k1, k2, k3, k4); the seed's by default.
    inputs
        Inputs u (default: the six fit inputs).
    method
        Event-time solver of ``ocp.cpg.oscillator``.
    cycle
        "periodic" (steady orbit) or "first" (the seed's first cycle).

    Returns
    -------
    CostParts
        H, M, O, C and Jc of :func:`simulate_gait` on ``params``.
    """
    return cost_from_gait(simulate_gait(params, inputs, method, cycle=cycle), weights)


def params_from_fit_vector(z: np.ndarray, base: CPGParams | None = None) -> CPGParams:
    """CPG parameters with ``FIT_NAMES`` taken from z and x0f, x0e from ``base``.

    Parameters
    ----------
    z
        The 9 fitted values in the order of ``FIT_NAMES``.
    base
        Where the initial states x0f, x0e come from (default: the seed's Table 1).

    Returns
    -------
    CPGParams
        The 11 parameters.
    """
    base = base or CPGParams.from_seed_table()
    values = {n: getattr(base, n) for n in PARAM_NAMES}
    values.update(dict(zip(FIT_NAMES, map(float, np.asarray(z).ravel()), strict=True)))
    return CPGParams(**values)


def fit_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the ``FIT_NAMES`` vector (the search box ``BOUNDS``).

    Returns
    -------
    tuple of ndarray
        (lower, upper), each of length 9.
    """
    lo = np.array([BOUNDS[n][0] for n in FIT_NAMES])
    hi = np.array([BOUNDS[n][1] for n in FIT_NAMES])
    return lo, hi

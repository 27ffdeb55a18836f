"""Bilateral Brown-type CPG: model, closed-form solution, event solvers, step cycle.

docs/spec.md, section 3 (seed chapter 4). States x = (LF, LE, RF, RE); between events

    dx/dt = U0 + Gu*u + Gl x + G x                                   (eq. 4-1, 4-2)

with exactly one active half-center per limb. Only the two active states integrate
(the 2x2 reduced system of eq. 4-10); an inactive state is 0 and feeds nothing through G.

Switching semantics (docs/spec.md, section 3.2):

- an active state that reaches 1 from below resets to 0 and its ipsilateral antagonist
  becomes active, starting from 0;
- a state that falls back to 0 or below keeps integrating and never switches;
- both flexors may be active at once (flexor-flexor overlap, "hopping"); it is measured.

The default initial condition is the left flexor active at x0f and the right extensor
active at x0e (the others inactive at 0). x0f and x0e are initial values only: see
``docs/cpg.md`` for why the "reset to x0" reading is rejected.

Three event solvers share one event loop:

- ``"analytic"``: the closed form of the 2x2 system and eq. 4-11, bracketed exactly
  between the analytic extrema of x_k(t) and solved by safeguarded Halley/Newton steps
  (``root="newton"``, default) or Brent's method (``root="brent"``);
- ``"maclaurin"``: cosh, sinh and exp of eq. 4-11 expanded to order n (2..9) and the
  smallest positive real root from ``numpy.roots``; states at events stay exact;
- ``"rk4"``: fixed-step RK4 with event detection by (Hermite or linear) interpolation.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

HALF_CENTERS = ("LF", "LE", "RF", "RE")
LF, LE, RF, RE = 0, 1, 2, 3
ANTAGONIST = (LE, LF, RE, RF)
PARAM_NAMES = (
    "x0f",
    "x0e",
    "guf",
    "gue",
    "glf",
    "gle",
    "u0f",
    "u0e",
    "rfe",
    "ref",
    "ree",
)
METHODS = ("analytic", "maclaurin", "rk4")
INTERPOLATIONS = ("hermite", "linear")
SEED_TABLE = Path(__file__).parents[1] / "data" / "cpg_params.csv"
_SINGULAR_RTOL = 1e-10
_SIMULTANEOUS = 1e-12
_EPS = float(np.finfo(float).eps)
ROOTS = ("newton", "brent")


# ---------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class CPGParams:
    """Symmetric CPG parameters (seed Table 1, eq. 4-2); ``rff`` = 0 for walking."""

    x0f: float
    x0e: float
    guf: float
    gue: float
    glf: float
    gle: float
    u0f: float
    u0e: float
    rfe: float
    ref: float
    ree: float
    rff: float = 0.0

    @classmethod
    def from_seed_table(cls, path: str | Path | None = None) -> CPGParams:
        """The seed's optimum z* (Table 1) from ``parameter,value`` CSV rows."""
        with open(path or SEED_TABLE, newline="") as fh:
            values = {row["parameter"]: float(row["value"]) for row in csv.DictReader(fh)}
        missing = [n for n in PARAM_NAMES if n not in values]
        if missing:
            raise ValueError(f"path: CPG table lacks parameters {', '.join(missing)}")
        return cls(**{n: values[n] for n in PARAM_NAMES})

    @classmethod
    def from_vector(cls, v: np.ndarray, rff: float = 0.0) -> CPGParams:
        """Build from the 11-vector ordered as ``PARAM_NAMES``."""
        v = np.asarray(v, dtype=float).ravel()
        if v.size != len(PARAM_NAMES):
            raise ValueError(f"v: expected {len(PARAM_NAMES)} values ({PARAM_NAMES}), got {v.size}")
        return cls(**dict(zip(PARAM_NAMES, map(float, v), strict=True)), rff=rff)

    def to_vector(self) -> np.ndarray:
        """The 11-vector ordered as ``PARAM_NAMES`` (``rff`` excluded)."""
        return np.array([getattr(self, n) for n in PARAM_NAMES])

    def uncoupled(self) -> UncoupledCPGParams:
        """The same parameters as an uncoupled left/right set."""
        return UncoupledCPGParams(left=self, right=self)


@dataclass(frozen=True)
class UncoupledCPGParams:
    """Separate left and right values of every parameter (asymmetry studies, Fig. 4-6/4-7).

    ``left`` sets the equations of LF and LE (their leaks, input gains, static inputs,
    initial value, and the weights *into* them: ref = RE->LF, rfe = RF->LE, ree = RE->LE,
    rff = RF->LF); ``right`` sets those of RF and RE.
    """

    left: CPGParams
    right: CPGParams

    def with_side(self, side: str, **changes: float) -> UncoupledCPGParams:
        """Copy with some parameters of one side (``"left"`` or ``"right"``) replaced."""
        if side not in ("left", "right"):
            raise ValueError(f"side: must be 'left' or 'right', got {side!r}")
        return replace(self, **{side: replace(getattr(self, side), **changes)})

    def to_vector(self) -> np.ndarray:
        """22-vector: left ``PARAM_NAMES`` then right ``PARAM_NAMES``."""
        return np.concatenate([self.left.to_vector(), self.right.to_vector()])


Params = CPGParams | UncoupledCPGParams


def _sides(params: Params) -> tuple[CPGParams, CPGParams]:
    if isinstance(params, UncoupledCPGParams):
        return params.left, params.right
    if isinstance(params, CPGParams):
        return params, params
    raise ValueError(f"params: expected CPGParams or UncoupledCPGParams, got {type(params)}")


def _inputs(u: float | tuple[float, float]) -> tuple[float, float]:
    if np.ndim(u) == 0:
        return float(u), float(u)
    uu = tuple(float(v) for v in u)  # type: ignore[union-attr]
    if len(uu) != 2:
        raise ValueError(f"u: expected a scalar or (u_left, u_right), got {len(uu)} values")
    return uu[0], uu[1]


def system_matrices(
    params: Params, u: float | tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """A = Gl + G (4x4) and B = U0 + Gu*u (4,) of eq. 4-1/4-2/4-8, rows LF, LE, RF, RE."""
    left, right = _sides(params)
    ul, ur = _inputs(u)
    a = np.zeros((4, 4))
    for (f, e, cf, ce), p in (((LF, LE, RF, RE), left), ((RF, RE, LF, LE), right)):
        a[f, f], a[e, e] = p.glf, p.gle
        a[f, ce], a[e, cf], a[e, ce], a[f, cf] = p.ref, p.rfe, p.ree, p.rff
    b = np.array(
        [
            left.u0f + left.guf * ul,
            left.u0e + left.gue * ul,
            right.u0f + right.guf * ur,
            right.u0e + right.gue * ur,
        ]
    )
    return a, b


@dataclass(frozen=True)
class CPGState:
    """Values of the four half-centers and which one is active per limb."""

    x: tuple[float, float, float, float]
    active: tuple[str, str] = ("LF", "RE")

    def __post_init__(self) -> None:
        if len(self.x) != 4:
            raise ValueError("x: expected 4 values (LF, LE, RF, RE)")
        left, right = self.active
        if left not in ("LF", "LE") or right not in ("RF", "RE"):
            raise ValueError(f"active: expected (LF|LE, RF|RE), got {self.active}")
        for k, name in enumerate(HALF_CENTERS):
            if name in self.active and not self.x[k] < 1.0:
                raise ValueError(f"x: active {name} must start below 1, got {self.x[k]}")
            if name not in self.active and self.x[k] != 0.0:
                raise ValueError(f"x: inactive {name} must be 0, got {self.x[k]}")

    @property
    def indices(self) -> tuple[int, int]:
        return HALF_CENTERS.index(self.active[0]), HALF_CENTERS.index(self.active[1])


def default_initial_state(params: Params) -> CPGState:
    """Left flexor active at x0f, right extensor active at x0e, the others 0 (spec section 3.2)."""
    left, right = _sides(params)
    return CPGState(x=(left.x0f, 0.0, 0.0, right.x0e), active=("LF", "RE"))


# ----------------------------------------------------------- closed form of the 2x2 system


def _cs(p: float, t: float) -> tuple[float, float]:
    """C = cosh(qt), S = sinh(qt)/q with q^2 = p; cos/sin when p < 0, (1, t) when p = 0."""
    if p > 0.0:
        q = math.sqrt(p)
        return math.cosh(q * t), math.sinh(q * t) / q
    if p < 0.0:
        w = math.sqrt(-p)
        return math.cos(w * t), math.sin(w * t) / w
    return 1.0, t


def _ecs(s: float, p: float, t: float) -> tuple[float, float]:
    """(e^{st} C, e^{st} S) without overflow of cosh/sinh separately from e^{st}.

    Exponents saturate at 700 (no OverflowError); hot path of the analytic solver.
    """
    exp = math.exp
    if p > 0.0:
        q = math.sqrt(p)
        qt = q * t
        if qt < 1.0:
            e = exp(min(s * t, 700.0))
            return e * math.cosh(qt), e * math.sinh(qt) / q
        e1, e2 = exp(min((s + q) * t, 700.0)), exp(min((s - q) * t, 700.0))
        return 0.5 * (e1 + e2), (e1 - e2) / (2.0 * q)
    e = exp(min(s * t, 700.0))
    if p < 0.0:
        w = math.sqrt(-p)
        return e * math.cos(w * t), e * math.sin(w * t) / w
    return e, e * t


def _sp(a: np.ndarray) -> tuple[float, float]:
    """s = (a11 + a22)/2 and p = q^2 = ((a11 - a22)/2)^2 + a12 a21 (docs/spec.md, section 3.3)."""
    s = 0.5 * (a[0, 0] + a[1, 1])
    p = (0.5 * (a[0, 0] - a[1, 1])) ** 2 + a[0, 1] * a[1, 0]
    return float(s), float(p)


def expm2(a: np.ndarray, t: float) -> np.ndarray:
    """e^{At} = e^{st} [cosh(qt) I + sinh(qt)/q (A - sI)] for a 2x2 A (spec section 3.3)."""
    a = np.asarray(a, dtype=float)
    s, p = _sp(a)
    c, sh = _cs(p, t)
    return math.exp(s * t) * (c * np.eye(2) + sh * (a - s * np.eye(2)))


def is_singular(a: np.ndarray) -> bool:
    """det A negligible relative to the squared scale of A (the singular-A branch)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    scale = max(1.0, float(np.max(np.abs(a)))) ** 2
    return abs(det) <= _SINGULAR_RTOL * scale


def _psi(s: float, p: float, t: float) -> tuple[float, float]:
    """psi0, psi1 with int_0^t e^{A tau} d tau = psi0 I + psi1 (A - sI), for det A = 0."""
    if abs(s) * t < 1e-6:  # nilpotent limit with a first-order correction
        return t + 0.5 * s * t * t, 0.5 * t * t + s * t**3 / 3.0
    e = math.expm1(2.0 * s * t) / (2.0 * s)
    return 0.5 * (e + t), (e - t) / (2.0 * s)


def propagate2(a: np.ndarray, b: np.ndarray, x0: np.ndarray, t: float) -> np.ndarray:
    """x(t) of dx/dt = A x + B, x(0) = x0 (eq. 4-9); a separate branch for singular A."""
    (a11, a12), (a21, a22) = np.asarray(a, dtype=float).tolist()
    b1, b2 = np.asarray(b, dtype=float).tolist()
    x1, x2 = np.asarray(x0, dtype=float).tolist()
    return np.array(_propagate(a11, a12, a21, a22, b1, b2, x1, x2, t))


def _propagate(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    t: float,
) -> tuple[float, float]:
    """Plain-float core of :func:`propagate2`."""
    s = 0.5 * (a11 + a22)
    p = (0.5 * (a11 - a22)) ** 2 + a12 * a21
    det = a11 * a22 - a12 * a21
    if abs(det) > _SINGULAR_RTOL * max(1.0, abs(a11), abs(a12), abs(a21), abs(a22)) ** 2:
        c1 = (a22 * b1 - a12 * b2) / det  # A^{-1} B
        c2 = (a11 * b2 - a21 * b1) / det
        w1, w2 = x1 + c1, x2 + c2
        ec, es = _ecs(s, p, t)
        return (
            ec * w1 + es * ((a11 - s) * w1 + a12 * w2) - c1,
            ec * w2 + es * (a21 * w1 + (a22 - s) * w2) - c2,
        )
    psi0, psi1 = _psi(s, p, t)
    v1, v2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2
    return (
        x1 + psi0 * v1 + psi1 * ((a11 - s) * v1 + a12 * v2),
        x2 + psi0 * v2 + psi1 * (a21 * v1 + (a22 - s) * v2),
    )


@dataclass(frozen=True)
class EventEquation:
    """Eq. 4-11 for state k: z1 C(t) + z2 S(t) = z3 e^{-st}, with p = q^2.

    For singular A (``singular``), eq. 4-11 does not exist; x_k(t) - 1 is then evaluated
    directly from the singular branch of the closed form. ``w1``, ``w2`` give
    dx_k/dt = e^{st} [w1 C(t) + w2 S(t)].
    """

    z1: float
    z2: float
    z3: float
    s: float
    p: float
    singular: bool
    w1: float
    w2: float
    system: tuple[float, ...] = field(repr=False)  # a11, a12, a21, a22, b1, b2, x1, x2
    k: int = 0

    def residual(self, t: float) -> float:
        """Sign-equivalent to x_k(t) - 1 (eq. 4-11 times e^{st} when A is regular)."""
        if self.singular:
            return _propagate(*self.system, t)[self.k] - 1.0
        ec, es = _ecs(self.s, self.p, t)
        return self.z1 * ec + self.z2 * es - self.z3

    def critical_times(self, horizon: float) -> list[float]:
        """Times in (0, horizon) where dx_k/dt = 0: x_k is monotone between them."""
        return _critical_times(self.p, self.w1, self.w2, horizon)

    def derivative(self, t: float) -> float:
        """dx_k/dt = e^{st} [w1 C(t) + w2 S(t)] (regular and singular A alike)."""
        ec, es = _ecs(self.s, self.p, t)
        return self.w1 * ec + self.w2 * es


def _critical_times(p: float, w1: float, w2: float, horizon: float) -> list[float]:
    """Zeros in (0, horizon) of w1 C(t) + w2 S(t), sorted (q real, zero or imaginary)."""
    out: list[float] = []
    if p > 0.0:
        q = math.sqrt(p)
        if w2 != 0.0:
            r = -w1 * q / w2
            if abs(r) < 1.0:
                out.append(math.atanh(r) / q)
    elif p < 0.0:
        w = math.sqrt(-p)
        theta = math.atan2(-w1 * w, w2) % math.pi  # tan(wt) = -w1 w / w2
        n_max = int((horizon * w - theta) / math.pi) + 1
        out.extend((theta + n * math.pi) / w for n in range(max(0, min(n_max, 10000))))
    elif w2 != 0.0:
        out.append(-w1 / w2)
    return sorted(t for t in out if 0.0 < t < horizon)


def event_equation(a: np.ndarray, b: np.ndarray, x0: np.ndarray, k: int) -> EventEquation:
    """z1, z2, z3, s, q^2 of eq. 4-11 for the reduced system (eq. 4-10) and state k."""
    (a11, a12), (a21, a22) = np.asarray(a, dtype=float).tolist()
    b1, b2 = np.asarray(b, dtype=float).tolist()
    x1, x2 = np.asarray(x0, dtype=float).tolist()
    return _event_equation(a11, a12, a21, a22, b1, b2, x1, x2, k)


def _event_equation(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    k: int,
) -> EventEquation:
    """Plain-float core of :func:`event_equation`."""
    s, p, z1, z2, z3, w1, w2, singular = _event_coefficients(a11, a12, a21, a22, b1, b2, x1, x2, k)
    return EventEquation(
        z1, z2, z3, s, p, singular, w1, w2, (a11, a12, a21, a22, b1, b2, x1, x2), k
    )


def event_time_brent(eq: EventEquation, horizon: float) -> float:
    """Smallest t in (0, horizon] with x_k(t) = 1 reached from below; inf when none.

    Bracketing is exact: x_k is monotone between its analytic extrema, so each monotone
    piece holds at most one root, and the first piece with f(a) < 0 <= f(b) is handed
    to Brent's method.
    """
    nodes = [0.0, *eq.critical_times(horizon), horizon]
    fa = eq.residual(0.0)
    for ta, tb in zip(nodes[:-1], nodes[1:], strict=True):
        fb = eq.residual(tb)
        if fa < 0.0 <= fb:
            if fb == 0.0:
                return tb
            return float(brentq(eq.residual, ta, tb, xtol=1e-15, rtol=4 * np.finfo(float).eps))
        fa = fb
    return math.inf


def event_time_newton(eq: EventEquation, horizon: float) -> float:
    """As :func:`event_time_brent`, with a safeguarded Newton iteration inside the bracket.

    The bracket is the same exact one (the first monotone piece between analytic extrema
    with f(a) < 0 <= f(b)); Newton uses dx_k/dt = e^{st} [w1 C + w2 S] and falls back to
    bisection whenever a step would leave the (shrinking) bracket.
    """
    if eq.singular:
        return event_time_brent(eq, horizon)
    return _newton_crossing(eq.s, eq.p, eq.z1, eq.z2, eq.z3, eq.w1, eq.w2, horizon)


def _newton_crossing(
    s: float,
    p: float,
    z1: float,
    z2: float,
    z3: float,
    w1: float,
    w2: float,
    horizon: float,
) -> float:
    """Plain-float core of :func:`event_time_newton`: f(t) = x_k(t) - 1 (eq. 4-11)."""
    nodes = [0.0, *_critical_times(p, w1, w2, horizon), horizon]
    fa = z1 - z3  # f(0): e^0 C(0) = 1, S(0) = 0
    for ta, tb in zip(nodes[:-1], nodes[1:], strict=True):
        ec, es = _ecs(s, p, tb)
        fb = z1 * ec + z2 * es - z3
        if fa < 0.0 <= fb:
            return _newton_in_bracket(s, p, z1, z2, z3, w1, w2, ta, tb, fa, fb)
        fa = fb
    return math.inf


def _newton_in_bracket(
    s: float,
    p: float,
    z1: float,
    z2: float,
    z3: float,
    w1: float,
    w2: float,
    lo: float,
    hi: float,
    flo: float,
    fhi: float,
) -> float:
    """Root of the monotone f on [lo, hi] with f(lo) < 0 <= f(hi), to rounding level.

    f = z1 E C + z2 E S - z3, f' = w1 E C + w2 E S and f'' = (s w1 + w2) E C +
    (p w1 + s w2) E S (E = e^{st}; d(EC)/dt = s EC + p ES, d(ES)/dt = s ES + EC), so one
    evaluation of (EC, ES) gives all three. The start is the root of the second-order
    Taylor polynomial at ``lo``; Halley steps follow, bisection whenever a step would leave
    the shrinking bracket. It stops when |f| is at the rounding level of its terms (then
    one last Newton correction, no further evaluation).
    """
    if fhi == 0.0:
        return hi
    ec, es = _ecs(s, p, lo) if lo > 0.0 else (1.0, 0.0)
    d1, d2 = s * w1 + w2, p * w1 + s * w2
    d = w1 * ec + w2 * es
    dd = d1 * ec + d2 * es
    disc = d * d - 2.0 * dd * flo
    if disc >= 0.0 and d + math.sqrt(disc) > 0.0:
        t = lo - 2.0 * flo / (d + math.sqrt(disc))
    elif d > 0.0:
        t = lo - flo / d
    else:
        t = math.nan
    if not lo < t < hi:
        t = lo - flo * (hi - lo) / (fhi - flo)  # regula falsi
        if not lo < t < hi:
            t = 0.5 * (lo + hi)
    for _ in range(200):
        ec, es = _ecs(s, p, t)
        f = z1 * ec + z2 * es - z3
        d = w1 * ec + w2 * es
        noise = 4.0 * _EPS * (abs(z1 * ec) + abs(z2 * es) + abs(z3))
        if abs(f) <= noise and d > 0.0:
            tn = t - f / d
            return tn if lo <= tn <= hi else t
        if f < 0.0:
            lo = t
        else:
            hi = t
        dd = d1 * ec + d2 * es
        den = 2.0 * d * d - f * dd
        tn = t - 2.0 * f * d / den if den != 0.0 else math.nan
        if not lo < tn < hi:
            tn = 0.5 * (lo + hi)
        if hi - lo <= 4.0 * _EPS * hi:
            return tn
        t = tn
    return t


def maclaurin_coefficients(eq: EventEquation, order: int) -> np.ndarray:
    """Coefficients (lowest power first) of eq. 4-11 with cosh, sinh, exp to ``order``.

    For singular A the Maclaurin series of x_k(t) - 1 itself is used.
    """
    if not 2 <= order <= 9:
        raise ValueError(f"order: Maclaurin order must be an integer in 2..9, got {order}")
    c = np.zeros(order + 1)
    fact = [math.factorial(m) for m in range(order + 1)]
    if eq.singular:
        a11, a12, a21, a22, b1, b2, x1, x2 = eq.system
        c[0] = (x1, x2)[eq.k] - 1.0
        v1, v2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2
        for m in range(1, order + 1):
            c[m] = (v1, v2)[eq.k] / fact[m]
            v1, v2 = a11 * v1 + a12 * v2, a21 * v1 + a22 * v2
        return c
    for m in range(order + 1):
        kk, odd = divmod(m, 2)
        c[m] = (eq.z2 if odd else eq.z1) * eq.p**kk / fact[m] - eq.z3 * (-eq.s) ** m / fact[m]
    return c


def event_time_maclaurin(eq: EventEquation, horizon: float, order: int) -> float:
    """Smallest positive real root (within horizon) of the order-n expansion; inf if none."""
    c = maclaurin_coefficients(eq, order)
    nz = np.flatnonzero(np.abs(c) > 0.0)
    if nz.size == 0 or nz[-1] == 0:
        return math.inf
    roots = np.roots(c[: nz[-1] + 1][::-1])
    real = roots.real[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))]
    real = real[(real > 0.0) & (real <= horizon)]
    return float(real.min()) if real.size else math.inf


# ------------------------------------------------------------------------------ event loop


@dataclass(frozen=True)
class Event:
    """A reset: ``half_center`` reached 1 at ``time`` and switched to its antagonist."""

    time: float
    half_center: str


@dataclass(frozen=True)
class Simulation:
    """Reset events up to ``t_end`` and what the simulation ended in.

    ``status`` is ``"ok"`` when at least one event occurred and ``"no_event"`` when no
    active state ever reached 1 before ``t_end`` (for example, a too weak input).
    ``flexor_overlap`` is the total time both flexors were active (hopping).
    """

    events: tuple[Event, ...]
    t_end: float
    status: str
    final_state: CPGState
    flexor_overlap: float
    method: str

    def times(self, half_center: str | None = None) -> np.ndarray:
        """Event times, optionally for one half-center."""
        return np.array(
            [e.time for e in self.events if half_center is None or e.half_center == half_center]
        )


def _check_method(
    method: str, order: int, dt: float, interpolation: str, root: str = "newton"
) -> None:
    if root not in ROOTS:
        raise ValueError(f"root: unknown root finder {root!r}; allowed: {', '.join(ROOTS)}")
    if method not in METHODS:
        raise ValueError(f"method: unknown method {method!r}; allowed: {', '.join(METHODS)}")
    if method == "maclaurin" and (int(order) != order or not 2 <= order <= 9):
        raise ValueError(f"order: Maclaurin order must be an integer in 2..9, got {order}")
    if method == "rk4" and not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt: RK4 step must be a positive finite number, got {dt}")
    if interpolation not in INTERPOLATIONS:
        raise ValueError(
            f"interpolation: unknown {interpolation!r}; allowed: {', '.join(INTERPOLATIONS)}"
        )


def _rk4_segment(
    system: tuple[float, ...],
    horizon: float,
    dt: float,
    interpolation: str,
) -> tuple[float, tuple[float, float], tuple[bool, bool]]:
    """Integrate the 2x2 system until a state reaches 1 (or horizon); plain-float RK4."""
    a11, a12, a21, a22, b1, b2, x1, x2 = system
    t = 0.0
    while t < horizon:
        h = min(dt, horizon - t)
        f1, f2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2
        y1, y2 = x1 + 0.5 * h * f1, x2 + 0.5 * h * f2
        g1, g2 = a11 * y1 + a12 * y2 + b1, a21 * y1 + a22 * y2 + b2
        y1, y2 = x1 + 0.5 * h * g1, x2 + 0.5 * h * g2
        k1, k2 = a11 * y1 + a12 * y2 + b1, a21 * y1 + a22 * y2 + b2
        y1, y2 = x1 + h * k1, x2 + h * k2
        m1, m2 = a11 * y1 + a12 * y2 + b1, a21 * y1 + a22 * y2 + b2
        n1 = x1 + h / 6.0 * (f1 + 2.0 * g1 + 2.0 * k1 + m1)
        n2 = x2 + h / 6.0 * (f2 + 2.0 * g2 + 2.0 * k2 + m2)
        c1, c2 = x1 < 1.0 <= n1, x2 < 1.0 <= n2
        if c1 or c2:
            e1, e2 = a11 * n1 + a12 * n2 + b1, a21 * n1 + a22 * n2 + b2
            th = [math.inf, math.inf]
            for i, (cross, x, n, d0, d1) in enumerate(((c1, x1, n1, f1, e1), (c2, x2, n2, f2, e2))):
                if cross:
                    th[i] = _crossing(x, n, h * d0, h * d1, interpolation)
            theta = min(th)
            z1 = _hermite(x1, n1, h * f1, h * e1, theta, interpolation)
            z2 = _hermite(x2, n2, h * f2, h * e2, theta, interpolation)
            fired = (th[0] <= theta + _SIMULTANEOUS, th[1] <= theta + _SIMULTANEOUS)
            return t + theta * h, (z1, z2), fired
        x1, x2, t = n1, n2, t + h
    return math.inf, (x1, x2), (False, False)


def _hermite(x0: float, x1: float, d0: float, d1: float, th: float, interp: str) -> float:
    """Cubic Hermite (or linear) interpolant on a step, at fraction th in [0, 1]."""
    if interp == "linear":
        return x0 + th * (x1 - x0)
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th * th * (3 - 2 * th)
    h11 = th * th * (th - 1)
    return h00 * x0 + h10 * d0 + h01 * x1 + h11 * d1


def _crossing(x0: float, x1: float, d0: float, d1: float, interp: str) -> float:
    """Fraction of the step where the interpolant crosses 1 (x0 < 1 <= x1)."""
    if interp == "linear" or x1 == x0:
        return (1.0 - x0) / (x1 - x0) if x1 != x0 else 1.0
    lo, hi = 0.0, 1.0
    th = (1.0 - x0) / (x1 - x0)
    for _ in range(60):
        f = _hermite(x0, x1, d0, d1, th, interp) - 1.0
        if f < 0.0:
            lo = th
        else:
            hi = th
        if hi - lo < 1e-15:
            break
        d = 6 * th * (1 - th) * (x1 - x0) + (1 - 4 * th + 3 * th * th) * d0 + th * (3 * th - 2) * d1
        nxt = th - f / d if d != 0.0 else 0.5 * (lo + hi)
        th = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return th


def _event_stream(
    params: Params,
    u: float | tuple[float, float],
    t_end: float,
    method: str,
    order: int,
    dt: float,
    initial: CPGState | None,
    interpolation: str = "hermite",
    root: str = "newton",
) -> Iterator[tuple[float, list[int], tuple[int, int], tuple[float, ...]]]:
    """Yield (time, fired half-centers, active pair before the event, state before reset).

    The generator returns (via StopIteration) nothing; callers stop consuming when done.
    The last item has an empty ``fired`` list and the state at ``t_end``. Plain floats
    throughout: the loop runs once per event.
    """
    a4m, b4m = system_matrices(params, u)
    a4, b4 = a4m.tolist(), b4m.tolist()
    state = initial or default_initial_state(params)
    x = [float(v) for v in state.x]
    i, j = state.indices
    t = 0.0
    lean = method == "analytic" and root == "newton"
    while True:
        sys2 = (a4[i][i], a4[i][j], a4[j][i], a4[j][j], b4[i], b4[j], x[i], x[j])
        horizon = t_end - t
        if method == "rk4":
            tau, y, fired2 = _rk4_segment(sys2, horizon, dt, interpolation)
        else:
            taus = _pair_events_newton(sys2, horizon) if lean else None
            if taus is None:
                taus = []
                for k in (0, 1):  # the second state only matters up to the first's event
                    h = min(horizon, taus[0] + _SIMULTANEOUS) if taus else horizon
                    eq = _event_equation(*sys2, k)
                    if method == "maclaurin":
                        taus.append(event_time_maclaurin(eq, h, order))
                    else:
                        taus.append(event_time_brent(eq, h))
            tau = min(taus)
            fired2 = (taus[0] <= tau + _SIMULTANEOUS, taus[1] <= tau + _SIMULTANEOUS)
            y = _propagate(*sys2, tau if math.isfinite(tau) else horizon)
        x[i], x[j] = y
        if not math.isfinite(tau):
            yield t_end, [], (i, j), tuple(x)
            return
        t += tau
        fired = [h for h, f in zip((i, j), fired2, strict=True) if f]
        yield t, fired, (i, j), tuple(x)
        for h in fired:
            x[h] = 0.0
            x[ANTAGONIST[h]] = 0.0
        if i in fired:
            i = ANTAGONIST[i]
        if j in fired:
            j = ANTAGONIST[j]


def _event_coefficients(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    k: int,
) -> tuple[float, float, float, float, float, float, float, bool]:
    """(s, p, z1, z2, z3, w1, w2, singular) of eq. 4-11 for state k (z nan if singular A)."""
    s = 0.5 * (a11 + a22)
    p = (0.5 * (a11 - a22)) ** 2 + a12 * a21
    det = a11 * a22 - a12 * a21
    v1, v2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2  # dx/dt at 0
    w1, w2 = (v1, (a11 - s) * v1 + a12 * v2) if k == 0 else (v2, a21 * v1 + (a22 - s) * v2)
    if abs(det) <= _SINGULAR_RTOL * max(1.0, abs(a11), abs(a12), abs(a21), abs(a22)) ** 2:
        return s, p, math.nan, math.nan, math.nan, w1, w2, True
    c1 = (a22 * b1 - a12 * b2) / det  # A^{-1} B
    c2 = (a11 * b2 - a21 * b1) / det
    y1, y2 = x1 + c1, x2 + c2
    if k == 0:
        return s, p, y1, (a11 - s) * y1 + a12 * y2, 1.0 + c1, w1, w2, False
    return s, p, y2, a21 * y1 + (a22 - s) * y2, 1.0 + c2, w1, w2, False


def _taylor_guess(
    s: float, p: float, z1: float, z2: float, z3: float, w1: float, w2: float
) -> float:
    """Root of the 2nd-order Taylor polynomial of x_k(t) - 1 at 0 (inf if none)."""
    f0, d, dd = z1 - z3, w1, s * w1 + w2
    disc = d * d - 2.0 * dd * f0
    if disc >= 0.0 and d + math.sqrt(disc) > 0.0:
        return -2.0 * f0 / (d + math.sqrt(disc))
    return -f0 / d if d > 0.0 else math.inf


def _pair_events_newton(sys2: tuple[float, ...], horizon: float) -> list[float] | None:
    """Event times of both active states (the later one only up to the earlier's event).

    The state whose Taylor guess is earlier is solved first, over the whole horizon, so
    that usually only one root is refined per segment. None for singular A.
    """
    e0, e1 = _event_coefficients(*sys2, 0), _event_coefficients(*sys2, 1)
    if e0[7] or e1[7]:  # singular A: no eq. 4-11
        return None
    c = (e0[:7], e1[:7])
    first = 0 if _taylor_guess(*c[0]) <= _taylor_guess(*c[1]) else 1
    taus = [0.0, 0.0]
    taus[first] = _newton_crossing(*c[first], horizon)
    taus[1 - first] = _newton_crossing(*c[1 - first], min(horizon, taus[first] + _SIMULTANEOUS))
    return taus


def simulate(
    params: Params,
    u: float | tuple[float, float] = 1.0,
    t_end: float = 5.0,
    method: str = "analytic",
    order: int = 9,
    dt: float = 1e-3,
    initial: CPGState | None = None,
    interpolation: str = "hermite",
    max_events: int = 100_000,
    root: str = "newton",
) -> Simulation:
    """Reset events (time, half-center) of the CPG driven by u = (u_left, u_right).

    ``root`` selects the analytic method's root finder inside the exact bracket:
    ``"newton"`` (safeguarded, the default) or ``"brent"``.
    """
    _check_method(method, order, dt, interpolation, root)
    if not (t_end > 0.0 and math.isfinite(t_end)):
        raise ValueError(f"t_end: must be a positive finite time in s, got {t_end}")
    events: list[Event] = []
    overlap = 0.0
    t_prev = 0.0
    x_last: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    pair = (initial or default_initial_state(params)).indices
    for t, fired, pair, x_before in _event_stream(
        params, u, t_end, method, order, dt, initial, interpolation, root
    ):
        if pair == (LF, RF):
            overlap += t - t_prev
        t_prev = t
        x_last = x_before
        events.extend(Event(t, HALF_CENTERS[h]) for h in sorted(fired))
        if not fired or len(events) >= max_events:
            break
    i, j = pair
    if events:  # apply the resets of the last event to the reported final state
        last = [HALF_CENTERS.index(e.half_center) for e in events if e.time == events[-1].time]
        x_list = list(x_last)
        for h in last:
            x_list[h] = 0.0
        x_last = tuple(x_list)
        i = ANTAGONIST[i] if i in last else i
        j = ANTAGONIST[j] if j in last else j
    final = CPGState(
        x=tuple(float(v) if k in (i, j) else 0.0 for k, v in enumerate(x_last)),  # type: ignore[arg-type]
        active=(HALF_CENTERS[i], HALF_CENTERS[j]),
    )
    return Simulation(
        events=tuple(events),
        t_end=t_end,
        status="ok" if events else "no_event",
        final_state=final,
        flexor_overlap=overlap,
        method=method,
    )


# ------------------------------------------------------------------------------ step cycle


@dataclass(frozen=True)
class LimbCycle:
    """Swing (flexor active), stance (extensor active) and cycle_duration = their sum, s."""

    swing: float = math.nan
    stance: float = math.nan

    @property
    def cycle_duration(self) -> float:
        return self.swing + self.stance


@dataclass(frozen=True)
class StepCycle:
    """First full step cycle (the seed's iterative algorithm) and the steady-state cycle.

    ``first``: each half-center's first active period that ends in a reset, the two
    initially active ones measured from their initial values (docs/spec.md, section 3.5).
    ``steady``: the last complete swing and following stance per limb once two successive
    cycles agree within ``tol``; ``steady_flexor_overlap`` is the fraction of the steady
    left cycle with both flexors active. ``status``: ``"ok"``, ``"no_event"`` (nothing
    ever reached 1), ``"incomplete"`` (not all four half-centers reset before
    ``max_time``) or ``"not_converged"`` (first cycle fine, no periodic steady state).
    """

    left: LimbCycle
    right: LimbCycle
    steady_left: LimbCycle
    steady_right: LimbCycle
    first_flexor_overlap: float
    steady_flexor_overlap: float
    status: str
    n_events: int
    t_final: float

    def as_row(self) -> dict[str, float | str | int]:
        """Flat dict for tidy tables."""
        row: dict[str, float | str | int] = {}
        for name, c in (
            ("first_left", self.left),
            ("first_right", self.right),
            ("steady_left", self.steady_left),
            ("steady_right", self.steady_right),
        ):
            row |= {
                f"{name}_swing": c.swing,
                f"{name}_stance": c.stance,
                f"{name}_cycle": c.cycle_duration,
            }
        row |= {k: v for k, v in asdict(self).items() if not isinstance(v, dict)}
        return row


def step_cycle(
    params: Params,
    u: float | tuple[float, float] = 1.0,
    method: str = "analytic",
    order: int = 9,
    dt: float = 1e-3,
    initial: CPGState | None = None,
    max_time: float = 60.0,
    tol: float = 1e-6,
    steady: bool = True,
    interpolation: str = "hermite",
    max_events: int = 2000,
    root: str = "newton",
) -> StepCycle:
    """Swing, stance and cycle per limb: first cycle (seed) and steady state (spec section 3.5).

    Stops after ``max_time`` s or ``max_events`` resets, whichever comes first (a limb
    that resets very fast while the other never does would otherwise run for long).
    ``root``: the analytic root finder, as in :func:`simulate`.
    """
    _check_method(method, order, dt, interpolation, root)
    if not (max_time > 0.0 and math.isfinite(max_time)):
        raise ValueError(f"max_time: must be a positive finite time in s, got {max_time}")
    if not tol > 0.0:
        raise ValueError(f"tol: must be positive, got {tol}")
    state = initial or default_initial_state(params)
    started = [math.nan] * 4
    for h in state.indices:
        started[h] = 0.0
    first = [math.nan] * 4
    phases: list[list[tuple[float, float]]] = [[] for _ in range(4)]  # (start, end)
    segments: list[tuple[float, float, bool]] = []
    t_prev, n_events, t_final = 0.0, 0, 0.0
    status = "incomplete"
    first_overlap = math.nan
    steady_l = steady_r = LimbCycle()
    steady_overlap = math.nan
    for t, fired, pair, _ in _event_stream(
        params, u, max_time, method, order, dt, state, interpolation, root
    ):
        segments.append((t_prev, t, pair == (LF, RF)))
        t_prev = t_final = t
        if not fired:
            status = "no_event" if n_events == 0 else status
            break
        if n_events >= max_events:
            break
        for h in fired:
            n_events += 1
            dur = t - started[h]
            if math.isnan(first[h]):
                first[h] = dur
            if started[h] > 0.0:  # complete phase, begun at a reset during the run
                phases[h].append((started[h], t))
            started[h] = math.nan
            started[ANTAGONIST[h]] = t
        if status == "incomplete" and not any(math.isnan(d) for d in first):
            status = "ok"
            first_overlap = _overlap(segments, 0.0, t) / t
            if not steady:
                break
        if status == "ok":
            cyc = [_last_cycles(phases, f, e) for f, e in ((LF, LE), (RF, RE))]
            if all(len(c) == 2 for c in cyc) and all(
                abs(c[1][1] - c[0][1]) <= tol and abs(c[1][2] - c[0][2]) <= tol for c in cyc
            ):
                (_, (s_l, sw_l, st_l)), (_, (_, sw_r, st_r)) = cyc
                steady_l, steady_r = LimbCycle(sw_l, st_l), LimbCycle(sw_r, st_r)
                steady_overlap = _overlap(segments, s_l, s_l + sw_l + st_l) / (sw_l + st_l)
                break
    if status == "ok" and steady and math.isnan(steady_l.swing):
        status = "not_converged"
        cyc = [_last_cycles(phases, f, e) for f, e in ((LF, LE), (RF, RE))]
        if all(cyc):
            steady_l = LimbCycle(cyc[0][-1][1], cyc[0][-1][2])
            steady_r = LimbCycle(cyc[1][-1][1], cyc[1][-1][2])
    return StepCycle(
        left=LimbCycle(first[LF], first[LE]),
        right=LimbCycle(first[RF], first[RE]),
        steady_left=steady_l,
        steady_right=steady_r,
        first_flexor_overlap=first_overlap,
        steady_flexor_overlap=steady_overlap,
        status=status,
        n_events=n_events,
        t_final=t_final,
    )


def _overlap(segments: list[tuple[float, float, bool]], t0: float, t1: float) -> float:
    """Time in [t0, t1] during which both flexors were active."""
    return sum(max(0.0, min(b, t1) - max(a, t0)) for a, b, both in segments if both)


def _last_cycles(
    phases: list[list[tuple[float, float]]], f: int, e: int
) -> list[tuple[float, float, float]]:
    """Up to the last two complete (start, swing, stance) cycles of one limb.

    A cycle is a complete flexor phase followed directly by a complete extensor phase.
    """
    out = []
    stance = {start: end for start, end in phases[e]}
    for start, end in phases[f]:
        if end in stance:
            out.append((start, end - start, stance[end] - end))
    return out[-2:]


# ------------------------------------------------------------------ periodic walking cycle

WALKING_SEQUENCE = ("LF", "RE", "RF", "LE")


@dataclass(frozen=True)
class PeriodicCycle:
    """The periodic walking orbit: a fixed point of the Poincare map at LF activation.

    Section: LF has just become active (value 0) while RE is active at value y. One cycle
    of the walking mode sequence LF, RE, RF, LE maps y to P(y); the orbit is y* = P(y*).
    ``multiplier`` = P'(y*) (|.| < 1: the orbit attracts transients, ``stable``).
    ``flexor_overlap`` is 0 on this sequence by construction. ``status``: ``"ok"`` or
    ``"no_walking_cycle"`` (no fixed point on the walking sequence; durations are nan).
    """

    left: LimbCycle
    right: LimbCycle
    y: float
    multiplier: float
    status: str

    @property
    def stable(self) -> bool:
        return abs(self.multiplier) < 1.0


def _poincare(
    params: Params,
    u: float | tuple[float, float],
    y: float,
    method: str,
    order: int,
    dt: float,
    max_time: float,
) -> tuple[float, tuple[float, float, float, float]] | None:
    """P(y) and (LF reset, RE reset, RF reset, LE reset) times; None off the sequence."""
    state = CPGState((0.0, 0.0, 0.0, y), ("LF", "RE"))
    times: list[float] = []
    for t, fired, pair, x in _event_stream(params, u, max_time, method, order, dt, state):
        if len(fired) != 1:
            return None
        name = HALF_CENTERS[fired[0]]
        if name != WALKING_SEQUENCE[len(times)]:
            return None
        times.append(t)
        if len(times) == 4:
            return float(x[pair[1]]), (times[0], times[1], times[2], times[3])
    return None


def _half_poincare(
    params: CPGParams,
    u: float | tuple[float, float],
    y: float,
    method: str,
    order: int,
    dt: float,
    max_time: float,
) -> tuple[float, tuple[float, float]] | None:
    """Mirror half-map of a symmetric CPG: (0, y) at LF activation -> LE value at RF's.

    By the left/right symmetry of eq. 4-2 the state (LE, RF) = (y', 0) mirrors
    (RE, LF) = (y', 0), so a symmetric walking orbit is a fixed point of this map.
    """
    state = CPGState((0.0, 0.0, 0.0, y), ("LF", "RE"))
    times: list[float] = []
    for t, fired, pair, x in _event_stream(params, u, max_time, method, order, dt, state):
        if len(fired) != 1 or HALF_CENTERS[fired[0]] != WALKING_SEQUENCE[len(times)]:
            return None
        times.append(t)
        if len(times) == 2:
            return float(x[pair[0]]), (times[0], times[1])
    return None


def periodic_cycle(
    params: Params,
    u: float | tuple[float, float] = 1.0,
    method: str = "analytic",
    order: int = 9,
    dt: float = 1e-3,
    y_guess: float | None = None,
    max_time: float = 30.0,
    with_multiplier: bool = True,
) -> PeriodicCycle:
    """Steady walking cycle as the fixed point y* = P(y*) of the Poincare map.

    Secant iteration from ``y_guess`` (default x0e), falling back to a bracket scan plus
    Brent (preferring an attracting fixed point). Symmetric parameters with equal inputs
    use the mirror half-map (half the events per evaluation). Swing and stance of the
    left limb are the LF and LE phases of the cycle from y*; the right limb's swing is the
    RF phase and its stance is the period minus that swing.
    """
    _check_method(method, order, dt, "hermite")
    y_hi = 1.0 - 1e-12
    ul, ur = _inputs(u)
    half = isinstance(params, CPGParams) and ul == ur

    def g(y: float) -> float:
        if half:
            r2 = _half_poincare(params, u, y, method, order, dt, max_time)  # type: ignore[arg-type]
            return math.nan if r2 is None else r2[0] - y
        r = _poincare(params, u, y, method, order, dt, max_time)
        return math.nan if r is None else r[0] - y

    fail = PeriodicCycle(LimbCycle(), LimbCycle(), math.nan, math.nan, "no_walking_cycle")
    y0 = _sides(params)[1].x0e if y_guess is None else y_guess
    y0 = min(max(y0, 0.0), 0.999)
    ys = [y0, min(0.999, y0 + 1e-3)]
    gs = [g(ys[0]), g(ys[1])]
    y_star = math.nan
    for _ in range(30):
        if not all(math.isfinite(v) for v in gs[-2:]) or gs[-1] == gs[-2]:
            break
        y_new = ys[-1] - gs[-1] * (ys[-1] - ys[-2]) / (gs[-1] - gs[-2])
        if not 0.0 <= y_new < y_hi:
            break
        ys.append(y_new)
        gs.append(g(y_new))
        if abs(ys[-1] - ys[-2]) < 1e-13 or gs[-1] == 0.0:
            y_star = y_new
            break
    if not math.isfinite(y_star):
        grid = np.linspace(0.0, 0.999, 21)
        vals = [g(float(v)) for v in grid]
        roots = []
        for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True):
            if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0.0:
                try:
                    roots.append(brentq(g, a, b, xtol=1e-14) if fa != 0.0 else float(a))
                except ValueError:  # nan inside the bracket: the sequence breaks there
                    continue
        if not roots:
            return fail
        slopes = [_slope(g, r) + 1.0 for r in roots]
        stable = [r for r, m in zip(roots, slopes, strict=True) if abs(m) < 1.0]
        y_star = (stable or roots)[0]
    r = _poincare(params, u, y_star, method, order, dt, max_time)
    if r is None:
        return fail
    _, (t_lf, t_re, t_rf, t_le) = r
    period = t_le
    swing_r = t_rf - t_re

    def g_full(y: float) -> float:
        rr = _poincare(params, u, y, method, order, dt, max_time)
        return math.nan if rr is None else rr[0] - y

    mult = _slope(g_full, y_star) + 1.0 if with_multiplier else math.nan
    return PeriodicCycle(
        left=LimbCycle(t_lf, t_le - t_lf),
        right=LimbCycle(swing_r, period - swing_r),
        y=float(y_star),
        multiplier=mult,
        status="ok",
    )


def _slope(g, y: float, h: float = 1e-6) -> float:  # type: ignore[no-untyped-def]
    """Central difference of g at y (one-sided near the ends of [0, 1))."""
    lo, hi = max(0.0, y - h), min(1.0 - 1e-9, y + h)
    return (g(hi) - g(lo)) / (hi - lo)

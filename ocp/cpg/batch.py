"""Vectorized CPG evaluation over many parameter sets (sensitivity analysis, 10^5 sets).

The same closed form (eq. 4-9, 2x2 e^{At}; spec section 3.3), the same exact bracketing
between analytic extrema of x_k(t) (see ``ocp.cpg.EventEquation.critical_times``) and the
same switching semantics as :func:`ocp.cpg.step_cycle`, run in lockstep over rows with
numpy. Roots are refined with a bracketed Newton iteration (bisection fallback) instead
of scalar Brent; rows the vector path cannot bracket (more than ``_MAX_EXTREMA``
oscillation extrema inside the horizon) are recomputed by the scalar solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.cpg.oscillator import (
    ANTAGONIST,
    PARAM_NAMES,
    CPGParams,
    UncoupledCPGParams,
    _event_equation,
    event_time_brent,
)

_MAX_EXTREMA = 4
_SINGULAR_RTOL = 1e-10
N_PARAMS = len(PARAM_NAMES)


def params_matrix(params: np.ndarray) -> np.ndarray:
    """(N, 22) left-then-right parameters from (N, 11) symmetric or (N, 22) uncoupled rows."""
    p = np.atleast_2d(np.asarray(params, dtype=float))
    if p.shape[1] == N_PARAMS:
        return np.concatenate([p, p], axis=1)
    if p.shape[1] == 2 * N_PARAMS:
        return p
    raise ValueError(f"params: expected rows of {N_PARAMS} or {2 * N_PARAMS} values, got {p.shape}")


def system_matrices_batch(
    params: np.ndarray, u_left: np.ndarray | float, u_right: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """A (N, 4, 4) and B (N, 4) of eq. 4-1/4-2 per row (rff = 0, walking)."""
    p = params_matrix(params)
    n = p.shape[0]
    ix = {name: k for k, name in enumerate(PARAM_NAMES)}
    ul = np.broadcast_to(np.asarray(u_left, dtype=float), (n,))
    ur = np.broadcast_to(np.asarray(u_right, dtype=float), (n,))
    a = np.zeros((n, 4, 4))
    b = np.zeros((n, 4))
    for off, (f, e, cf, ce), u in ((0, (0, 1, 2, 3), ul), (N_PARAMS, (2, 3, 0, 1), ur)):
        g = {name: p[:, off + k] for name, k in ix.items()}
        a[:, f, f], a[:, e, e] = g["glf"], g["gle"]
        a[:, f, ce], a[:, e, cf], a[:, e, ce] = g["ref"], g["rfe"], g["ree"]
        b[:, f] = g["u0f"] + g["guf"] * u
        b[:, e] = g["u0e"] + g["gue"] * u
    return a, b


def _ecs(s: np.ndarray, p: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e^{st} C, e^{st} S) for real p = q^2 of any sign, vectorized (docs/spec.md, section 3.3)."""
    q = np.sqrt(np.abs(p))
    qt = q * t
    e = np.exp(np.minimum(s * t, 700.0))
    pos, neg = p > 0.0, p < 0.0
    qs = np.where(q > 0.0, q, 1.0)
    small = qt < 1.0
    ep = np.exp(np.minimum((s + q) * t, 700.0))
    em = np.exp(np.minimum((s - q) * t, 700.0))
    c_pos = np.where(small, e * np.cosh(np.minimum(qt, 1.0)), 0.5 * (ep + em))
    s_pos = np.where(small, e * np.sinh(np.minimum(qt, 1.0)) / qs, (ep - em) / (2.0 * qs))
    c = np.where(pos, c_pos, np.where(neg, e * np.cos(qt), e))
    sh = np.where(pos, s_pos, np.where(neg, e * np.sin(qt) / qs, e * t))
    return c, sh


@dataclass
class _Eq:
    """Vectorized eq. 4-11 for one state of the active pair (see ocp.cpg.EventEquation)."""

    z1: np.ndarray
    z2: np.ndarray
    z3: np.ndarray
    s: np.ndarray
    p: np.ndarray
    w1: np.ndarray
    w2: np.ndarray
    singular: np.ndarray
    sys: tuple[np.ndarray, ...]
    k: int

    def residual(self, t: np.ndarray) -> np.ndarray:
        ec, es = _ecs(self.s, self.p, t)
        reg = self.z1 * ec + self.z2 * es - self.z3
        if not self.singular.any():
            return reg
        return np.where(self.singular, _propagate(*self.sys, t)[self.k] - 1.0, reg)

    def derivative(self, t: np.ndarray) -> np.ndarray:
        ec, es = _ecs(self.s, self.p, t)
        return self.w1 * ec + self.w2 * es


def _spectral_offsets(
    a11: np.ndarray,
    a12: np.ndarray,
    a21: np.ndarray,
    a22: np.ndarray,
    b1: np.ndarray,
    b2: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """s, q^2 (eq. 4-10), the singular-A mask and c = A^{-1} B (1 where A is singular)."""
    s = 0.5 * (a11 + a22)
    p = (0.5 * (a11 - a22)) ** 2 + a12 * a21
    det = a11 * a22 - a12 * a21
    scale = np.maximum.reduce([np.ones_like(a11), abs(a11), abs(a12), abs(a21), abs(a22)]) ** 2
    singular = np.abs(det) <= _SINGULAR_RTOL * scale
    d = np.where(singular, 1.0, det)
    c1 = (a22 * b1 - a12 * b2) / d
    c2 = (a11 * b2 - a21 * b1) / d
    return s, p, singular, c1, c2


def _equation(sys: tuple[np.ndarray, ...], k: int) -> _Eq:
    a11, a12, a21, a22, b1, b2, x1, x2 = sys
    s, p, singular, c1, c2 = _spectral_offsets(a11, a12, a21, a22, b1, b2)
    y1, y2 = x1 + c1, x2 + c2
    v1, v2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2
    if k == 0:
        z = (y1, (a11 - s) * y1 + a12 * y2, 1.0 + c1)
        w = (v1, (a11 - s) * v1 + a12 * v2)
    else:
        z = (y2, a21 * y1 + (a22 - s) * y2, 1.0 + c2)
        w = (v2, a21 * v1 + (a22 - s) * v2)
    return _Eq(z[0], z[1], z[2], s, p, w[0], w[1], singular, sys, k)


def _propagate(
    a11: np.ndarray,
    a12: np.ndarray,
    a21: np.ndarray,
    a22: np.ndarray,
    b1: np.ndarray,
    b2: np.ndarray,
    x1: np.ndarray,
    x2: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized closed form x(t) (eq. 4-9), singular A through int e^{A tau} d tau."""
    s, p, singular, c1, c2 = _spectral_offsets(a11, a12, a21, a22, b1, b2)
    w1, w2 = x1 + c1, x2 + c2
    ec, es = _ecs(s, p, t)
    r1 = ec * w1 + es * ((a11 - s) * w1 + a12 * w2) - c1
    r2 = ec * w2 + es * (a21 * w1 + (a22 - s) * w2) - c2
    if singular.any():
        small = np.abs(s) * t < 1e-6
        s2 = np.where(small, 1.0, 2.0 * s)
        e = np.expm1(np.minimum(s2 * t, 700.0)) / s2
        psi0 = np.where(small, t + 0.5 * s * t * t, 0.5 * (e + t))
        psi1 = np.where(small, 0.5 * t * t + s * t**3 / 3.0, (e - t) / s2)
        v1, v2 = a11 * x1 + a12 * x2 + b1, a21 * x1 + a22 * x2 + b2
        q1 = x1 + psi0 * v1 + psi1 * ((a11 - s) * v1 + a12 * v2)
        q2 = x2 + psi0 * v2 + psi1 * (a21 * v1 + (a22 - s) * v2)
        r1, r2 = np.where(singular, q1, r1), np.where(singular, q2, r2)
    return r1, r2


def _critical(eq: _Eq, horizon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, _MAX_EXTREMA) sorted extrema of x_k in (0, horizon) (inf-padded), overflow flag."""
    n = eq.s.shape[0]
    out = np.full((n, _MAX_EXTREMA), np.inf)
    q = np.sqrt(np.abs(eq.p))
    with np.errstate(divide="ignore", invalid="ignore"):
        w2s = np.where(eq.w2 != 0.0, eq.w2, np.nan)
        r = -eq.w1 * q / w2s
        t_pos = np.where(np.abs(r) < 1.0, np.arctanh(np.clip(r, -1 + 1e-16, 1 - 1e-16)) / q, np.inf)
        t_zero = -eq.w1 / w2s
        theta = np.mod(np.arctan2(-eq.w1 * q, eq.w2), np.pi)
        qn = np.where(q > 0.0, q, np.nan)
    pos, neg = eq.p > 0.0, eq.p < 0.0
    single = np.where(pos, t_pos, t_zero)
    out[:, 0] = np.where(neg, np.inf, single)
    for m in range(_MAX_EXTREMA):
        tm = (theta + m * np.pi) / qn
        out[:, m] = np.where(neg, tm, out[:, m])
    out = np.where(np.isfinite(out) & (out > 0.0) & (out < horizon[:, None]), out, np.inf)
    out.sort(axis=1)
    overflow = neg & ((theta + _MAX_EXTREMA * np.pi) / np.where(neg, q, 1.0) < horizon)
    return out, overflow


def event_times_batch(sys: tuple[np.ndarray, ...], k: int, horizon: np.ndarray) -> np.ndarray:
    """Vectorized smallest t in (0, horizon] with x_k(t) = 1 from below; inf when none."""
    eq = _equation(sys, k)
    n = horizon.shape[0]
    crit, overflow = _critical(eq, horizon)
    nodes = np.concatenate([np.zeros((n, 1)), crit, horizon[:, None]], axis=1)
    nodes = np.minimum(nodes, horizon[:, None])
    f = np.stack([eq.residual(nodes[:, c]) for c in range(nodes.shape[1])], axis=1)
    up = (f[:, :-1] < 0.0) & (f[:, 1:] >= 0.0) & (nodes[:, 1:] > nodes[:, :-1])
    has = up.any(axis=1)
    first = np.argmax(up, axis=1)
    rows = np.arange(n)
    lo, hi = nodes[rows, first], nodes[rows, first + 1]
    flo = f[rows, first]
    with np.errstate(divide="ignore", invalid="ignore"):  # regula-falsi start; guarded below
        t = np.where(has, hi - (hi - lo) * f[rows, first + 1] / (f[rows, first + 1] - flo), np.inf)
    t = np.where(has & ~np.isfinite(t), 0.5 * (lo + hi), t)
    active = has.copy()
    for _ in range(60):
        if not active.any():
            break
        ft = eq.residual(np.where(active, t, 0.0))
        neg_side = ft < 0.0
        lo = np.where(active & neg_side, t, lo)
        hi = np.where(active & ~neg_side, t, hi)
        d = eq.derivative(np.where(active, t, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = t - ft / d
        ok = np.isfinite(newton) & (newton >= lo) & (newton <= hi)
        t_new = np.where(ft == 0.0, t, np.where(ok, newton, 0.5 * (lo + hi)))
        converged = (
            (np.abs(t_new - t) <= 4e-16 * np.maximum(1.0, t)) | (hi - lo <= 1e-15) | (ft == 0.0)
        )
        t = np.where(active, t_new, t)
        active &= ~converged
    t = np.where(has, t, np.inf)
    for r in np.flatnonzero(overflow):  # rare: many oscillations inside the horizon
        args = [float(v[r]) for v in sys]
        t[r] = event_time_brent(_event_equation(*args, k), float(horizon[r]))
    return t


class LimbPhases:
    """Cycle durations of a result with ``swing_left/right`` and ``stance_left/right``."""

    swing_left: np.ndarray
    stance_left: np.ndarray
    swing_right: np.ndarray
    stance_right: np.ndarray

    @property
    def cycle_left(self) -> np.ndarray:
        return self.swing_left + self.stance_left

    @property
    def cycle_right(self) -> np.ndarray:
        return self.swing_right + self.stance_right


@dataclass
class BatchStepCycle(LimbPhases):
    """First-cycle phases per row (seed's algorithm), as arrays of length N.

    ``status``: 0 = ok, 1 = no event ever, 2 = incomplete (not all four half-centers
    reset within ``max_time``/``max_events``).
    """

    swing_left: np.ndarray
    stance_left: np.ndarray
    swing_right: np.ndarray
    stance_right: np.ndarray
    flexor_overlap: np.ndarray
    status: np.ndarray
    n_events: np.ndarray


def step_cycle_batch(
    params: np.ndarray | CPGParams | UncoupledCPGParams,
    u: float | tuple[float, float] | np.ndarray = 1.0,
    max_time: float = 30.0,
    max_events: int = 40,
) -> BatchStepCycle:
    """Vectorized :func:`ocp.cpg.step_cycle` first cycle (``steady=False``) over rows.

    ``params``: (N, 11) symmetric or (N, 22) uncoupled rows (left then right), or one
    parameter object. ``u``: scalar, (u_left, u_right), or an (N,) / (N, 2) array.
    """
    if isinstance(params, CPGParams | UncoupledCPGParams):
        params = params.to_vector()[None, :]
    if not (max_time > 0.0 and np.isfinite(max_time)):
        raise ValueError(f"max_time: must be a positive finite time in s, got {max_time}")
    p = params_matrix(params)
    n = p.shape[0]
    uu = np.asarray(u, dtype=float)
    if uu.ndim == 0:
        ul = ur = np.full(n, float(uu))
    elif uu.ndim == 1 and uu.shape[0] == 2 and n != 2:
        ul, ur = np.full(n, uu[0]), np.full(n, uu[1])
    elif uu.ndim == 1:
        ul = ur = np.broadcast_to(uu, (n,))
    else:
        ul, ur = uu[:, 0], uu[:, 1]
    a4, b4 = system_matrices_batch(p, ul, ur)
    rows = np.arange(n)
    x = np.zeros((n, 4))
    x[:, 0] = p[:, 0]  # LF at x0f (left)
    x[:, 3] = p[:, N_PARAMS + 1]  # RE at x0e (right)
    i = np.zeros(n, dtype=int)
    j = np.full(n, 3)
    t = np.zeros(n)
    started = np.full((n, 4), np.nan)
    started[:, 0] = started[:, 3] = 0.0
    first = np.full((n, 4), np.nan)
    overlap = np.zeros(n)
    n_events = np.zeros(n, dtype=int)
    status = np.full(n, 2)
    live = np.ones(n, dtype=bool)
    antagonist = np.array(ANTAGONIST)
    for _ in range(max_events):
        if not live.any():
            break
        r = rows[live]
        ii, jj = i[r], j[r]
        sys = (
            a4[r, ii, ii],
            a4[r, ii, jj],
            a4[r, jj, ii],
            a4[r, jj, jj],
            b4[r, ii],
            b4[r, jj],
            x[r, ii],
            x[r, jj],
        )
        horizon = max_time - t[r]
        t0 = event_times_batch(sys, 0, horizon)
        t1 = event_times_batch(sys, 1, np.minimum(horizon, t0 + 1e-12))
        tau = np.minimum(t0, t1)
        none = ~np.isfinite(tau)
        status[r[none & (n_events[r] == 0)]] = 1
        live[r[none]] = False
        go = ~none
        r, ii, jj, tau = r[go], ii[go], jj[go], tau[go]
        fire0, fire1 = t0[go] <= tau + 1e-12, t1[go] <= tau + 1e-12
        y1, y2 = _propagate(*(v[go] for v in sys), tau)
        overlap[r] += np.where((ii == 0) & (jj == 2), tau, 0.0)
        t[r] += tau
        x[r, ii], x[r, jj] = y1, y2
        for fire, h in ((fire0, ii), (fire1, jj)):
            rf, hf = r[fire], h[fire]
            dur = t[rf] - started[rf, hf]
            new = np.isnan(first[rf, hf])
            first[rf[new], hf[new]] = dur[new]
            started[rf, hf] = np.nan
            started[rf, antagonist[hf]] = t[rf]
            x[rf, hf] = 0.0
            x[rf, antagonist[hf]] = 0.0
            n_events[rf] += 1
        i[r] = np.where(fire0, antagonist[ii], ii)
        j[r] = np.where(fire1, antagonist[jj], jj)
        complete = ~np.isnan(first[r]).any(axis=1)
        status[r[complete]] = 0
        live[r[complete]] = False
    ok = status == 0
    fo = np.where(ok, overlap / np.where(t > 0, t, 1.0), np.nan)
    first = np.where(ok[:, None], first, np.nan)
    return BatchStepCycle(
        swing_left=first[:, 0],
        stance_left=first[:, 1],
        swing_right=first[:, 2],
        stance_right=first[:, 3],
        flexor_overlap=fo,
        status=status,
        n_events=n_events,
    )


# --------------------------------------------------------- periodic walking orbit (batch)


@dataclass
class BatchPeriodicCycle:
    """Symmetric walking orbit per row: swing, stance (both limbs), y* and ok flag."""

    swing: np.ndarray
    stance: np.ndarray
    y: np.ndarray
    ok: np.ndarray

    @property
    def cycle_duration(self) -> np.ndarray:
        return self.swing + self.stance


def _half_map(
    a4: np.ndarray, b4: np.ndarray, y: np.ndarray, horizon: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mirror half-map of symmetric rows: y -> LE value at the RE reset (ocp.cpg.oscillator)."""
    n = y.shape[0]
    zero = np.zeros(n)
    h = np.full(n, horizon)
    sys1 = (a4[:, 0, 0], a4[:, 0, 3], a4[:, 3, 0], a4[:, 3, 3], b4[:, 0], b4[:, 3], zero, y)
    t_lf = event_times_batch(sys1, 0, h)
    t_re = event_times_batch(sys1, 1, np.minimum(h, np.where(np.isfinite(t_lf), t_lf, 0) + 1e-12))
    ok = np.isfinite(t_lf) & ~np.isfinite(t_re)
    _, y1 = _propagate(*sys1, np.where(ok, t_lf, 0.0))
    sys2 = (
        a4[:, 1, 1],
        a4[:, 1, 3],
        a4[:, 3, 1],
        a4[:, 3, 3],
        b4[:, 1],
        b4[:, 3],
        zero,
        np.where(ok, y1, 0.0),
    )
    t_re2 = event_times_batch(sys2, 1, h)
    t_le = event_times_batch(sys2, 0, np.minimum(h, np.where(np.isfinite(t_re2), t_re2, 0) + 1e-12))
    ok &= np.isfinite(t_re2) & ~np.isfinite(t_le)
    y2, _ = _propagate(*sys2, np.where(ok, t_re2, 0.0))
    ok &= y2 < 1.0
    return np.where(ok, y2, np.nan), t_lf, t_re2


def periodic_cycle_batch(
    params: np.ndarray,
    u: np.ndarray | float,
    horizon: float = 30.0,
    grid: int = 12,
) -> BatchPeriodicCycle:
    """Vectorized :func:`ocp.cpg.periodic_cycle` for symmetric rows (N, 11), equal inputs.

    Fixed point of the mirror half-map: a scan of ``grid`` values of y in [0, 0.999]
    picks the lowest bracket where h(y) - y falls through 0 (an attracting orbit), else
    the lowest sign change; regula falsi (Illinois) refines it to 1e-13.
    """
    p = np.atleast_2d(np.asarray(params, dtype=float))
    if p.shape[1] != N_PARAMS:
        raise ValueError(f"params: expected rows of {N_PARAMS} symmetric values, got {p.shape}")
    n = p.shape[0]
    a4, b4 = system_matrices_batch(p, u, u)
    ys = np.linspace(0.0, 0.999, grid)
    g = np.stack([_half_map(a4, b4, np.full(n, v), horizon)[0] - v for v in ys], axis=1)
    fin = np.isfinite(g[:, :-1]) & np.isfinite(g[:, 1:])
    down = fin & (g[:, :-1] >= 0.0) & (g[:, 1:] < 0.0)
    anyc = fin & (g[:, :-1] * g[:, 1:] <= 0.0)
    pick = np.where(down.any(axis=1), np.argmax(down, axis=1), np.argmax(anyc, axis=1))
    ok = down.any(axis=1) | anyc.any(axis=1)
    rows = np.arange(n)
    a, b = ys[pick], ys[pick + 1]
    fa, fb = g[rows, pick], g[rows, pick + 1]
    side = np.zeros(n, dtype=int)
    active = ok.copy()
    c = a.copy()
    for _ in range(60):
        if not active.any():
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            c_new = np.where(fb != fa, b - fb * (b - a) / (fb - fa), 0.5 * (a + b))
        c_new = np.where(
            np.isfinite(c_new) & (c_new >= np.minimum(a, b)) & (c_new <= np.maximum(a, b)),
            c_new,
            0.5 * (a + b),
        )
        c = np.where(active, c_new, c)
        fc = _half_map(a4, b4, c, horizon)[0] - c
        bad = active & ~np.isfinite(fc)
        ok &= ~bad
        active &= ~bad
        left = active & (fc * fa > 0.0)  # root in [c, b]
        right = active & ~left
        a, fa = np.where(left, c, a), np.where(left, fc, fa)
        b, fb = np.where(right, c, b), np.where(right, fc, fb)
        # Illinois: halve the stale end's value when the same side moves twice
        fb = np.where(left & (side == 1), 0.5 * fb, fb)
        fa = np.where(right & (side == -1), 0.5 * fa, fa)
        side = np.where(left, 1, np.where(right, -1, side))
        done = (np.abs(b - a) < 1e-13) | (np.abs(fc) < 1e-15)
        active &= ~done
    y = np.where(ok, c, np.nan)
    _, t1, t2 = _half_map(a4, b4, np.where(ok, y, 0.0), horizon)
    ok &= np.isfinite(t1) & np.isfinite(t2)
    swing = np.where(ok, t1, np.nan)
    with np.errstate(invalid="ignore"):  # inf - inf on rows without an orbit
        stance = np.where(ok, 2.0 * (t1 + t2) - t1, np.nan)
    return BatchPeriodicCycle(swing, stance, y, ok)

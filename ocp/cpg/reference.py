"""High-precision reference of the CPG's first step cycle (precision study, seed Fig. 4-3).

Independent of the closed form of ``ocp.cpg.oscillator`` (eq. 4-9/4-11): between events the active
pair obeys dx/dt = A x + B (eq. 4-10), written as the augmented 3x3 system
d[x; 1]/dt = [[A, B], [0, 0]] [x; 1], whose matrix exponential is computed in decimal
arithmetic with ``digits`` significant digits (Taylor series with scaling and squaring).
Each event time is refined by Newton's method on x_k(t) = 1 (dx_k/dt = (A x + B)_k) at
that precision, and the states are reset exactly (docs/spec.md, section 3.2).

The *order* of the events (which half-center resets next) is taken from a
double-precision analytic simulation; the tests check that order against an independent
DOP853 simulation. Only the times are refined here, so the reference measures how many
digits each solver gets right, not whether it finds the right event.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

from ocp.cpg.oscillator import (
    ANTAGONIST,
    CPGState,
    Params,
    default_initial_state,
    simulate,
    step_cycle,
    system_matrices,
)

Matrix = list[list[Decimal]]


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    n = len(a)
    return [
        [sum((a[i][k] * b[k][j] for k in range(n)), Decimal(0)) for j in range(n)] for i in range(n)
    ]


def expm_decimal(m: Matrix, digits: int) -> Matrix:
    """e^M by Taylor series with scaling and squaring, to about ``digits`` digits."""
    n = len(m)
    norm = max(sum(abs(v) for v in row) for row in m)
    squarings = max(0, math.ceil(math.log2(float(norm) / 0.25))) if norm > 0 else 0
    scale = Decimal(2) ** squarings
    a = [[v / scale for v in row] for row in m]
    result = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    tiny = Decimal(10) ** (-(digits + 5))
    for k in range(1, 200):
        term = [[v / k for v in row] for row in _matmul(term, a)]
        result = [
            [r + t for r, t in zip(rr, tr, strict=True)]
            for rr, tr in zip(result, term, strict=True)
        ]
        if max(abs(v) for row in term for v in row) < tiny:
            break
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


def _flow(a: Matrix, b: list[Decimal], x0: list[Decimal], t: Decimal, digits: int) -> list[Decimal]:
    """x(t) of dx/dt = A x + B from x0 through the augmented matrix exponential."""
    m = [
        [a[0][0] * t, a[0][1] * t, b[0] * t],
        [a[1][0] * t, a[1][1] * t, b[1] * t],
        [Decimal(0)] * 3,
    ]
    e = expm_decimal(m, digits)
    return [e[r][0] * x0[0] + e[r][1] * x0[1] + e[r][2] for r in (0, 1)]


def _refine(
    a: Matrix, b: list[Decimal], x0: list[Decimal], k: int, t: Decimal, digits: int
) -> tuple[Decimal, list[Decimal]]:
    """Newton on x_k(t) = 1 from the double-precision guess t; returns (t, x(t))."""
    tol = Decimal(10) ** (-(digits - 5))
    for _ in range(30):
        x = _flow(a, b, x0, t, digits)
        rate = a[k][0] * x[0] + a[k][1] * x[1] + b[k]
        step = (x[k] - 1) / rate
        t -= step
        if abs(step) < tol:
            break
    return t, _flow(a, b, x0, t, digits)


def reference_first_cycle(
    params: Params,
    u: float | tuple[float, float],
    digits: int = 40,
    initial: CPGState | None = None,
) -> tuple[float, float, float, float]:
    """(swing_left, stance_left, swing_right, stance_right) of the seed's first cycle.

    Same definition as ``ocp.cpg.step_cycle(steady=False)``; nan durations (and a
    ``ValueError`` naming ``params``) when the first cycle does not complete.
    """
    first_cycle = step_cycle(params, u, steady=False, initial=initial)
    if first_cycle.status != "ok":
        raise ValueError(f"params: no complete first step cycle ({first_cycle.status})")
    sim = simulate(params, u, t_end=first_cycle.t_final * (1 + 1e-9) + 1e-9, initial=initial)
    a4, b4 = system_matrices(params, u)
    state = initial or default_initial_state(params)
    with localcontext() as ctx:
        ctx.prec = digits + 10
        big_a = [[Decimal(float(v)) for v in row] for row in a4]
        big_b = [Decimal(float(v)) for v in b4]
        x = [Decimal(float(v)) for v in state.x]
        i, j = state.indices
        t = Decimal(0)
        started: list[Decimal | None] = [None] * 4
        started[i] = started[j] = Decimal(0)
        first: list[Decimal | None] = [None] * 4
        events = list(sim.events)
        t_prev_double = 0.0
        while events and any(f is None for f in first):
            ev = events.pop(0)
            if events and events[0].time - ev.time < 1e-12:
                raise ValueError("params: simultaneous resets are not covered by the reference")
            h = ("LF", "LE", "RF", "RE").index(ev.half_center)
            if h not in (i, j):
                raise ValueError(f"params: event {ev.half_center} of an inactive half-center")
            k = 0 if h == i else 1
            a = [[big_a[i][i], big_a[i][j]], [big_a[j][i], big_a[j][j]]]
            b = [big_b[i], big_b[j]]
            tau, y = _refine(a, b, [x[i], x[j]], k, Decimal(ev.time - t_prev_double), digits)
            t_prev_double = ev.time
            t += tau
            x[i], x[j] = y
            if first[h] is None:
                first[h] = t - started[h]  # type: ignore[operator]
            started[h] = None
            started[ANTAGONIST[h]] = t
            x[h] = Decimal(0)
            x[ANTAGONIST[h]] = Decimal(0)
            if h == i:
                i = ANTAGONIST[i]
            else:
                j = ANTAGONIST[j]
        durations = [float(f) if f is not None else math.nan for f in first]
    return durations[0], durations[1], durations[2], durations[3]

"""The CPG fit as a CasADi NLP: the periodic walking cycle of a fixed mode sequence.

The cost is Jc of eq. 4-4 (``ocp.cpg.cost``). The NLP (:func:`cpg_fit_nlp`) declares the
symmetric periodic walking cycle of a fixed mode sequence: (LF, RE) until LF resets, then
(LE, RE) until RE resets, then the mirror image. Per input its variables are the two
segment durations and two states; the threshold conditions x = 1 (closed form, eq.
4-9/4-11) and the mirror periodicity are equality constraints. With this sequence
O = C = 0 by construction, so the objective is k1 H + k2 M; every optimum must be
validated by simulation (``validate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp.cpg.cost import (
    FIT_NAMES,
    V_RANGE,
    CostParts,
    CostWeights,
    cost_from_gait,
    fit_bounds,
    params_from_fit_vector,
    simulate_gait,
)
from ocp.cpg.oscillator import CPGParams, CPGState, periodic_cycle, propagate2, simulate
from ocp.cpg.phenomenology import FIT_INPUTS
from problems.nlp import NonlinearProgram

#: fractions of each segment where the NLP requires the non-switching state below 1
INTERIOR = (0.25, 0.5, 0.75)


# ---------------------------------------------------------------------------- CasADi NLP


def _ca_propagate(a11, a12, a21, a22, b1, b2, x1, x2, t):  # type: ignore[no-untyped-def]
    """Closed form x(t) of the 2x2 system as CasADi expressions (eq. 4-9, spec section 3.3)."""
    s = 0.5 * (a11 + a22)
    p = (0.5 * (a11 - a22)) ** 2 + a12 * a21
    eps = 1e-12
    qp = ca.sqrt(ca.fmax(p, eps))
    qn = ca.sqrt(ca.fmax(-p, eps))
    c = ca.if_else(p > 0, ca.cosh(qp * t), ca.cos(qn * t))
    sh = ca.if_else(p > 0, ca.sinh(qp * t) / qp, ca.sin(qn * t) / qn)
    det = a11 * a22 - a12 * a21
    c1 = (a22 * b1 - a12 * b2) / det
    c2 = (a11 * b2 - a21 * b1) / det
    w1, w2 = x1 + c1, x2 + c2
    e = ca.exp(s * t)
    y1 = e * (c * w1 + sh * ((a11 - s) * w1 + a12 * w2)) - c1
    y2 = e * (c * w2 + sh * (a21 * w1 + (a22 - s) * w2)) - c2
    return y1, y2


@dataclass
class CPGFitNLP:
    """The declared NLP plus what is needed to read and validate its solutions."""

    program: NonlinearProgram
    inputs: np.ndarray
    weights: CostWeights
    base: CPGParams

    def params(self, x: np.ndarray) -> CPGParams:
        """CPG parameters of a solution vector."""
        return params_from_fit_vector(self.program.unpack(x)["theta"], self.base)

    def start(self, params: CPGParams) -> np.ndarray:
        """Initial guess from ``params``: simulated cycles, else generic walking values."""
        guess = self.initial_guess(params)
        if guess is not None:
            return guess
        theta = np.array([getattr(params, n) for n in FIT_NAMES])
        return np.concatenate([theta, np.tile([0.25, 0.15, 0.3, 0.5], self.inputs.size)])

    def initial_guess(self, params: CPGParams) -> np.ndarray | None:
        """x0 consistent with ``params``: event times and states from the simulator."""
        theta = np.array([getattr(params, n) for n in FIT_NAMES])
        blocks = [theta]
        for u in self.inputs:
            cyc = periodic_cycle(params, float(u), with_multiplier=False)
            if cyc.status != "ok":
                return None
            a, _ = _segment_states(params, float(u), cyc.y, cyc.left.swing)
            t2 = 0.5 * cyc.left.cycle_duration - cyc.left.swing
            blocks.append(np.array([cyc.left.swing, t2, cyc.y, a]))
        return np.concatenate(blocks)


def _segment_states(params: CPGParams, u: float, y: float, t1: float) -> tuple[float, float]:
    """(LF, RE) at the end of the swing segment of the walking cycle from (0, y)."""
    a = np.array([[params.glf, params.ref], [params.rfe, params.gle]])
    b = np.array([params.u0f + params.guf * u, params.u0e + params.gue * u])
    lf, re = propagate2(a, b, np.array([0.0, y]), t1)
    return float(re), float(lf)


def cpg_fit_nlp(
    inputs: np.ndarray | None = None,
    weights: CostWeights | None = None,
    base: CPGParams | None = None,
    x0: CPGParams | None = None,
    max_multiplier: float | None = None,
) -> CPGFitNLP:
    """Declare the periodic-walking fit as a :class:`problems.nlp.NonlinearProgram`.

    Variables: theta (``FIT_NAMES``), then per input (tau1, tau2, y, y1): tau1 = swing
    (LF from 0 to 1 with RE from y to y1), tau2 = double stance (RE from y1 to 1 with LE
    from 0 to y, the mirror periodicity). Constraints (all equalities, per input):
    x_LF(tau1) = 1, x_RE(tau1) = y1, x_RE(tau2) = 1, x_LE(tau2) = y.
    Inequalities: the non-switching state stays below 1 at ``INTERIOR`` points of each
    segment. With ``max_multiplier`` every orbit must attract: the Poincare multiplier
    P'(y*) = h'(y*)^2 of the mirror half-map h (implicit-function derivative of the
    threshold conditions) is bounded by it.
    """
    u_all = FIT_INPUTS if inputs is None else np.asarray(inputs, dtype=float)
    w = weights or CostWeights()
    base = base or CPGParams.from_seed_table()
    start = x0 or base
    theta = ca.SX.sym("theta", len(FIT_NAMES))
    th = dict(zip(FIT_NAMES, ca.vertsplit(theta), strict=True))
    xs, g, h_terms, speeds, path, stab = [theta], [], [], [], [], []
    lbx = list(fit_bounds()[0])
    ubx = list(fit_bounds()[1])
    for k, u in enumerate(u_all):
        v = ca.SX.sym(f"cycle_{k}", 4)
        tau1, tau2, y, y1 = ca.vertsplit(v)
        xs.append(v)
        lbx += [0.02, 0.0, 0.0, 0.0]
        ubx += [3.0, 3.0, 0.999, 0.999]
        bf = th["u0f"] + th["guf"] * u
        be = th["u0e"] + th["gue"] * u
        # segment 1: (LF, RE) from (0, y); A = [[glf, ref], [rfe, gle]]
        lf1, re1 = _ca_propagate(th["glf"], th["ref"], th["rfe"], th["gle"], bf, be, 0.0, y, tau1)
        # segment 2: (LE, RE) from (0, y1); A = [[gle, ree], [ree, gle]]
        le2, re2 = _ca_propagate(th["gle"], th["ree"], th["ree"], th["gle"], be, be, 0.0, y1, tau2)
        g += [lf1 - 1.0, re1 - y1, re2 - 1.0, le2 - y]
        if max_multiplier is not None:  # h'(y) by the implicit function theorem
            dtau1 = -ca.jacobian(lf1, y) / ca.jacobian(lf1, tau1)
            dy1 = ca.jacobian(re1, y) + ca.jacobian(re1, tau1) * dtau1
            dtau2 = -ca.jacobian(re2, y1) / ca.jacobian(re2, tau2)
            dy2 = ca.jacobian(le2, y1) + ca.jacobian(le2, tau2) * dtau2
            stab.append((dy2 * dy1) ** 2)
        for frac in INTERIOR:  # the other active state stays below 1 inside each segment
            _, re_i = _ca_propagate(
                th["glf"], th["ref"], th["rfe"], th["gle"], bf, be, 0.0, y, frac * tau1
            )
            le_i, _ = _ca_propagate(
                th["gle"], th["ree"], th["ree"], th["gle"], be, be, 0.0, y1, frac * tau2
            )
            path += [re_i, le_i]
        swing = tau1
        tc = 2.0 * (tau1 + tau2)
        stance = tc - swing
        sw_h = 0.168 + 0.0938 * tc
        st_h = -0.168 + 0.9062 * tc
        hk = ((swing - sw_h) / sw_h) ** 2 + ((stance - st_h) / st_h) ** 2
        h_terms.append(hk / (1.0 + hk))
        speeds.append((1.84 * tc) ** -1.68)
    H = ca.sum1(ca.vertcat(*h_terms)) / len(h_terms)
    vmin, vmax = speeds[int(np.argmin(u_all))], speeds[int(np.argmax(u_all))]
    m = ((vmin - V_RANGE[0]) ** 2 + (vmax - V_RANGE[1]) ** 2) / (V_RANGE[1] - V_RANGE[0]) ** 2
    M = m / (1.0 + m)
    f = w.k1 * H + w.k2 * M
    x = ca.vertcat(*xs)
    names = {"theta": slice(0, len(FIT_NAMES))}
    for k in range(len(u_all)):
        off = len(FIT_NAMES) + 4 * k
        names[f"cycle_{k}"] = slice(off, off + 4)
    gg = ca.vertcat(*g, *path, *stab)
    n_eq = len(g)
    program = NonlinearProgram(
        x=x,
        f=f,
        g=gg,
        lbx=np.array(lbx),
        ubx=np.array(ubx),
        lbg=np.r_[np.zeros(n_eq), np.full(len(path) + len(stab), -np.inf)],
        ubg=np.r_[
            np.zeros(n_eq), np.full(len(path), 0.999), np.full(len(stab), max_multiplier or 0.0)
        ],
        x0=np.zeros(x.numel()),
        variable_names=names,
    )
    fit = CPGFitNLP(program, u_all, w, base)
    guess = fit.initial_guess(start)
    if guess is not None:
        program.x0 = guess
    return fit


@dataclass
class Validation:
    """An NLP optimum checked by the event simulator.

    ``walking_sequence``: from each input's NLP state (0, y) the simulator really produces
    LF, RE, RF, LE at the NLP's event times (``max_event_time_error``).
    ``cost``: Jc recomputed from the simulated steady cycles (fixed-point search started
    at the NLP's y). ``multipliers``: Poincare multipliers of the orbits (|.| < 1: the
    orbit attracts transients).
    """

    walking_sequence: bool
    cost: CostParts
    nlp_objective: float
    max_event_time_error: float
    multipliers: np.ndarray

    @property
    def valid(self) -> bool:
        return self.walking_sequence and self.max_event_time_error < 1e-6

    @property
    def stable(self) -> bool:
        return bool(np.all(np.abs(self.multipliers) < 1.0))


def validate(fit: CPGFitNLP, x: np.ndarray, objective: float) -> Validation:
    """Replay the optimum's mode sequence and recompute Jc with the simulator (spec section 3.8)."""
    params = fit.params(x)
    blocks = fit.program.unpack(x)
    err, walking = 0.0, True
    ys = np.zeros(fit.inputs.size)
    mults = np.full(fit.inputs.size, np.nan)
    for k, u in enumerate(fit.inputs):
        tau1, tau2, y, _ = (float(v) for v in blocks[f"cycle_{k}"])
        ys[k] = y
        sim = simulate(
            params,
            float(u),
            t_end=2.0 * (tau1 + tau2) * (1.0 + 1e-6) + 1e-9,
            initial=CPGState((0.0, 0.0, 0.0, min(y, 0.999)), ("LF", "RE")),
        )
        names = [e.half_center for e in sim.events[:4]]
        if names != ["LF", "RE", "RF", "LE"]:
            walking = False
            continue
        want = np.array([tau1, tau1 + tau2, 2 * tau1 + tau2, 2 * (tau1 + tau2)])
        err = max(err, float(np.max(np.abs(sim.times()[:4] - want))))
        mults[k] = periodic_cycle(params, float(u), y_guess=y).multiplier
    gait = simulate_gait(params, fit.inputs, y_guess=ys)
    return Validation(
        walking, cost_from_gait(gait, fit.weights), objective, err if walking else math.nan, mults
    )


__all__ = ["INTERIOR", "CPGFitNLP", "Validation", "cpg_fit_nlp", "validate"]

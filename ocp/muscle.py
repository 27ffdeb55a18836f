"""Muscle physics: Hill-type force (eq. 3-2 to 3-5) and excitation-contraction coupling
(eq. 3-1, 3-8; spec sections 2.1, 2.2), written once for numpy arrays and CasADi expressions alike.

Each formula is plain arithmetic plus three primitives (``tanh``, ``exp``, a branch), which
``_ops`` picks from numpy or CasADi by the type of the argument, so the same function
builds a float array or a symbolic expression.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

ACTIVATION_TIME = 0.010  # t_a (s), eq. 3-1
DEACTIVATION_TIME = 0.020  # t_d (s), eq. 3-1
FV_SLOPE = 0.2125  # tanh(0.2125 Ldot/LR), eq. 3-4
FV_LENGTHENING_GAIN = 0.8

_NUMPY = SimpleNamespace(
    tanh=np.tanh,
    exp=np.exp,
    where=np.where,
    maximum=np.maximum,
    minimum=np.minimum,
)
_CASADI = SimpleNamespace(
    tanh=ca.tanh,
    exp=ca.exp,
    where=ca.if_else,
    maximum=ca.fmax,
    minimum=ca.fmin,
)


def _ops(*args: Any) -> SimpleNamespace:
    """numpy primitives, or CasADi's when any argument is symbolic."""
    symbolic = any(isinstance(a, (ca.SX, ca.MX, ca.DM)) for a in args)
    return _CASADI if symbolic else _NUMPY


def normalized_length(length, l_min, l_max):
    """Ln = (L - Lmin)/(Lmax - Lmin) (eq. 3-3)."""
    return (length - l_min) / (l_max - l_min)


def force_length(length, l_min, l_max):
    """FL = 2.5 Ln - 1.25 Ln^2, the ascending limb (eq. 3-3), floored at 0 (no pushing)."""
    ln = normalized_length(length, l_min, l_max)
    return _ops(length).maximum(2.5 * ln - 1.25 * ln * ln, 0.0)


def force_velocity(length_rate, l_rest):
    """FV = 1 + tanh(0.2125 Ldot/LR) when shortening, 1 + 0.8 tanh(...) when lengthening (eq. 3-4).

    ``l_rest`` is LR = (Lmax + Lmin)/2. FV < 1 for Ldot < 0 (shortening).
    """
    ops = _ops(length_rate)
    s = ops.tanh(FV_SLOPE * length_rate / l_rest)
    return 1.0 + ops.where(length_rate <= 0, s, FV_LENGTHENING_GAIN * s)


def force_passive(length, l_pass, l_min, l_max):
    """FP = (exp(2 (L - Lpass)/(Lmax - Lmin)) - 1)/(e - 1) for L > Lpass, else 0 (eq. 3-5)."""
    ops = _ops(length)
    stretch = ops.maximum(length - l_pass, 0.0)
    return (ops.exp(2.0 * stretch / (l_max - l_min)) - 1.0) / (math.e - 1.0)


def muscle_force(activation, length, length_rate, params):
    """F = Fmax FL FV a + Fpass FP (eq. 3-2); ``params`` is a ``MuscleParameters``."""
    active = (
        params.f_max
        * force_length(length, params.l_min, params.l_max)
        * force_velocity(length_rate, params.l_rest)
    )
    passive = params.f_pass * force_passive(length, params.l_pass, params.l_min, params.l_max)
    return active * activation + passive


def generalized_force(moment_arms, force):
    """tau = -(dL/dq)^T F (spec section 0.3), moment_arms (n_muscles, n_dofs), F (n_muscles,)."""
    if isinstance(moment_arms, (ca.SX, ca.MX, ca.DM)) or isinstance(force, (ca.SX, ca.MX)):
        return -ca.mtimes(moment_arms.T, force)
    return -np.einsum("...md,...m->...d", moment_arms, force)


def _ecc_time_scale(activation):
    return 0.5 + 1.5 * activation


def activation_rate(excitation, activation, smoothing: float | None = None):
    """da/dt of excitation-contraction coupling (eq. 3-1).

    da/dt = (u - a)/(t_a (0.5 + 1.5 a)) if u > a, (u - a)(0.5 + 1.5 a)/t_d otherwise.
    With ``smoothing = b`` the branches are blended by w = (1 + tanh(b (u - a)))/2, the
    smooth form for gradient-based optimisation (both branches vanish at u = a).
    """
    ops = _ops(excitation, activation)
    scale = _ecc_time_scale(activation)
    diff = excitation - activation
    rising = diff / (ACTIVATION_TIME * scale)
    falling = diff * scale / DEACTIVATION_TIME
    if smoothing is None:
        return ops.where(diff > 0, rising, falling)
    w = 0.5 * (1.0 + ops.tanh(smoothing * diff))
    return w * rising + (1.0 - w) * falling


def excitation_from_activation(activation, activation_rate_value):
    """The analytic inverse of eq. 3-1 (eq. 3-8), unclipped.

    u = a + adot t_a (0.5 + 1.5 a) if adot > 0, u = a + adot t_d/(0.5 + 1.5 a) otherwise.
    """
    ops = _ops(activation, activation_rate_value)
    scale = _ecc_time_scale(activation)
    return activation + ops.where(
        activation_rate_value > 0,
        activation_rate_value * ACTIVATION_TIME * scale,
        activation_rate_value * DEACTIVATION_TIME / scale,
    )


def clip_excitation(excitation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip u to [0, 1]; also return the mask of clipped samples (unreachable a(t))."""
    excitation = np.asarray(excitation, dtype=float)
    clipped = (excitation < 0.0) | (excitation > 1.0)
    return np.clip(excitation, 0.0, 1.0), clipped


def integrate_activation(activation, excitation, dt: float, smoothing: float | None = None):
    """One exponential-Euler step of eq. 3-1 with the time constant frozen at a_k.

    a_{k+1} = u + (a_k - u) exp(-dt/tau(a_k, u)); it never overshoots u and is stable for
    any dt, so the forward simulation can run at the model's timestep. With
    ``smoothing = b`` the two time constants are blended by w = (1 + tanh(b (u - a)))/2,
    the differentiable form the trajectory optimisation uses.
    """
    ops = _ops(activation, excitation)
    scale = _ecc_time_scale(activation)
    rising, falling = ACTIVATION_TIME * scale, DEACTIVATION_TIME / scale
    if smoothing is None:
        tau = ops.where(excitation > activation, rising, falling)
    else:
        w = 0.5 * (1.0 + ops.tanh(smoothing * (excitation - activation)))
        tau = w * rising + (1.0 - w) * falling
    return excitation + (activation - excitation) * ops.exp(-dt / tau)


def integrate_frame(activation, excitation, frame_dt: float, substeps: int):
    """``substeps`` exponential-Euler steps over one frame with the excitation held."""
    h = frame_dt / substeps
    for _ in range(substeps):
        activation = integrate_activation(activation, excitation, h)
    return activation


def excitation_for_step(
    activation_start: np.ndarray,
    activation_end: np.ndarray,
    frame_dt: float,
    substeps: int,
    iterations: int = 60,
) -> np.ndarray:
    """The constant excitation over one frame that takes a_k to a_{k+1} through exactly the
    forward integrator (``substeps`` exponential-Euler steps of ``frame_dt/substeps``).

    This is the discretisation-consistent inverse of ``integrate_activation``; it is found
    by bisection on u in [0, 1] (the end activation is monotone in u), vectorised over
    muscles. Targets outside what u in [0, 1] can reach come back as 0 or 1: compare the
    result of the forward integrator with the target to detect that.
    """
    a0 = np.asarray(activation_start, dtype=float)
    target = np.asarray(activation_end, dtype=float)
    lo, hi = np.zeros_like(a0), np.ones_like(a0)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        too_low = integrate_frame(a0, mid, frame_dt, substeps) < target
        lo = np.where(too_low, mid, lo)
        hi = np.where(too_low, hi, mid)
    return 0.5 * (lo + hi)

"""Cat locomotion phenomenology for the CPG (docs/spec.md, section 3.6; seed eq. 4-5, 4-6).

- Halbertsma (1983), as reimplemented in public code: swing = 0.168 + 0.0938 Tc,
  stance = -0.168 + 0.9062 Tc, for Tc in [0.57, 1.91] s.
- Goslow et al. (1973), as printed in the seed: V = (1.84 Tc)^(-1.68), V in m/s, Tc in s.
- Steering geometry: alpha = V_left / V_right, turn radius R = L / |alpha - 1| (eq. 4-5),
  heading change per step gamma = arctan((V_right - V_left) / L * Tc) (eq. 4-6).
"""

from __future__ import annotations

import numpy as np

HALBERTSMA_TC_RANGE = (0.57, 1.91)
GOSLOW_A, GOSLOW_B = 1.84, -1.68
#: seed: 6 inputs u evenly spaced in 0.1..1.5, meaning the speeds 0.1..1.5 m/s
FIT_INPUTS = np.linspace(0.1, 1.5, 6)


def halbertsma_swing(cycle_duration: np.ndarray | float) -> np.ndarray:
    """Swing duration (s) against cycle duration Tc (s), Halbertsma 1983."""
    return 0.168 + 0.0938 * np.asarray(cycle_duration, dtype=float)


def halbertsma_stance(cycle_duration: np.ndarray | float) -> np.ndarray:
    """Stance duration (s) against cycle duration Tc (s), Halbertsma 1983."""
    return -0.168 + 0.9062 * np.asarray(cycle_duration, dtype=float)


def goslow_speed(cycle_duration: np.ndarray | float) -> np.ndarray:
    """Limb speed V = (1.84 Tc)^(-1.68) in m/s (Goslow 1973, as printed in the seed)."""
    tc = np.asarray(cycle_duration, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tc > 0, (GOSLOW_A * np.abs(tc)) ** GOSLOW_B, np.nan)


def goslow_cycle(speed: np.ndarray | float) -> np.ndarray:
    """Inverse of :func:`goslow_speed`: Tc = V^(1/-1.68) / 1.84."""
    v = np.asarray(speed, dtype=float)
    return v ** (1.0 / GOSLOW_B) / GOSLOW_A


def r_squared(observed: np.ndarray, predicted: np.ndarray) -> float:
    """1 - SS_res / SS_tot of ``observed`` around its mean (nan if fewer than 2 points)."""
    y = np.asarray(observed, dtype=float)
    f = np.asarray(predicted, dtype=float)
    ok = np.isfinite(y) & np.isfinite(f)
    if ok.sum() < 2:
        return float("nan")
    y, f = y[ok], f[ok]
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - f) ** 2)) / ss_tot if ss_tot > 0 else float("nan")


def linear_r_squared(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(slope, intercept, r^2) of the least-squares line y = a x + b (velocity hypothesis)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return float("nan"), float("nan"), float("nan")
    a, b = np.polyfit(x[ok], y[ok], 1)
    return float(a), float(b), r_squared(y[ok], a * x[ok] + b)


def speed_ratio(v_left: np.ndarray | float, v_right: np.ndarray | float) -> np.ndarray:
    """alpha = V_left / V_right (seed, Methods)."""
    return np.asarray(v_left, dtype=float) / np.asarray(v_right, dtype=float)


def turn_radius(alpha: np.ndarray | float, hip_width: float) -> np.ndarray:
    """R = L / |alpha - 1| (eq. 4-5); inf for a straight walk."""
    a = np.asarray(alpha, dtype=float)
    with np.errstate(divide="ignore"):
        return hip_width / np.abs(a - 1.0)


def heading_change(
    v_left: np.ndarray | float,
    v_right: np.ndarray | float,
    cycle_duration: np.ndarray | float,
    hip_width: float,
) -> np.ndarray:
    """gamma = arctan((V_right - V_left) / L * Tc) in degrees per step (eq. 4-6)."""
    dv = np.asarray(v_right, dtype=float) - np.asarray(v_left, dtype=float)
    return np.degrees(np.arctan(dv / hip_width * np.asarray(cycle_duration, dtype=float)))

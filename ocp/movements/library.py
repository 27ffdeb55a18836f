"""Desired movements built from a readable spec (``data/movements.yaml``, seed Table 3-1).

Every segment is a minimum-jerk profile s(r) = 10 r^3 - 15 r^4 + 6 r^5, r = t/T, so the
velocity is bell-shaped and positions, velocities and accelerations are analytic and
mutually consistent.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ocp.model import DATA_DIR, ModelError, MusculoskeletalModel

__all__ = [
    "MOVEMENTS_FILE",
    "ROM_MARGIN",
    "Trajectory",
    "build_movement",
    "library_movements",
    "library_rate_hz",
    "minimum_jerk",
    "movement_keys",
    "movement_names",
]

MOVEMENTS_FILE = DATA_DIR / "movements.yaml"
ROM_MARGIN = 0.05  # 90% of ROM: 5% in from each end


@dataclass(frozen=True)
class Trajectory:
    """A desired trajectory sampled at ``rate_hz``: q, qdot, qddot of shape (T, n_dofs)."""

    name: str
    time: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    moving_dofs: tuple[str, ...]

    @property
    def frame_dt(self) -> float:
        return float(self.time[1] - self.time[0])


def minimum_jerk(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dr, d2s/dr2 of the minimum-jerk blend on r in [0, 1] (clipped outside)."""
    r = np.clip(r, 0.0, 1.0)
    s = 10 * r**3 - 15 * r**4 + 6 * r**5
    ds = 30 * r**2 - 60 * r**3 + 30 * r**4
    dds = 60 * r - 180 * r**2 + 120 * r**3
    return s, ds, dds


def _position(model: MusculoskeletalModel, dof: int, where: Any) -> float:
    lo, hi = model.dof_range[dof]
    margin = ROM_MARGIN * (hi - lo)
    if isinstance(where, (int, float)):
        value = float(where)
    elif where == "low":
        value = lo + margin
    elif where == "high":
        value = hi - margin
    elif where == "neutral":
        value = float(model.neutral_posture[dof])
    else:
        raise ModelError(
            f"movement position: {where!r} for DOF {model.dof_names[dof]!r}; "
            "allowed: low, high, neutral or a number"
        )
    if not lo - 1e-12 <= value <= hi + 1e-12:
        raise ModelError(
            f"movement position: DOF {model.dof_names[dof]!r} = {value:.4g} is outside its range "
            f"[{lo:.4g}, {hi:.4g}]"
        )
    return value


def _segments(pattern: str, duration: float, mid_hold: float, end_hold: float):
    """(start time, length, from-keyframe, to-keyframe) of each moving segment."""
    if pattern == "out_and_back":
        half = duration / 2
        return [(end_hold, half, "from", "to"), (end_hold + half, half, "to", "from")], (
            2 * end_hold + duration
        )
    if pattern == "two_sided":
        seg = (duration - mid_hold) / 4
        t0 = end_hold
        return [
            (t0, seg, "rest", "to"),
            (t0 + seg, seg, "to", "rest"),
            (t0 + 2 * seg + mid_hold, seg, "rest", "from"),
            (t0 + 3 * seg + mid_hold, seg, "from", "rest"),
        ], 2 * end_hold + duration
    raise ModelError(f"movement pattern: {pattern!r}; allowed: out_and_back, two_sided")


def library_rate_hz(path: Path = MOVEMENTS_FILE) -> float:
    """The frame rate of the movement library (``defaults.rate_hz``: 100 frames/s).

    Parameters
    ----------
    path : Path
        The movement library.

    Returns
    -------
    float
        Frames per second of every library movement built without ``rate_hz``.
    """
    return float(yaml.safe_load(path.read_text())["defaults"]["rate_hz"])


def library_movements() -> list[str]:
    """The 17 movements of seed Table 3-1 as 'name/variant' keys."""
    import pandas as pd

    table = pd.read_csv(DATA_DIR / "seed_movements_ch3.csv")
    return [f"{r.movement}/{r.wrist_ps_start}" for r in table.itertuples()]


def movement_names(path: Path = MOVEMENTS_FILE) -> list[str]:
    """The movement names of the library file ``path`` (without variants)."""
    return list(yaml.safe_load(path.read_text())["movements"])


def movement_keys(
    entries: list[str], field: str | None = "movements", path: Path = MOVEMENTS_FILE
) -> list[str]:
    """Library keys ``name/variant`` for configured movement entries.

    Parameters
    ----------
    entries : list of str
        ``["all"]`` (the 17 movements of seed Table 3-1, ``library_movements``), or entries
        ``name`` (variant ``neutral``) or ``name/variant`` of the movement library.
    field : str or None
        The config field the entries come from, the message's first word; None leaves it
        out (a validator whose error already names the field).
    path : Path
        The movement library.

    Returns
    -------
    list of str
        One key per entry, in order.

    Raises
    ------
    ModelError
        One line naming ``field``, the unknown movement or variant, and what is allowed.
    """
    if list(entries) == ["all"]:
        return library_movements()
    library = yaml.safe_load(path.read_text())
    movements, variants = library["movements"], library["variants"]
    where = f"{field}: " if field else ""
    keys = []
    for entry in entries:
        name, sep, variant = entry.partition("/")
        if name not in movements:
            raise ModelError(
                f"{where}unknown movement {name!r}; allowed: 'all' alone, or name[/variant] "
                f"with name one of {', '.join(movements)}"
            )
        variant = variant if sep else "neutral"
        if variant not in variants:
            raise ModelError(
                f"{where}{entry!r} has an unknown variant {variant!r}; allowed: "
                f"{', '.join(variants)}"
            )
        keys.append(f"{name}/{variant}")
    return keys


def build_movement(
    model: MusculoskeletalModel,
    movement: str,
    variant: str = "neutral",
    rate_hz: float | None = None,
    path: Path = MOVEMENTS_FILE,
) -> Trajectory:
    """Sample a library movement on ``model`` (for example ``"grasp"``, variant ``"neutral"``)."""
    library = yaml.safe_load(path.read_text())
    movements, variants = library["movements"], library["variants"]
    if movement not in movements:
        raise ModelError(
            f"movement: unknown movement {movement!r}; allowed: {', '.join(movements)}"
        )
    if variant not in variants:
        raise ModelError(f"variant: unknown variant {variant!r}; allowed: {', '.join(variants)}")
    spec = dict(movements[movement])
    moving = dict(movements[spec["like"]]["moving"]) if "like" in spec else {}
    moving.update(spec.get("moving", {}))
    hold = dict(variants[variant])
    hold.update(spec.get("hold", {}))
    rate = float(library["defaults"]["rate_hz"] if rate_hz is None else rate_hz)
    end_hold = float(spec.get("end_hold_s", library["defaults"]["end_hold_s"]))
    segments, total = _segments(
        spec["pattern"], float(spec["duration_s"]), float(spec.get("mid_hold_s", 0.0)), end_hold
    )
    if not rate > 0:
        raise ModelError(f"rate_hz: {rate} is not allowed; use a positive sampling rate")
    steps = total * rate
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ModelError(
            f"rate_hz: the timestep 1/{rate:g} s does not divide the duration {total:g} s of "
            f"{movement!r}; use a rate that makes duration x rate an integer"
        )
    n_frames = int(round(steps)) + 1
    time = np.arange(n_frames) / rate
    rest = model.neutral_posture.copy()
    for name, where in hold.items():
        j = int(model.dof_index([name])[0])
        rest[j] = _position(model, j, where)
    q = np.tile(rest, (n_frames, 1))
    qdot = np.zeros_like(q)
    qddot = np.zeros_like(q)
    for name, (start, end) in moving.items():
        j = int(model.dof_index([name])[0])
        keyframes = {"from": _position(model, j, start), "to": _position(model, j, end)}
        keyframes["rest"] = rest[j] if spec["pattern"] == "two_sided" else keyframes["from"]
        q[:, j] = keyframes["rest"] if spec["pattern"] == "two_sided" else keyframes["from"]
        for t0, length, a, b in segments:
            inside = time >= t0 - 1e-12
            s, ds, dds = minimum_jerk((time - t0) / length)
            delta = keyframes[b] - keyframes[a]
            q[inside, j] = keyframes[a] + delta * s[inside]
            active = inside & (time <= t0 + length + 1e-12)
            qdot[active, j] = delta * ds[active] / length
            qddot[active, j] = delta * dds[active] / length**2
    moving_dofs = tuple(model.resolve_dof(d) for d in moving)  # the model's own names
    return Trajectory(f"{movement}/{variant}", time, q, qdot, qddot, moving_dofs)

"""Wall time of the EMG control loop per frame, and the accuracy cost of faster steps.

One frame of offline EMG-driven control (seed Fig. 3-10, "< 2 ms per frame") is the linear
decoder ``u = clip(W e + b, 0, 1)`` and one forward step of the muscle-driven model over a
frame (10 ms at 100 Hz). ``time_control_loop`` measures, in ms per frame (median and minimum
over repeats): the decoder frame by frame, the reference forward step
(``MuscleDrivenSimulator``), a bare ``mujoco.mj_step`` x substeps (the floor of any MuJoCo
step driven from Python; also with contacts off), ``mujoco.mj_fwdPosition`` x substeps
(kinematics and tendons), and the real-time step (``RealTimeSimulator``, one MuJoCo step per
frame, exact or polynomial kinematics); then the loops decoder + step. ``step_accuracy``
gives what a faster step costs: its deviation (% ROM, controlled DOFs) from the reference
step on the same excitations.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping

import mujoco
import numpy as np
import pandas as pd

from ocp.dynamics import MuscleDrivenSimulator, RealTimeSimulator
from ocp.emg.decoding import MovementCase, dof_deviation
from ocp.model import MusculoskeletalModel

__all__ = ["step_accuracy", "time_control_loop", "timed_calls"]


def timed_calls(call: Callable[[], object], repeats: int) -> list[float]:
    """Wall seconds of each of ``repeats`` calls of ``call`` (``time.perf_counter``).

    Parameters
    ----------
    call : callable
        Called without arguments.
    repeats : int
        How many calls.

    Returns
    -------
    list of float
        Seconds per call.
    """
    seconds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - t0)
    return seconds


def _per_frame(seconds: list[float], frames: int) -> tuple[float, float]:
    per = np.array(seconds) / frames * 1e3
    return float(np.median(per)), float(np.min(per))


def time_control_loop(
    model: MusculoskeletalModel,
    simulator: MuscleDrivenSimulator,
    weights: np.ndarray,
    offset: np.ndarray,
    case: MovementCase,
    emg: np.ndarray,
    decoded: np.ndarray,
    decoder_frames: int,
    repeats: int,
) -> pd.DataFrame:
    """ms per frame of the decoder, of each forward step and of the loops, with accuracy.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model (its ``mj_model`` for the bare MuJoCo calls).
    simulator : MuscleDrivenSimulator
        The reference forward step; the real-time steps share its parameters and
        uncontrolled-DOF handling.
    weights, offset : numpy.ndarray
        The decoder ``u = clip(W e + b, 0, 1)``: W (n_muscles, n_channels), b (n_muscles,).
    case : MovementCase
        The timed movement.
    emg : numpy.ndarray
        Its processed EMG (n_frames, n_channels); tiled to ``decoder_frames`` frames.
    decoded : numpy.ndarray
        The decoded excitations of ``emg`` (n_frames, n_muscles), simulated by every step.
    decoder_frames : int
        Frames of the decoder timing.
    repeats : int
        Timed repeats of each component (median and minimum reported).

    Returns
    -------
    pandas.DataFrame
        One row per component: key (``decoder``, ``forward_reference``, ``mj_step``,
        ``mj_step_no_contacts``, ``fwd_position``, ``forward_realtime_exact``,
        ``forward_realtime_polynomial``, ``loop_realtime_exact``, ``loop_reference``; the
        reference loop last), component, ms_per_frame_median, ms_per_frame_min, the
        ``step_accuracy`` columns of the forward steps, frame_ms, load_1min (the 1-min load
        average) and movement.
    """
    frames = np.resize(emg, (decoder_frames, emg.shape[1]))
    out = np.empty(weights.shape[0])

    def decode_frames() -> None:
        for e in frames:
            np.clip(weights @ e + offset, 0.0, 1.0, out=out)

    u = decoded
    n = case.desired.q.shape[0] - 1
    m = model.mj_model
    d = mujoco.MjData(m)
    substeps = int(round(case.desired.frame_dt / m.opt.timestep))

    def mujoco_calls(function: Callable, disable: int = 0) -> Callable[[], None]:
        def call() -> None:
            mujoco.mj_resetData(m, d)
            saved = m.opt.disableflags
            m.opt.disableflags |= disable
            try:
                for _ in range(n * substeps):
                    function(m, d)
            finally:
                m.opt.disableflags = saved

        return call

    frame_ms = case.desired.frame_dt * 1e3
    fast = {
        kinematics: RealTimeSimulator(
            model,
            simulator.params,
            simulator.uncontrolled,
            substeps=1,
            kinematics=kinematics,
            frame_dt=case.desired.frame_dt,
        )
        for kinematics in ("exact", "polynomial")
    }
    contacts_off = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    decode_s = timed_calls(decode_frames, repeats)
    forward_s = timed_calls(lambda: simulator.simulate(u, case.desired, u[0]), repeats)
    fast_s = {
        k: timed_calls(lambda sim=sim: sim.simulate(u, case.desired, u[0]), repeats)
        for k, sim in fast.items()
    }
    bare_s = timed_calls(mujoco_calls(mujoco.mj_step), repeats)
    bare_free_s = timed_calls(mujoco_calls(mujoco.mj_step, contacts_off), repeats)
    position_s = timed_calls(mujoco_calls(mujoco.mj_fwdPosition), repeats)
    load = os.getloadavg()[0]
    rows = [
        ("decoder", "decoder (W e + b, clip), per frame", *_per_frame(decode_s, decoder_frames)),
        (
            "forward_reference",
            f"forward step, MuscleDrivenSimulator ({substeps} x {m.opt.timestep * 1e3:g} ms)",
            *_per_frame(forward_s, n),
        ),
        ("mj_step", f"bare mujoco.mj_step x {substeps} (floor)", *_per_frame(bare_s, n)),
        (
            "mj_step_no_contacts",
            f"bare mujoco.mj_step x {substeps}, contacts off",
            *_per_frame(bare_free_s, n),
        ),
        (
            "fwd_position",
            f"mujoco.mj_fwdPosition x {substeps} (kinematics, tendons)",
            *_per_frame(position_s, n),
        ),
        *(
            (
                f"forward_realtime_{k}",
                f"forward step, RealTimeSimulator (1 x {frame_ms:g} ms, {k} kinematics)",
                *_per_frame(fast_s[k], n),
            )
            for k in fast
        ),
    ]
    table = pd.DataFrame(
        rows, columns=["key", "component", "ms_per_frame_median", "ms_per_frame_min"]
    )
    times = table.set_index("key")[["ms_per_frame_median", "ms_per_frame_min"]]
    for forward, label in (
        ("forward_realtime_exact", "loop = decoder + real-time step (exact kinematics)"),
        ("forward_reference", "loop = decoder + forward step"),
    ):
        loop = "loop_" + forward.removeprefix("forward_")
        table.loc[len(table)] = [loop, label, *(times.loc["decoder"] + times.loc[forward])]
    steps = {"forward_reference": simulator}
    steps.update({f"forward_realtime_{k}": sim for k, sim in fast.items()})
    accuracy = step_accuracy(model, steps, "forward_reference", case, u)
    table = table.merge(accuracy, on="key", how="left")
    table["frame_ms"] = frame_ms
    table["load_1min"] = load
    table["movement"] = case.key
    return table


def step_accuracy(
    model: MusculoskeletalModel,
    steps: Mapping[str, MuscleDrivenSimulator],
    reference: str,
    case: MovementCase,
    decoded: np.ndarray,
) -> pd.DataFrame:
    """Deviation (% ROM, controlled DOFs) of each forward step from the reference step on
    the same excitations, and each step's own deviation from the desired trajectory.

    Parameters
    ----------
    model : MusculoskeletalModel
        The model.
    steps : mapping of str to MuscleDrivenSimulator
        Named forward steps, the reference among them.
    reference : str
        The key of the reference step in ``steps``.
    case : MovementCase
        The movement: its CMEs (input ``cme``) and desired trajectory.
    decoded : numpy.ndarray
        Decoded excitations of the movement (input ``decoded``).

    Returns
    -------
    pandas.DataFrame
        One row per step: key; per input ``cme`` and ``decoded``:
        vs_reference_<input>_mean_pct_rom, vs_reference_<input>_max_pct_rom,
        vs_desired_<input>_mean_pct_rom and unstable_<input>.
    """
    inputs = {"cme": case.excitation, "decoded": decoded}
    base = steps[reference]
    ref = {name: base.simulate(x, case.desired, x[0]) for name, x in inputs.items()}
    rows = []
    for key, sim in steps.items():
        row: dict = {"key": key}
        for name, x in inputs.items():
            result = ref[name] if sim is base else sim.simulate(x, case.desired, x[0])
            dev = dof_deviation(model, result.q, ref[name].q)
            row[f"vs_reference_{name}_mean_pct_rom"] = float(np.nanmean(dev))
            row[f"vs_reference_{name}_max_pct_rom"] = float(np.nanmax(dev))
            row[f"vs_desired_{name}_mean_pct_rom"] = float(
                np.nanmean(dof_deviation(model, result.q, case.desired.q))
            )
            row[f"unstable_{name}"] = bool(result.unstable)
        rows.append(row)
    return pd.DataFrame(rows)

"""Exact muscle kinematics of an OpenSim model, computed in the worker process.

Lengths are OpenSim's path lengths (``realizePosition``, then ``getLength``), with every
coupled coordinate set from its coupler first. Moment arms follow the toolkit's sign
(docs/spec.md section 0.3): ``moment_arms[j, i] = dL_j/dq_i``, by central differences
of the sampled length, (L(q + h e_i) - L(q - h e_i)) / 2h with h = 1e-5 (rad or m), the
couplers applied at both sides. OpenSim's own ``computeMomentArm`` returns -dL/dq and,
on AAH's wrapping paths, is not exactly it (``moment_arm_discrepancy``, docs/opensim.md).

Each batch runs on a reduced copy of the model: only the requested muscles, and every
joint whose coordinates do not move in the batch welded at its posture (AAH's 113
coordinates become the few a muscle group spans). Results are cached on disk under the
cache root (``opensim``), keyed by the model file's hash, the worker's source, the
muscles, the held values, the step and the postures.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ocp.native.cache import cache_root
from ocp.opensim.client import worker
from ocp.opensim.model import OpenSimModel

__all__ = ["DEFAULT_STEP", "OpenSimKinematics", "moment_arm_discrepancy"]

DEFAULT_STEP = 1e-5


class OpenSimKinematics:
    """Lengths and moment arms (dL/dq) of an OpenSim model's muscles.

    Parameters
    ----------
    model : the loaded ``.osim`` model (``ocp.opensim.load_osim``).
    muscles : muscle names (default: all).
    moment_arm_dofs : the DOFs whose moment arms are computed (default: all); the
        others come back as NaN (not computed), so that DOFs a caller holds cost nothing.
    step : the central-difference step h (rad or m).
    cache : keep evaluated batches on disk.

    Raises
    ------
    ValueError : an unknown muscle or DOF name, or a step that is not positive.
    """

    def __init__(
        self,
        model: OpenSimModel,
        muscles: Sequence[str] | None = None,
        moment_arm_dofs: Sequence[str] | None = None,
        step: float = DEFAULT_STEP,
        cache: bool = True,
    ) -> None:
        self.model = model
        self.muscles = list(muscles) if muscles is not None else list(model.muscle_names)
        for m in self.muscles:
            if m not in model.muscle_names:
                raise ValueError(
                    f"muscles: unknown muscle {m!r}; allowed: {', '.join(model.muscle_names)}"
                )
        dofs = list(moment_arm_dofs) if moment_arm_dofs is not None else list(model.dof_names)
        for d in dofs:
            if d not in model.dof_names:
                raise ValueError(
                    f"moment_arm_dofs: unknown DOF {d!r}; allowed: {', '.join(model.dof_names)}"
                )
        if not step > 0:
            raise ValueError(f"step: {step!r}; allowed: a positive number")
        self.moment_arm_dofs = dofs
        self.step = float(step)
        self.cache_dir = cache_root("opensim") if cache else None
        self.last_seconds = 0.0

    def _key(self, q: np.ndarray, muscles: list[str]) -> str:
        spec = json.dumps(
            [self.model.cache_key, muscles, self.model.dof_names, self.moment_arm_dofs, self.step]
        ).encode()
        return hashlib.sha256(spec + np.ascontiguousarray(q).tobytes()).hexdigest()[:24]

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A batch: q (N, n_dofs) -> lengths (N, n_muscles), moment_arms (N, n_muscles, n_dofs)."""
        return self._evaluate(q, self.muscles)

    def evaluate_muscles(
        self, q: np.ndarray, muscles: Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """A batch for some muscles only (indices into ``model.muscle_names``):
        lengths (N, len(muscles)), moment_arms (N, len(muscles), n_dofs). Every muscle costs
        a path computation in OpenSim, so ``KinematicsSampler`` samples each spanned-DOF
        group for its own muscles through this."""
        return self._evaluate(q, [self.model.muscle_names[int(k)] for k in muscles])

    def _evaluate(self, q: np.ndarray, muscles: list[str]) -> tuple[np.ndarray, np.ndarray]:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.model.n_dofs:
            raise ValueError(f"q: expected shape (N, {self.model.n_dofs}), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("q: contains NaN or inf")
        path = None
        if self.cache_dir is not None:
            path = Path(self.cache_dir) / f"{self._key(q, muscles)}.npz"
            if path.is_file():
                try:
                    with np.load(path) as data:
                        return np.array(data["lengths"]), np.array(data["moment_arms"])
                except (OSError, ValueError, KeyError, EOFError):
                    path.unlink(missing_ok=True)
        held = list(self.model.held)
        dofs = list(self.model.dof_names) + held
        full = np.hstack([q, np.tile([self.model.held[h] for h in held], (len(q), 1))])
        w = worker()
        out = str(w.file("kinematics"))
        reply = w.request(
            "sample",
            model=str(self.model.path),
            muscles=muscles,
            dofs=dofs,
            postures=w.save("postures", q=full),
            output=out,
            moment_arm_dofs=self.moment_arm_dofs,
            structural={m: self.model.structural_dofs.get(m, []) for m in muscles},
            step=self.step,
        )
        self.last_seconds = float(reply["seconds"])
        arrays = w.load(out)
        lengths, moments = arrays["lengths"], arrays["moment_arms"][:, :, : self.model.n_dofs]
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, lengths=lengths, moment_arms=moments)
            os.replace(tmp, path)
        return lengths, moments

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One posture q (n_dofs,) -> lengths (n_muscles,), moment_arms (n_muscles, n_dofs)."""
        lengths, moments = self.evaluate(np.asarray(q, dtype=float)[None, :])
        return lengths[0], moments[0]

    def time_single(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Microseconds per posture inside the worker, on the whole model: lengths of the
        muscles (``lengths_us``), and lengths plus OpenSim's ``computeMomentArm`` about
        each DOF a muscle spans structurally (``lengths_and_moment_arms_us``)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        held = list(self.model.held)
        full = np.hstack([q, np.tile([self.model.held[h] for h in held], (len(q), 1))])
        w = worker()
        reply = w.request(
            "time_kinematics",
            model=str(self.model.path),
            muscles=self.muscles,
            dofs=list(self.model.dof_names) + held,
            postures=w.save("postures", q=full),
        )
        return {
            "lengths_us": np.asarray(reply["lengths_us"]),
            "lengths_and_moment_arms_us": np.asarray(reply["lengths_and_moment_arms_us"]),
        }


def moment_arm_discrepancy(
    model: OpenSimModel,
    muscles: Sequence[str],
    q: np.ndarray,
    step: float = DEFAULT_STEP,
) -> dict[str, np.ndarray]:
    """OpenSim's ``computeMomentArm`` r against -dL/dq by central differences.

    Parameters
    ----------
    model : the model.
    muscles : the muscles to check.
    q : (N, n_dofs) postures.
    step : the central-difference step.

    Returns
    -------
    dict
        ``opensim`` (N, n_muscles, n_dofs): -r (dL/dq by OpenSim's own moment arm, the
        toolkit's sign); ``central``: dL/dq by central differences on the whole model;
        ``difference_pct_max``: (n_muscles, n_dofs) max |(-r) - central| in % of the
        muscle's max |central| about that DOF (NaN where the muscle does not span it).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    held = list(model.held)
    full = np.hstack([q, np.tile([model.held[h] for h in held], (len(q), 1))])
    w = worker()
    out = str(w.file("moment_arm_check"))
    w.request(
        "moment_arm_check",
        model=str(model.path),
        muscles=list(muscles),
        dofs=list(model.dof_names) + held,
        postures=w.save("postures", q=full),
        output=out,
        step=float(step),
    )
    arrays = w.load(out)
    n = model.n_dofs
    opensim = -arrays["compute_moment_arm"][:, :, :n]
    central = arrays["central"][:, :, :n]
    scale = np.abs(central).max(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pct = np.where(scale > 1e-4, 100 * np.abs(opensim - central).max(axis=0) / scale, np.nan)
    return {"opensim": opensim, "central": central, "difference_pct_max": pct}

"""The per-model muscle-parameter table (Lmin, Lpass, Lmax, Fpass, Fmax) and the K* table.

Both are user-editable CSV files in ``ocp/data/`` (``muscles_<model>.csv`` and
``dofs_<model>.csv``). ``derive_muscle_table`` regenerates the muscle table by this rule:

- Lmin, Lmax: the smallest and largest musculotendon length over ``n_samples`` uniform
  random postures plus every corner of the box of the DOFs the muscle spans (MuJoCo's
  ``actuator_lengthrange`` is not used: on MyoHand it misses up to 5 cm for FDS/FDP).
- Fmax: the model's own ``actuator_gainprm[:, 2]`` (consistent with its masses).
- Where the muscle matches a seed muscle (Table 3-3, ``seed_muscles_ch3.csv``): the seed's
  *relative* values are carried over, since the seed's absolute lengths belong to another
  geometry: Lpass sits at the seed's fraction (Lpass - Lmin)/(Lmax - Lmin) of the range,
  and Fpass is the seed's ratio Fpass/Fmax times the model's Fmax.
- Elsewhere (PL, the intrinsic RI/LU_RB/UI_UB muscles): the median of the seed's
  fractions (0.81) and ratios (0.10).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ocp.input_files import float_columns, read_csv_file
from ocp.kinematics import ExactKinematics
from ocp.model import DATA_DIR, ModelError, MusculoskeletalModel, dof_table

SPAN_THRESHOLD_M = 1e-4  # docs/spec.md, section 0.3: a muscle spans a DOF when |dL/dq| > 1e-4 m
SEED_MUSCLES = DATA_DIR / "seed_muscles_ch3.csv"
MUSCLE_COLUMNS = ["l_min_m", "l_pass_m", "l_max_m", "f_pass_n", "f_max_n"]


@dataclass(frozen=True)
class MuscleParameters:
    """Hill-model parameters, one entry per muscle in model order (docs/spec.md, section 2.2)."""

    names: list[str]
    l_min: np.ndarray
    l_pass: np.ndarray
    l_max: np.ndarray
    f_pass: np.ndarray
    f_max: np.ndarray

    @property
    def l_rest(self) -> np.ndarray:
        """LR = (Lmax + Lmin)/2, the velocity scale of FV."""
        return 0.5 * (self.l_max + self.l_min)


def _seed_name_map() -> dict[str, str]:
    """MyoHand muscle base name -> seed name, from the seed table's ``myohand_name``."""
    seed = pd.read_csv(SEED_MUSCLES)
    out = {}
    for row in seed.itertuples():
        target = str(row.myohand_name)
        if "(" not in target:
            out[target] = row.name
    out["PL"] = "PL"  # in the seed's chapter 2 set, absent from Table 3-3
    return out


def seed_muscle_name(muscle: str, name_map: dict[str, str] | None = None) -> str:
    """The seed's name for a model muscle ('' when there is none), e.g. ECRL_r -> ECR_LO."""
    base = muscle[:-2] if muscle.endswith(("_r", "_l")) else muscle
    return (name_map if name_map is not None else _seed_name_map()).get(base, "")


def spanned_dofs(moment_arms: np.ndarray) -> np.ndarray:
    """(n_muscles, n_dofs) boolean: |dL/dq| > 1e-4 m somewhere in the sampled postures."""
    return np.any(np.abs(moment_arms) > SPAN_THRESHOLD_M, axis=0)


def derive_muscle_table(
    model: MusculoskeletalModel, n_samples: int = 20000, seed: int = 0
) -> pd.DataFrame:
    """Regenerate the muscle-parameter table of ``model`` by the rule in the module doc."""
    kin = ExactKinematics(model)
    rng = np.random.default_rng(seed)
    lo, rom = model.dof_range[:, 0], model.range_of_motion
    q = lo + rng.random((n_samples, model.n_dofs)) * rom
    lengths, moment_arms = kin.evaluate(q)
    spans = spanned_dofs(moment_arms)
    l_min, l_max = lengths.min(axis=0), lengths.max(axis=0)
    for j in range(model.n_muscles):
        dofs = np.nonzero(spans[j])[0]
        corners = np.tile(model.neutral_posture, (2 ** len(dofs), 1))
        for k, bits in enumerate(itertools.product((0, 1), repeat=len(dofs))):
            corners[k, dofs] = model.dof_range[dofs, list(bits)]
        corner_lengths, _ = kin.evaluate(corners)
        l_min[j] = min(l_min[j], corner_lengths[:, j].min())
        l_max[j] = max(l_max[j], corner_lengths[:, j].max())

    seed = pd.read_csv(SEED_MUSCLES).set_index("name")
    pass_fraction = (seed.l_pass_m - seed.l_min_m) / (seed.l_max_m - seed.l_min_m)
    pass_ratio = seed.f_pass_n / seed.f_max_n
    name_map = _seed_name_map()
    rows = []
    for j, name in enumerate(model.muscle_names):
        seed_name = seed_muscle_name(name, name_map)
        matched = seed_name in seed.index
        frac = float(pass_fraction[seed_name]) if matched else float(pass_fraction.median())
        ratio = float(pass_ratio[seed_name]) if matched else float(pass_ratio.median())
        rows.append(
            {
                "muscle": name,
                "seed_name": seed_name,
                "l_min_m": l_min[j],
                "l_pass_m": l_min[j] + frac * (l_max[j] - l_min[j]),
                "l_max_m": l_max[j],
                "f_pass_n": ratio * model.f_max[j],
                "f_max_n": model.f_max[j],
                "source": "seed ratios" if matched else "seed medians",
                "spanned_dofs": " ".join(model.dof_names[i] for i in np.nonzero(spans[j])[0]),
            }
        )
    return pd.DataFrame(rows)


def muscle_table_path(model: MusculoskeletalModel) -> Path:
    """The shipped muscle-table CSV of ``model``: ``ocp/data/muscles_<model name>.csv``."""
    return DATA_DIR / f"muscles_{Path(model.name).stem}.csv"


def load_muscle_parameters(
    model: MusculoskeletalModel, path: str | Path | None = None
) -> MuscleParameters:
    """Read the muscle table (default: the one shipped for the model, else derive it; a
    named ``path`` that is not a file raises ``ModelError``)."""
    if path is not None and not Path(path).is_file():  # a named table is never replaced
        raise ModelError(f"muscle_table: no such file {path}")
    path = Path(path) if path is not None else muscle_table_path(model)
    table = read_csv_file(path, "muscle_table") if path.is_file() else derive_muscle_table(model)
    missing = [c for c in ["muscle", *MUSCLE_COLUMNS] if c not in table.columns]
    if missing:
        raise ModelError(f"muscle_table: {path}: missing columns {', '.join(missing)}")
    table = table.set_index("muscle")
    absent = [m for m in model.muscle_names if m not in table.index]
    if absent:
        raise ModelError(f"muscle_table: {path}: no row for muscle {absent[0]!r}")
    table = table.loc[model.muscle_names]
    values = float_columns(table, MUSCLE_COLUMNS, f"muscle_table: {path}")
    if not np.all(np.isfinite(values)):
        row, col = np.argwhere(~np.isfinite(values))[0]
        raise ModelError(
            f"muscle_table: {path}: {MUSCLE_COLUMNS[col]} of muscle {table.index[row]!r} is "
            f"{values[row, col]} (allowed: a finite number)"
        )
    if np.any(values[:, 2] <= values[:, 0]):
        bad = table.index[values[:, 2] <= values[:, 0]][0]
        raise ModelError(f"muscle_table: {path}: l_max_m <= l_min_m for muscle {bad!r}")
    return MuscleParameters(list(model.muscle_names), *values.T)


def k_star(model: MusculoskeletalModel, dofs: list[str] | None = None) -> np.ndarray:
    """Desired stiffness K* (N m/rad) of the given DOFs (default: the cDOFs), Table 3-2."""
    dofs = list(model.controlled_dofs if dofs is None else dofs)
    table = dof_table(model.name).set_index("dof")
    out = []
    for d in dofs:
        if d not in table.index or not np.isfinite(table.loc[d, "k_star_nm_per_rad"]):
            raise ModelError(f"k_star: no K* for DOF {d!r} in the DOF table of {model.name!r}")
        out.append(float(table.loc[d, "k_star_nm_per_rad"]))
    return np.asarray(out)

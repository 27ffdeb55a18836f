"""The per-model muscle-parameter table (Lmin, Lpass, Lmax, Fpass, Fmax) and K* per DOF.

Both tables exist for any model: shipped CSV files in ``ocp/data/`` (``muscles_<model>.csv``,
``dofs_<model>.csv``) where present, derived otherwise, and a user CSV overrides either
(``load_muscle_parameters(model, path)``, ``load_model(..., dof_table_path=...)``).
``derive_muscle_table`` derives the muscle table by this rule:

- Lmin, Lmax: the smallest and largest musculotendon length over ``n_samples`` uniform
  random postures plus every corner of the box of the (independent) DOFs the muscle spans
  (MuJoCo's ``actuator_lengthrange`` is not used: on MyoHand it misses up to 5 cm for
  FDS/FDP). DOFs driven by a joint equality (myoarm_r's shoulder rhythm) follow their
  independent DOF in every sample (``MusculoskeletalModel.apply_couplings``).
- The DOFs a muscle spans (the ``spanned_dofs`` column, and the corners above):
  ``ocp.spans.spanned_dofs``, the one rule and sample the polynomials use too.
- Fmax: the model's own ``actuator_gainprm[:, 2]`` (consistent with its masses).
- Where the muscle matches a seed muscle (Table 3-3, ``seed_muscles_ch3.csv``): the seed's
  *relative* values are carried over, since the seed's absolute lengths belong to another
  geometry: Lpass sits at the seed's fraction (Lpass - Lmin)/(Lmax - Lmin) of the range,
  and Fpass is the seed's ratio Fpass/Fmax times the model's Fmax.
- Elsewhere (PL, the intrinsic RI/LU_RB/UI_UB muscles, myoarm_r's shoulder and elbow
  muscles): the median of the seed's fractions (0.81) and ratios (0.10).

K* (``k_star``, ``k_star_table``): the seed's Table 3-2 value where the DOF maps to a seed
DOF (or a value from a shipped/user DOF table); for any other DOF the rule

    K*_j = c * S_j,   S_j = sum_i Fmax_i max_{q_j} |dL_i/dq_j|

with the maximum over 51 evenly spaced values of q_j across its range, every other DOF at
the neutral posture, and c = ``K_STAR_RULE_C`` = 0.01251 rad^-1, the geometric mean of
K*_seed / S_j over the 18 seed DOFs of MyoHand (``calibrate_k_star_rule``; log-std 0.43,
power-law slope 0.96: K* grows in proportion to S; docs/model.md).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ocp.input_files import float_columns, read_csv_file
from ocp.kinematics import ExactKinematics
from ocp.model import DATA_DIR, ModelError, MusculoskeletalModel
from ocp.spans import SPAN_THRESHOLD_M, spanned_dofs  # noqa: F401 (SPAN_THRESHOLD_M: re-exported)

K_STAR_RULE_C = 0.01251  # rad^-1, calibrated on MyoHand's seed DOFs (calibrate_k_star_rule)
K_STAR_RULE_POINTS = 51  # grid points across a DOF's range for max |dL/dq|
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
    """Model muscle base name -> seed name, from the seed table's ``myohand_name``
    (myoarm_r's SUP, BIClong and BICshort included)."""
    seed = pd.read_csv(SEED_MUSCLES)
    out = {}
    for row in seed.itertuples():
        target = str(row.myohand_name).split(" (")[0]  # "SUP (myoarm_r only)" -> SUP
        if target and "(" not in target:
            out[target] = row.name
    out["PL"] = "PL"  # in the seed's chapter 2 set, absent from Table 3-3
    return out


def seed_muscle_name(muscle: str, name_map: dict[str, str] | None = None) -> str:
    """The seed's name for a model muscle ('' when there is none), e.g. ECRL_r -> ECR_LO."""
    base = muscle[:-2] if muscle.endswith(("_r", "_l")) else muscle
    return (name_map if name_map is not None else _seed_name_map()).get(base, "")


def derive_muscle_table(
    model: MusculoskeletalModel, n_samples: int = 20000, seed: int = 0
) -> pd.DataFrame:
    """Regenerate the muscle-parameter table of ``model`` by the rule in the module doc."""
    kin = ExactKinematics(model)
    rng = np.random.default_rng(seed)
    lo, rom = model.dof_range[:, 0], model.range_of_motion
    q = model.apply_couplings(lo + rng.random((n_samples, model.n_dofs)) * rom)
    lengths, _ = kin.evaluate(q)
    spans = spanned_dofs(  # the polynomials' rule and sample (ocp.spans), couplings applied
        lambda p: kin.evaluate(model.apply_couplings(p)), model.dof_range, model.neutral_posture
    )
    l_min, l_max = lengths.min(axis=0), lengths.max(axis=0)
    coupled = {c.dependent for c in model.couplings}
    for j in range(model.n_muscles):
        dofs = np.array([i for i in np.nonzero(spans[j])[0] if i not in coupled], dtype=int)
        corners = np.tile(model.neutral_posture, (2 ** len(dofs), 1))
        for k, bits in enumerate(itertools.product((0, 1), repeat=len(dofs))):
            corners[k, dofs] = model.dof_range[dofs, list(bits)]
        corner_lengths, _ = kin.evaluate(model.apply_couplings(corners))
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


def muscle_table_path(model: MusculoskeletalModel) -> Path | None:
    """The shipped muscle-table CSV of ``model``, ``ocp/data/muscles_<name>.csv``, when
    ``model`` is a shipped model by content (``model.shipped_name``); None otherwise (its
    table is derived). A user's MJCF is never matched to a shipped table by its file name
    (issue 26 item 3)."""
    if model.shipped_name is None:
        return None
    return DATA_DIR / f"muscles_{model.shipped_name}.csv"


def load_muscle_parameters(
    model: MusculoskeletalModel, path: str | Path | None = None
) -> MuscleParameters:
    """Read the muscle table (default: the one shipped for the model, else derive it; a
    named ``path`` that is not a file raises ``ModelError``)."""
    if path is not None and not Path(path).is_file():  # a named table is never replaced
        raise ModelError(f"muscle_table: no such file {path}")
    path = Path(path) if path is not None else muscle_table_path(model)
    if path is not None and path.is_file():
        table = read_csv_file(path, "muscle_table")
    else:
        path, table = Path(f"(derived for {model.name})"), derive_muscle_table(model)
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


def k_star_rule_sums(model: MusculoskeletalModel) -> np.ndarray:
    """S_j = sum_i Fmax_i max_{q_j} |dL_i/dq_j| per DOF (N m), the K* rule's sum.

    The maximum is over ``K_STAR_RULE_POINTS`` evenly spaced values of q_j across its
    range with every other DOF at the neutral posture; Fmax is the model's. Memoized on
    ``model.derived``.

    Parameters
    ----------
    model : the loaded model.

    Returns
    -------
    numpy.ndarray : (n_dofs,) sums in model order.
    """
    if "k_star_rule_sums" not in model.derived:
        kin = ExactKinematics(model)
        sums = np.empty(model.n_dofs)
        for j in range(model.n_dofs):
            q = np.tile(model.neutral_posture, (K_STAR_RULE_POINTS, 1))
            q[:, j] = np.linspace(*model.dof_range[j], K_STAR_RULE_POINTS)
            _, moment_arms = kin.evaluate(q)
            sums[j] = float(model.f_max @ np.abs(moment_arms[:, :, j]).max(axis=0))
        model.derived["k_star_rule_sums"] = sums
    return model.derived["k_star_rule_sums"]


def calibrate_k_star_rule(model: MusculoskeletalModel) -> float:
    """c of the K* rule: the geometric mean of K*_seed / S_j over the model's DOFs that
    carry the seed's Table 3-2 value (on MyoHand: 18 DOFs, c = 0.01251 rad^-1).

    Parameters
    ----------
    model : a model with seed DOFs.

    Returns
    -------
    float : c in rad^-1.

    Raises
    ------
    ModelError : the model has no seed DOF with K*.
    """
    table = model.dofs
    seeded = (table["k_star_from"] == "seed table 3-2").to_numpy()
    if not seeded.any():
        raise ModelError(f"model: {model.name!r} has no seed DOF to calibrate the K* rule on")
    ratio = (
        table["k_star_nm_per_rad"].to_numpy(dtype=float)[seeded] / k_star_rule_sums(model)[seeded]
    )
    return float(np.exp(np.log(ratio).mean()))


def k_star_table(model: MusculoskeletalModel, dofs: list[str] | None = None) -> pd.DataFrame:
    """K* per DOF with its source, the table a result folder carries (``k_star``).

    Parameters
    ----------
    model : the loaded model.
    dofs : DOF names (default: every DOF of the model).

    Returns
    -------
    pandas.DataFrame : columns dof, seed_name, role (controlled/held/other),
        k_star_nm_per_rad (the value used), source (``seed table 3-2``, ``table`` for a
        shipped or user DOF-table value, ``rule``), rule_sum_nm (S_j) and
        rule_k_star_nm_per_rad (c S_j, beside the seed value where both exist).
    """
    names = [model.dof_names[i] for i in model.dof_index(model.dof_names if dofs is None else dofs)]
    table = model.dofs.set_index("dof").loc[names]
    sums = k_star_rule_sums(model)[model.dof_index(names)]
    rule = K_STAR_RULE_C * sums
    given = table["k_star_nm_per_rad"].to_numpy(dtype=float)
    has = np.isfinite(given)
    role = np.where(table["controlled"], "controlled", np.where(table["held"], "held", "other"))
    return pd.DataFrame(
        {
            "dof": names,
            "seed_name": table["seed_name"].fillna("").to_numpy(),
            "role": role,
            "k_star_nm_per_rad": np.where(has, given, rule),
            "source": np.where(has, table["k_star_from"].to_numpy(), "rule"),
            "rule_sum_nm": sums,
            "rule_k_star_nm_per_rad": rule,
        }
    )


def uniform_k_star(model: MusculoskeletalModel, value: float = 1.0) -> MusculoskeletalModel:
    """A copy of ``model`` whose cDOFs all have K* = ``value`` N m/rad.

    Stiffness levels are multiples of K* (eq. 3-9), so with ``value = 1`` they are in
    N m/rad for every cDOF. That is the seed's protocol for Figs. 3-4 to 3-7 ("the range of
    desired stiffness for all DOFs was set to be from 0 to 2 Nm/rad with 0.5 Nm/rad
    increments"), as against Table 3-2's K*, which scales with the distal segment mass.

    Parameters
    ----------
    model : the loaded model (not changed; the copy shares its ``mj_model``).
    value : K* of every cDOF, N m/rad (> 0).

    Returns
    -------
    MusculoskeletalModel : the copy; its DOF table's ``k_star_from`` says ``uniform``.

    Raises
    ------
    ValueError : ``value`` is not a positive finite number.
    """
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"K*: {value!r} is not allowed; a positive number of N m/rad")
    dofs = model.dofs.copy()
    controlled = dofs["dof"].isin(model.controlled_dofs)
    dofs.loc[controlled, "k_star_nm_per_rad"] = float(value)
    dofs.loc[controlled, "k_star_from"] = "uniform"
    return replace(model, dofs=dofs, derived=dict(model.derived))


def k_star(model: MusculoskeletalModel, dofs: list[str] | None = None) -> np.ndarray:
    """Desired stiffness K* (N m/rad) of the given DOFs (default: the cDOFs): the seed's
    Table 3-2 value or a DOF-table value where there is one, else the rule
    K*_j = c S_j of the module doc.

    Parameters
    ----------
    model : the loaded model.
    dofs : DOF names (default: ``model.controlled_dofs``).

    Returns
    -------
    numpy.ndarray : (len(dofs),) K* in N m/rad.

    Raises
    ------
    ModelError : an unknown DOF name.
    """
    dofs = list(model.controlled_dofs if dofs is None else dofs)
    table = model.dofs.set_index("dof")
    names = [model.dof_names[i] for i in model.dof_index(dofs)]
    given = table.loc[names, "k_star_nm_per_rad"].to_numpy(dtype=float)
    if np.all(np.isfinite(given)):
        return given
    return k_star_table(model, names)["k_star_nm_per_rad"].to_numpy(dtype=float)

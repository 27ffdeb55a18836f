"""The model fields every kind that uses a model shares, and loading the model from them.

``model`` (a ``myo_sim`` name or an MJCF path), the user tables that override the derived
ones (``muscle_table``, ``dof_table``), and the DOF roles: ``controlled_dofs`` (the cDOFs,
with torque and stiffness rows) and ``held_dofs`` (locked at ``held_posture`` in the
inverse problem and the forward check, no rows). Defaults come from the model's DOF table
(``ocp.model.derive_dof_table``; on myoarm_r the shoulder and elbow are held). See docs/model.md.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Annotated, Literal

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from experiments.core.config import FieldError, checking
from ocp.input_files import read_text_file
from ocp.model import MusculoskeletalModel, load_model, source_content_key
from ocp.parameters import MuscleParameters, k_star_table, load_muscle_parameters, uniform_k_star

__all__ = [
    "ModelFields",
    "check_model_fields",
    "StiffnessUnit",
    "StiffnessUnitField",
    "configured_k_star_table",
    "load_configured_model",
    "load_configured_parameters",
    "model_fingerprint",
]


class ModelFields(BaseModel):
    """The model and its DOF roles as configured (mixed into a kind's ``Config``, before
    ``ExperimentConfig`` so that its fields come after ``name`` and ``kind``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    model: str = Field("myohand_r", description="myo_sim model name or MJCF path")
    muscle_table: str | None = Field(
        None, description="muscle-parameter CSV (default: shipped, else derived)"
    )
    dof_table: str | None = Field(
        None,
        description="DOF CSV overriding the derived table row by row (columns dof and any of "
        "k_star_nm_per_rad, controlled, held)",
    )
    controlled_dofs: list[str] | None = Field(
        None, min_length=1, description="the cDOFs (default: the DOF table's)"
    )
    held_dofs: list[str] | None = Field(
        None,
        description="DOFs locked at held_posture (default: the DOF table's; myoarm_r: shoulder "
        "and elbow); [] holds none",
    )
    held_posture: str | dict[str, float] = Field(
        "neutral", description="'neutral', a keyframe name of the model, or {dof: value}"
    )


#: the unit of a kind's stiffness levels
StiffnessUnit = Literal["k_star", "nm_per_rad"]

#: the ``stiffness_unit`` field of the kinds with stiffness levels (default ``"k_star"``)
StiffnessUnitField = Annotated[
    StiffnessUnit,
    Field(
        description="the unit of the stiffness levels: k_star (multiples of each cDOF's K*, "
        "Table 3-2) or nm_per_rad (K* = 1 N m/rad for every cDOF: the seed's protocol for "
        "Figs. 3-4 to 3-7, levels 0 to 2 N m/rad)",
    ),
]


def model_fingerprint(config: ModelFields) -> dict[str, str]:
    """What the configured model's results depend on beyond its fields' text, for a cache
    key (``experiments.sweep.chunk_store.config_fingerprint``'s ``extra``): the content of the
    model (``ocp.model.source_content_key``: the compiled model, mujoco and myo-sim
    versions; the file's SHA-256 for an ``.osim``) and of the user tables. An MJCF file or
    a table edited at the same path therefore makes a new key, never a stale hit.

    Raises
    ------
    ModelError : an unknown model or a missing model file.
    InputFileError : a user table that cannot be read.
    """
    from ocp.opensim.model import is_osim, resolve_osim

    if is_osim(config.model):
        content = hashlib.sha256(resolve_osim(config.model).read_bytes()).hexdigest()
    else:
        content = source_content_key(config.model)
    out = {"model_content": content}
    for name in ("muscle_table", "dof_table"):
        path = getattr(config, name)
        if path:
            read_text_file(path, name)  # one line naming the field when unreadable
            out[name] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return out


def load_configured_model(
    config: ModelFields, stiffness_unit: StiffnessUnit = "k_star"
) -> MusculoskeletalModel:
    """``ocp.model.load_model`` with the configured model, DOF table and roles.

    Parameters
    ----------
    config : a kind's config carrying the ``ModelFields``.
    stiffness_unit : ``"nm_per_rad"`` sets K* = 1 N m/rad on every cDOF
        (``ocp.parameters.uniform_k_star``), so that stiffness levels are in N m/rad.

    Returns
    -------
    MusculoskeletalModel

    Raises
    ------
    ocp.model.ModelError : an unknown model, DOF or posture, or conflicting roles.
    """
    model = load_model(
        config.model,
        config.controlled_dofs,
        config.held_dofs,
        config.held_posture,
        config.dof_table,
    )
    return uniform_k_star(model) if stiffness_unit == "nm_per_rad" else model


def load_configured_parameters(
    config: ModelFields, model: MusculoskeletalModel
) -> MuscleParameters:
    """The muscle table of ``model`` as configured.

    Parameters
    ----------
    config : a kind's config carrying the ``ModelFields``.
    model : the model loaded from it.

    Returns
    -------
    MuscleParameters : the user ``muscle_table`` if given, else the shipped or derived one.

    Raises
    ------
    ocp.model.ModelError : a named table that is missing or malformed.
    """
    return load_muscle_parameters(model, config.muscle_table)


def configured_k_star_table(model: MusculoskeletalModel) -> pd.DataFrame:
    """The ``k_star`` result table: K* of every DOF with its source.

    Parameters
    ----------
    model : the loaded model.

    Returns
    -------
    pandas.DataFrame : ``ocp.parameters.k_star_table`` of every DOF (source ``seed table
        3-2``, ``table`` or ``rule``).
    """
    return k_star_table(model)


def check_model_fields(config: ModelFields) -> MusculoskeletalModel:
    """The semantic checks of the ``ModelFields`` every kind with a model shares, for a
    kind's ``check()``: the model, the DOF names of ``controlled_dofs`` and ``held_dofs``,
    the ``dof_table`` file, the roles (a DOF both held and controlled, one named twice by
    an alias), the ``held_posture`` and the ``muscle_table`` file; each failure names its
    field.

    Parameters
    ----------
    config
        A kind's config carrying the ``ModelFields`` (an MJCF or myo_sim model).

    Returns
    -------
    MusculoskeletalModel
        The model as configured (``load_configured_model``).

    Raises
    ------
    FieldError
        The first field that fails.
    """
    with checking("model"):
        named = load_model(config.model)
    for field_name in ("controlled_dofs", "held_dofs"):
        names = getattr(config, field_name)
        if names is not None:
            with checking(field_name):
                named.dof_index(names)
    try:
        model = load_configured_model(config)
    except ValueError as exc:  # a ModelError starts with its field: "held_posture: ..."
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        match = re.match(r"([a-z_]+)(: | )", message)
        if match is None or match[1] not in ModelFields.model_fields:
            raise FieldError("model", message) from None
        rest = message[match.end() :] if match[2] == ": " else message
        raise FieldError(match[1], rest) from None
    with checking("muscle_table"):
        load_configured_parameters(config, model)
    return model

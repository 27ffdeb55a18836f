"""The config field types that several experiment kinds share, written once.

- :class:`ModelFields`, ``load_configured_model``, ... (``model.py``): the model, its DOF
  roles and muscle table;
- :class:`Weights` (``weights.py``): the static CME cost weights (eq. 3-7 to 3-10);
- ``StiffnessLevel`` (``stiffness.py``): ``"any"`` or a multiple of K*;
- :class:`OCPOptions` (``ocp.py``): the trajectory optimisation's options block.

A field type used by one kind only lives in that kind's package.
"""

from experiments.fields.model import (
    ModelFields,
    StiffnessUnitField,
    configured_k_star_table,
    load_configured_model,
    load_configured_parameters,
)
from experiments.fields.ocp import OCPOptions
from experiments.fields.stiffness import StiffnessLevel
from experiments.fields.weights import Weights

__all__ = [
    "ModelFields",
    "OCPOptions",
    "StiffnessLevel",
    "StiffnessUnitField",
    "Weights",
    "configured_k_star_table",
    "load_configured_model",
    "load_configured_parameters",
]

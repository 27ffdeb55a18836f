"""The schema of a kind in words: ``experiments schema KIND`` (field, type, bounds and default)."""

from __future__ import annotations

import types
import typing
from collections.abc import Sequence
from typing import Any

import yaml
from pydantic import (
    BaseModel,
    TypeAdapter,
)


def describe(
    config_type: type[BaseModel], prefix: str = "", defaults: BaseModel | None = None
) -> list[str]:
    """One line per field for ``experiments schema KIND``: the dotted name, the type in
    words with its bounds (``human_type``), the default and the description; a nested
    model's fields follow under its dotted name, with the defaults of the enclosing
    field's default (``executor: ExecutorConfig(workers=1)`` shows ``executor.workers``
    ``= 1``).

    Parameters
    ----------
    config_type
        The kind's ``Config`` (or a nested model).
    prefix
        Prepended to every field name (``"ocp."`` for the fields of ``ocp``).
    defaults
        An instance whose values are the defaults shown (None: the fields' own).

    Returns
    -------
    list of str
        ``"name: type = default  # description"`` per field.
    """
    lines = []
    for name, field in config_type.model_fields.items():
        annotation = field.annotation
        if defaults is not None:
            value, required = getattr(defaults, name), False
        else:
            required = field.is_required()
            value = None if required else field.get_default(call_default_factory=True)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            inner = value if isinstance(value, annotation) else None
            lines += describe(annotation, f"{prefix}{name}.", inner)
            continue
        default = "required" if required else _literal(value)
        text = f"{prefix}{name}: {human_type(annotation, field.metadata)} = {default}"
        lines.append(text + (f"  # {field.description}" if field.description else ""))
    return lines


def human_type(annotation: Any, metadata: Sequence[Any] = ()) -> str:
    """A field's type in words, with the bounds of its pydantic / annotated-types
    constraints: ``float >= 0``, ``int in [1, 9]``, ``finite float > 0``, ``list of str,
    at least 1``, ``one of: clarabel, osqp``, ``str or null``, ``mapping of str to list of
    float``. Validators and other pydantic internals are left out.

    Parameters
    ----------
    annotation
        The field's annotation (``FieldInfo.annotation``).
    metadata
        Its constraints (``FieldInfo.metadata``: ``Ge``, ``Le``, ``MinLen``, ...).

    Returns
    -------
    str
        The description of the type.
    """
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return human_type(args[0], [*args[1:], *metadata])
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        text = " or ".join(human_type(a) for a in options)
        text = _bounded(text, metadata) if len(options) == 1 else text
        return text + (" or null" if len(options) < len(args) else "")
    if origin is typing.Literal:
        return "one of: " + ", ".join(str(a) for a in args)
    if origin in (list, tuple, set, frozenset):
        item = human_type(args[0]) if args else "any"
        return _bounded(f"list of {f'({item})' if ' ' in item else item}", metadata)
    if origin is dict:
        key, value = (human_type(a) for a in args) if args else ("str", "any")
        return _bounded(f"mapping of {key} to {value}", metadata)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"{annotation.__name__} (fields: {', '.join(annotation.model_fields)})"
    if annotation is Any:
        return "any"
    name = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    return _bounded(name.replace("typing.", ""), metadata)


def _bounded(text: str, metadata: Sequence[Any]) -> str:
    """``text`` with the bounds and length limits found in ``metadata`` (any object with
    ``gt``/``ge``/``lt``/``le``/``min_length``/``max_length``/``allow_inf_nan``)."""
    bounds: dict[str, Any] = {}
    flat = []
    for item in metadata:  # a FieldInfo inside Annotated[...] carries its own metadata
        flat += [item, *getattr(item, "metadata", [])]
    for item in flat:
        for key in ("gt", "ge", "lt", "le", "min_length", "max_length", "allow_inf_nan"):
            value = getattr(item, key, None)
            if value is not None:
                bounds[key] = value
    if bounds.get("allow_inf_nan") is False:
        text = f"finite {text}"
    low = next(((sign, bounds[k]) for k, sign in (("gt", ">"), ("ge", ">=")) if k in bounds), None)
    high = next(((sign, bounds[k]) for k, sign in (("lt", "<"), ("le", "<=")) if k in bounds), None)
    if low and high:
        left, right = "(" if low[0] == ">" else "[", ")" if high[0] == "<" else "]"
        text += f" in {left}{_number(low[1])}, {_number(high[1])}{right}"
    elif low or high:
        sign, value = low or high
        text += f" {sign} {_number(value)}"
    lengths = [f"at least {bounds['min_length']}"] if "min_length" in bounds else []
    lengths += [f"at most {bounds['max_length']}"] if "max_length" in bounds else []
    if lengths:
        unit = "item" if text.startswith(("list", "mapping")) else "character"
        plural = "" if lengths == ["at least 1"] or lengths == ["at most 1"] else "s"
        text += f" of {' and '.join(lengths)} {unit}{plural}"
    return text


def _number(value: Any) -> str:
    """A bound as a short number: ``0``, ``0.5``, ``1e-08``."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _literal(value: Any) -> str:
    """A default or a bound as written in YAML (``null``, ``true``, ``0.5``, ``[any, 0]``)."""
    value = TypeAdapter(Any).dump_python(value, mode="json")  # models in lists too
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    return text.removesuffix("\n...").removesuffix("...").strip()

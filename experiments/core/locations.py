"""Where a config value came from, for one-line errors: ``FILE, line N`` or the
``--set PATH=VALUE`` override, and the fields allowed where an unknown one was given."""

from __future__ import annotations

import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    BaseModel,
)


def origin(source: str, loc: Sequence[str | int], overrides: Sequence[str] = ()) -> str:
    """Where the value at ``loc`` (a field path) came from, as a message prefix.

    Parameters
    ----------
    source
        The experiment file.
    loc
        The field path (keys and list indices), e.g. ``("stiffness", 0)``.
    overrides
        The ``--set PATH=VALUE`` items, in order.

    Returns
    -------
    str
        ``"--set PATH=VALUE"`` for the last override whose path and ``loc`` agree as far
        as both go (``--set stiffness=[-1]`` for ``stiffness.0``, ``--set
        ocp.solver=fatrop`` for ``ocp``); else ``"FILE, line N"`` of the node in the file
        (``field_line``), or ``"FILE"`` when the field is not written there.
    """
    path = [str(p) for p in loc]
    for item in reversed(list(overrides)):
        keys = item.partition("=")[0].split(".")
        n = min(len(keys), len(path))
        if n and keys[:n] == path[:n]:
            return f"--set {item}"
    parts = [int(p) if isinstance(p, str) and p.isdigit() else p for p in loc]
    line = field_line(source, tuple(parts))
    return f"{source}, line {line}" if line else source


def field_line(source: str, loc: tuple) -> int | None:
    """The 1-based line of the YAML node at ``loc`` (keys and list indices) in the file
    ``source``; the deepest existing ancestor's line when a part is missing (an override
    or a default), None when ``source`` is not a readable YAML file."""
    try:
        node = yaml.compose(Path(source).read_text())
    except (OSError, yaml.YAMLError):
        return None
    line = None
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            match = [(k, v) for k, v in node.value if k.value == str(part)]
            if not match:
                break
            key, node = match[0]
            line = key.start_mark.line + 1
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                break
            node = node.value[part]
            line = node.start_mark.line + 1
        else:
            break
    return line


def is_field(config_type: type[BaseModel], path: Sequence[str]) -> bool:
    """True when ``path`` (``["selection", "drop_movements"]``) is a field of
    ``config_type``, through nested models."""
    model: Any = config_type
    for part in path:
        fields = getattr(model, "model_fields", None)
        if not isinstance(fields, dict) or part not in fields:
            return False
        model = fields[part].annotation
    return True


def allowed_fields(config_type: type[BaseModel], loc: tuple) -> list[str]:
    """The fields of the model at ``loc`` (the path of an unknown key, less the key): through
    nested models, list items (an index), mapping values and the members of a union (the
    tag of a tagged union, or a member's class name, as pydantic puts them in ``loc``);
    empty when ``loc`` leads to no model."""
    annotation: Any = config_type
    for part in loc:
        annotation = _below(annotation, part)
        if annotation is None:
            return []
    model = _models(annotation)
    return list(model[0].model_fields) if len(model) == 1 else []


def _models(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models ``annotation`` may be (``Annotated`` and unions unwrapped)."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _models(args[0])
    if origin in (typing.Union, types.UnionType):
        return [m for a in args for m in _models(a)]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return []


def _below(annotation: Any, part: str | int) -> Any:
    """The annotation one ``loc`` step below ``annotation``, or None."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _below(args[0], part)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        field = annotation.model_fields.get(str(part))
        return None if field is None else field.annotation
    if origin in (list, tuple, set, frozenset) and isinstance(part, int) and args:
        return args[0]
    if origin is dict and len(args) == 2:
        return args[1]
    if origin in (typing.Union, types.UnionType):
        for option in args:  # the member a tagged union's tag or a class name picks
            tags = [getattr(m, "tag", None) for m in typing.get_args(option)[1:]]
            if part in tags or getattr(option, "__name__", None) == part:
                return option
        models = [m for a in args for m in _models(a)]
        named = [m for m in models if m.__name__ == part]
        if named:
            return named[0]
        return None
    return None

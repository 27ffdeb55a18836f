"""Names given twice (issue 26 item 4): one generic check of every list of a validated config,
at any depth; a field whose items may repeat carries ``REPEATS_ALLOWED`` in its metadata."""

from __future__ import annotations

from typing import Any

from pydantic import (
    BaseModel,
    TypeAdapter,
)

#: ``json_schema_extra`` key of a list field whose items may repeat (one value per channel);
#: every other list holds distinct items (``repeated_item``)
REPEATS_ALLOWED = "repeats_allowed"


#: a repeated item: its field path (with the index of the second occurrence) and the message
_Repeated = tuple[tuple[str | int, ...], str]


def repeated_item(config: BaseModel) -> _Repeated | None:
    """The first item given twice in a list of ``config``, at any depth: every list field
    (DOFs, muscles, movements, levels, modes, ...), every list inside a mapping field
    (``levels: {dof: [...]}``) and inside a nested model or a list of models, except a field
    marked ``json_schema_extra={REPEATS_ALLOWED: True}``. Numbers compare by value (``1`` and
    ``1.0`` are the same level), models by their fields.

    Parameters
    ----------
    config
        A validated config (or any pydantic model).

    Returns
    -------
    tuple or None
        ``(loc, message)``: the field path with the index of the second occurrence, and
        ``"'x' is given twice (items 0 and 1); allowed: each item once"``; None when every
        list holds distinct items.
    """
    for name, field in type(config).model_fields.items():
        extra = field.json_schema_extra
        if isinstance(extra, dict) and extra.get(REPEATS_ALLOWED):
            continue
        found = _repeated_in(getattr(config, name), (name,))
        if found is not None:
            return found
    return None


def _repeated_in(value: Any, loc: tuple[str | int, ...]) -> _Repeated | None:
    """``repeated_item`` of one field value at ``loc``."""
    if isinstance(value, BaseModel):
        found = repeated_item(value)
        return None if found is None else ((*loc, *found[0]), found[1])
    if isinstance(value, dict):
        for key, item in value.items():
            found = _repeated_in(item, (*loc, str(key)))
            if found is not None:
                return found
        return None
    if not isinstance(value, list):
        return None
    seen: dict[Any, int] = {}
    for i, item in enumerate(value):
        if isinstance(item, BaseModel | dict):
            found = _repeated_in(item, (*loc, i))
            if found is not None:
                return found
        key = _item_key(item)
        if key in seen:
            shown = f"item {i}" if isinstance(item, BaseModel | dict) else repr(item)
            return (
                (*loc, i),
                f"{shown} is given twice (items {seen[key]} and {i}); allowed: each item once",
            )
        seen[key] = i
    return None


def _item_key(item: Any) -> Any:
    """What two list items are compared by: a number's value, a model's or a mapping's
    JSON, anything else itself (its repr when unhashable)."""
    if isinstance(item, bool):
        return ("bool", item)
    if isinstance(item, int | float):
        return float(item)
    if isinstance(item, BaseModel | dict | list):
        return TypeAdapter(Any).dump_json(item).decode()
    try:
        hash(item)
    except TypeError:
        return repr(item)
    return item

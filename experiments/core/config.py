"""Loading and validating experiment YAML files.

Every experiment kind defines a pydantic model derived from ``ExperimentConfig``
(unknown keys are rejected) and may override ``ExperimentConfig.check`` with the semantic
checks the schema cannot make (names that must exist in the model or a library, files
that must exist and parse). Errors come out as one line naming where the value came from
(the file and line, or the ``--set`` override) and the field.

This module imports no solver stack (only yaml and pydantic), so that ``experiments list``
and ``validate`` of a malformed file answer at once.
"""

from __future__ import annotations

import contextlib
import difflib
import re
import sys
import types
import typing
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
)


class ConfigError(ValueError):
    """A malformed or invalid experiment file; the message is one line naming the field.

    The experiments layer's input error. It does not derive from ``ocp.errors.InputError``
    (the input error of the layers below), because this module imports no solver stack;
    ``is_input_error`` recognises both.
    """


def is_input_error(exc: BaseException) -> bool:
    """Whether ``exc`` is one of the toolkit's own input errors (bad input, exit 2): a
    ``ConfigError`` or an ``ocp.errors.InputError`` (``ModelError``, ``JointAngleError``,
    ``InputFileError``, ``EMGError``, ...). Any other exception, a plain ``ValueError``
    included, is not: it is a bug. ``ocp.errors`` is looked up only when it was imported
    (no ``InputError`` can have been raised otherwise), so this costs no import.

    Parameters
    ----------
    exc
        The exception.

    Returns
    -------
    bool
        True for an input error.
    """
    if isinstance(exc, ConfigError):
        return True
    errors = sys.modules.get("ocp.errors")
    return errors is not None and isinstance(exc, errors.InputError)


class FieldError(ConfigError):
    """A value the schema accepts but a semantic check rejects (``ExperimentConfig.check``):
    the dotted ``field`` path and the ``reason``; the loader prefixes where the value came
    from (``experiment_files.check_config``)."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"field '{field}': {reason}")


@contextlib.contextmanager
def checking(field: str) -> Iterator[None]:
    """Run a semantic check of ``field``: an input error (``is_input_error``: a
    ``ModelError``, an ``InputFileError``, ...) or an ``OSError`` raised inside becomes a
    ``FieldError`` of that field. Any other exception (a plain ``ValueError`` too) is a bug
    of the check and propagates as it is (exit 1).

    A leading ``"<word>: "`` of the message is dropped when ``<word>`` is a lower-case
    field-like word (``"dof: unknown dof 'wrist'"`` under ``controlled_dofs``) or the
    field itself, and a leading ``"<field>.<key>: "`` becomes the field
    (``levels.mcp2_flexion_r``).

    Parameters
    ----------
    field
        The dotted path of the field being checked (``"sampling.hold_dofs"``).

    Raises
    ------
    FieldError
        The check failed.
    """
    try:
        yield
    except FieldError:
        raise
    except OSError as exc:  # a file that cannot be read
        name = exc.filename if exc.filename is not None else "file"
        raise FieldError(field, f"cannot read {name} ({exc.strerror or exc})") from None
    except ValueError as exc:
        if not is_input_error(exc):
            raise
        text = str(exc).strip()
        message = text.splitlines()[0] if text else type(exc).__name__
        name = field
        head, sep, rest = message.partition(": ")
        if sep and " " not in head:
            if head.startswith(f"{field}."):
                name, message = head, rest
            elif head in (field, field.rsplit(".", 1)[-1]) or re.fullmatch(r"'?[a-z_]+'?", head):
                message = rest
        raise FieldError(name, message) from None


# One safe path component: no separator, never "." or ".." and never hidden (a leading dot
# would collide with the runner's ``.<name>.partial-<pid>`` siblings).
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"

#: largest ``seed`` of a config: kinds derive seeds from it by adding offsets (cpg_fit's
#: SciPy route: seed + 1000 k + s), and SciPy's legacy RandomState takes at most 2^32 - 1
SEED_MAX = 2**31 - 1
#: largest block weight of the static CME cost. Only the weights' ratios matter (the
#: minimizer is unchanged by a common factor), and the chosen ones span 1e-4..1 (docs/model.md);
#: 1e6 keeps every squared, normalized row far from overflow (an unbounded weight gave NaN
#: objectives, issue 17).
WEIGHT_MAX = 1e6
#: the largest stiffness level of every kind, as a multiple of K* (the seed's end at 2)
MAX_STIFFNESS = 10.0


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects a key given twice in one mapping (PyYAML keeps the
    last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"duplicate key {key!r} (first at line {first})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def load_yaml_text(text: str) -> Any:
    """``yaml.safe_load`` that rejects duplicate keys (``yaml.YAMLError``, with the line) and
    turns nesting too deep for the parser into a ``yaml.YAMLError`` too.

    Raises
    ------
    yaml.YAMLError
        Malformed YAML, a duplicate key, or nesting deeper than the parser's recursion.
    """
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError:
        raise yaml.YAMLError("nested too deeply (lists or mappings inside each other)") from None


class ExperimentConfig(BaseModel):
    """Fields every experiment has. Kinds add their own and set ``kind`` to a Literal."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(
        max_length=100,
        description="result folder name: one path component of letters, digits, '_', '.' "
        "and '-', starting with a letter or digit (so never '.', '..' or a path)",
    )
    kind: str = Field(description="experiment kind, see `experiments list`")
    seed: int = Field(
        0, ge=0, le=SEED_MAX, description="random seed for everything stochastic, 0 to 2^31 - 1"
    )
    description: str = ""

    def check(self) -> None:
        """Semantic checks run before anything is written, by ``validate`` and by ``run``
        alike (``experiment_files.check_config``): whatever the schema cannot see and
        ``run`` would otherwise reject later (a model, DOF, muscle or movement name that does
        not exist, a file that is missing or does not parse, a posture outside the range).
        Cheap: name lists and small files, never a solve. A kind overrides this; the base
        checks nothing more than the schema.

        Raises
        ------
        FieldError
            One line naming the field (wrap each check in ``with checking("field"):``).
        """

    @field_validator("name")
    @classmethod
    def _one_path_component(cls, name: str) -> str:
        if not re.fullmatch(NAME_PATTERN, name):
            raise ValueError(
                f"{name!r} is not one safe folder name (allowed: letters, digits, '_', '.' "
                "and '-', starting with a letter or digit; never '.', '..' or a path)"
            )
        return name


def read_yaml(path: Path) -> dict[str, Any]:
    """Parse a YAML mapping; malformed YAML gives a one-line error with the line number."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        byte = exc.object[exc.start : exc.start + 1].hex()
        raise ConfigError(
            f"{path}: not UTF-8 text (byte 0x{byte} at position {exc.start}); save it as UTF-8"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = load_yaml_text(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc) or "invalid syntax"
        raise ConfigError(f"{path}: malformed YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of fields at the top level")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``--set path.to.key=value`` overrides; the value is read as YAML (``1e-3``,
    ``[0, 1]``, ``{solver: fatrop}``). Unknown keys are caught by validation afterwards."""
    data = dict(data)
    for item in overrides:
        path, sep, text = item.partition("=")
        if not sep or not path:
            raise ConfigError(f"--set {item!r}: expected path.to.key=value")
        try:
            value = load_yaml_text(text)
        except yaml.YAMLError:
            raise ConfigError(f"--set {item!r}: the value is not valid YAML") from None
        node = data
        keys = path.split(".")
        for key in keys[:-1]:
            child = node.get(key)
            child = dict(child) if isinstance(child, dict) else {}
            node[key] = child
            node = child
        node[keys[-1]] = value
    return data












def validate(
    config_type: type[ExperimentConfig],
    data: dict[str, Any],
    source: str,
    overrides: Sequence[str] = (),
) -> Any:
    """Build ``config_type`` from ``data``; the first error becomes a one-line ConfigError
    that starts with where the value came from (``origin``): the ``--set`` override of
    that field, else the file and line."""
    try:
        config = config_type.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        message = str(err["msg"]).removeprefix("Value error, ")
        if not loc:  # a check of the whole config: its message names the field first
            head, sep, rest = message.partition(": ")
            if sep and _is_field(config_type, head.split(".")):
                loc, message = tuple(head.split(".")), rest
        field = ".".join(str(p) for p in loc) or "(top level)"
        where = origin(source, loc, overrides)
        if err["type"] == "extra_forbidden":
            allowed = _allowed_fields(config_type, err["loc"][:-1])
            close = difflib.get_close_matches(str(err["loc"][-1]), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            listed = ", ".join(allowed) if allowed else "see `experiments schema` of the kind"
            raise ConfigError(
                f"{where}: unknown field '{field}'{hint or ';'} allowed: {listed}"
            ) from None
        raise ConfigError(f"{where}: field '{field}': {message}") from None
    repeated = repeated_item(config)
    if repeated is not None:
        loc, message = repeated
        where = origin(source, loc, overrides)
        field = ".".join(str(p) for p in loc[:-1])
        raise ConfigError(f"{where}: field '{field}': {message}")
    return config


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


def _is_field(config_type: type[BaseModel], path: Sequence[str]) -> bool:
    """True when ``path`` (``["selection", "drop_movements"]``) is a field of
    ``config_type``, through nested models."""
    model: Any = config_type
    for part in path:
        fields = getattr(model, "model_fields", None)
        if not isinstance(fields, dict) or part not in fields:
            return False
        model = fields[part].annotation
    return True


def _allowed_fields(config_type: type[BaseModel], loc: tuple) -> list[str]:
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

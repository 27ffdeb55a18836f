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
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
)

from experiments.core.locations import allowed_fields, is_field, origin
from experiments.core.repeats import repeated_item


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
            if sep and is_field(config_type, head.split(".")):
                loc, message = tuple(head.split(".")), rest
        field = ".".join(str(p) for p in loc) or "(top level)"
        where = origin(source, loc, overrides)
        if err["type"] == "extra_forbidden":
            allowed = allowed_fields(config_type, err["loc"][:-1])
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

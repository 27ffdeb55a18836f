"""Loading and validating experiment YAML files.

Every experiment kind defines a pydantic model derived from ``ExperimentConfig``
(unknown keys are rejected). Errors come out as one line naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    field_validator,
)

from problems.static_cme import CMEWeights


class ConfigError(ValueError):
    """A malformed or invalid experiment file; the message is one line naming the field."""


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

    @field_validator("name")
    @classmethod
    def _one_path_component(cls, name: str) -> str:
        if not re.fullmatch(NAME_PATTERN, name):
            raise ValueError(
                f"{name!r} is not one safe folder name (allowed: letters, digits, '_', '.' "
                "and '-', starting with a letter or digit; never '.', '..' or a path)"
            )
        return name


class _WeightsBase(BaseModel):
    """Block weights of the static CME cost after normalization, shared by every CME
    experiment kind: generated field by field from ``problems.static_cme.CMEWeights``
    (names, defaults and ranges), so a weight added there is configurable here."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    def cme(self) -> CMEWeights:
        """The library's ``CMEWeights`` of these values."""
        return CMEWeights(**self.model_dump())


def _weight_range(metadata: Any) -> str:
    low = f"({metadata['gt']:g}" if "gt" in metadata else f"[{metadata['ge']:g}"
    return f"{low}, {WEIGHT_MAX:g}]"


Weights = create_model(
    "Weights",
    __base__=_WeightsBase,
    **{
        f.name: (
            float,
            Field(
                f.default,
                allow_inf_nan=False,
                le=WEIGHT_MAX,
                description=f"block weight, {_weight_range(f.metadata)}",
                **f.metadata,
            ),
        )
        for f in dataclasses.fields(CMEWeights)
    },
)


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


def describe(config_type: type[BaseModel], prefix: str = "") -> list[str]:
    """One line per field: dotted name, type, default and description (``schema KIND``)."""
    lines = []
    for name, field in config_type.model_fields.items():
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            lines += describe(annotation, f"{prefix}{name}.")
            continue
        plain = isinstance(annotation, type)
        kind = annotation.__name__ if plain else str(annotation).replace("typing.", "")
        default = (
            "required"
            if field.is_required()
            else repr(field.get_default(call_default_factory=True))
        )
        text = f"{prefix}{name}: {kind} = {default}"
        lines.append(text + (f"  # {field.description}" if field.description else ""))
    return lines


def validate(config_type: type[ExperimentConfig], data: dict[str, Any], source: str) -> Any:
    """Build ``config_type`` from ``data``; the first error becomes a one-line ConfigError."""
    try:
        return config_type.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        line = field_line(source, err["loc"])
        where = f"{source}, line {line}" if line else source
        if err["type"] == "extra_forbidden":
            allowed = _allowed_fields(config_type, err["loc"][:-1])
            close = difflib.get_close_matches(str(err["loc"][-1]), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"{where}: unknown field '{field}'{hint} allowed: {', '.join(allowed)}"
            ) from None
        message = str(err["msg"]).removeprefix("Value error, ")
        raise ConfigError(f"{where}: field '{field}': {message}") from None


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


def _allowed_fields(config_type: type[BaseModel], loc: tuple) -> list[str]:
    model: Any = config_type
    for part in loc:
        field = getattr(model, "model_fields", {}).get(part)
        annotation = getattr(field, "annotation", None)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            model = annotation
        else:
            return []
    return list(getattr(model, "model_fields", {}))

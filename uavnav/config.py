"""Typed configs: YAML mappings loaded into dataclasses, checked key by key.

A config schema is a (frozen) dataclass whose field types are the truth about the file: ``int``,
``float``, ``bool``, ``str``, ``Literal[...]``, ``Enum`` subclasses, ``tuple[...]``, ``list[...]``,
``dict[str, ...]``, ``X | None`` and nested dataclasses. Ranges are declared with :func:`setting`.
Any mismatch raises :class:`~uavnav.errors.ConfigError` with one line that names the file, the key,
the value and what was expected, e.g.::

    configs/train/x.yaml: key 'maddpg.lr': got -1, expected a number > 0

Cross-field rules live in a schema's ``__post_init__``, which raises :class:`InvalidValue`.
"""

import dataclasses
import enum
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from uavnav.errors import ConfigError

T = TypeVar("T")

_RANGE_KEY = "uavnav.range"


class InvalidValue(ValueError):
    """Raised by a schema's ``__post_init__``: ``key`` (relative to the schema) holds a bad value."""

    def __init__(self, key: str, value: object, expected: str) -> None:
        super().__init__(f"key '{key}': got {value!r}, expected {expected}")
        self.key = key
        self.value = value
        self.expected = expected


@dataclasses.dataclass(frozen=True)
class _Range:
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def violated_by(self, value: float) -> bool:
        return (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )

    def describe(self) -> str:
        parts = []
        for op, bound in ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le)):
            if bound is not None:
                parts.append(f"{op} {bound:g}")
        return " and ".join(parts)


def setting(
    default: Any = dataclasses.MISSING,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field with an optional numeric range, checked when a file is loaded."""
    metadata = {_RANGE_KEY: _Range(gt=gt, ge=ge, lt=lt, le=le)}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def load_config(path: str | Path, schema: type[T]) -> T:
    """Read the YAML file at ``path`` into an instance of the dataclass ``schema``."""
    path = Path(path)
    return from_mapping(schema, read_yaml(path), source=str(path))


def read_yaml(path: Path) -> object:
    """The parsed YAML document at ``path`` (an empty file is an empty mapping), or a one-line
    :class:`ConfigError` for a missing, unreadable or malformed file."""
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise ConfigError(f"{path}: not valid YAML{line}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot be read ({exc})") from None
    return {} if data is None else data


def from_mapping(schema: type[T], data: object, source: str = "<config>") -> T:
    """Build ``schema`` from an already parsed mapping; errors name ``source``."""
    try:
        return typing.cast(T, _convert(data, schema, ""))
    except _Mismatch as exc:
        raise ConfigError(f"{source}: {exc}") from None


def to_mapping(config: object) -> dict[str, Any]:
    """The plain YAML-ready mapping of a config instance (enums as values, tuples as lists)."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise TypeError(f"expected a dataclass instance, got {type(config).__name__}")
    return typing.cast(dict[str, Any], _plain(config))


def dump_yaml(config: object) -> str:
    """The YAML text of a config instance, loadable again by :func:`load_config`."""
    return yaml.safe_dump(to_mapping(config), sort_keys=False)


class _Mismatch(Exception):
    pass


def _fail(key: str, value: object, expected: str) -> typing.NoReturn:
    raise _Mismatch(f"key '{key or '<top level>'}': got {value!r}, expected {expected}")


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _convert(value: object, hint: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return _convert_dataclass(value, hint, key)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return _convert(value, option, key)
            except _Mismatch as exc:
                errors.append(exc)
        if len(options) == 1:
            raise errors[0]
        _fail(key, value, " or ".join(_describe(o) for o in options))
    if origin is typing.Literal:
        if value in args and not (isinstance(value, bool) and not any(isinstance(a, bool) for a in args)):
            return value
        _fail(key, value, "one of " + ", ".join(repr(a) for a in args))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        for member in hint:
            if member.value == value:
                return member
        _fail(key, value, "one of " + ", ".join(repr(m.value) for m in hint))
    if hint is bool:
        if isinstance(value, bool):
            return value
        _fail(key, value, "true or false")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        _fail(key, value, "an integer")
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        _fail(key, value, "a number")
    if hint is str:
        if isinstance(value, str):
            return value
        _fail(key, value, "a string")
    if hint is Any:
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            _fail(key, value, f"a list ({_describe(hint)})")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            _fail(key, value, f"a list of {len(args)} items")
        return tuple(_convert(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is list:
        if not isinstance(value, list | tuple):
            _fail(key, value, f"a list ({_describe(hint)})")
        return [_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, Mapping):
            _fail(key, value, "a mapping")
        return {
            _convert(k, args[0], f"{key} (a key)"): _convert(v, args[1], _join(key, str(k)))
            for k, v in value.items()
        }
    raise TypeError(f"config schema type {hint!r} at '{key}' is not supported")


def _convert_dataclass(value: object, schema: type, key: str) -> object:
    if not isinstance(value, Mapping):
        _fail(key, value, f"a mapping of {schema.__name__} settings")
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    unknown = [k for k in value if k not in fields]
    if unknown:
        _fail(_join(key, str(unknown[0])), value[unknown[0]], "no such key; known keys: " + ", ".join(fields))
    hints = typing.get_type_hints(schema)
    kwargs = {}
    for name, field in fields.items():
        sub_key = _join(key, name)
        if name not in value:
            if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
                raise _Mismatch(f"key '{sub_key}': missing, expected {_describe(hints[name])}")
            continue
        converted = _convert(value[name], hints[name], sub_key)
        bounds = field.metadata.get(_RANGE_KEY)
        if bounds is not None and isinstance(converted, int | float) and bounds.violated_by(converted):
            _fail(sub_key, value[name], f"a number {bounds.describe()}")
        kwargs[name] = converted
    try:
        return schema(**kwargs)
    except InvalidValue as exc:
        _fail(_join(key, exc.key), exc.value, exc.expected)


def _describe(hint: Any) -> str:
    if isinstance(hint, type):
        if dataclasses.is_dataclass(hint):
            return f"a mapping of {hint.__name__} settings"
        if issubclass(hint, enum.Enum):
            return "one of " + ", ".join(repr(m.value) for m in hint)
        return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
            hint, hint.__name__
        )
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(hint))
    if origin in (list, tuple):
        return "a list"
    return str(hint)


def _plain(value: object) -> object:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value

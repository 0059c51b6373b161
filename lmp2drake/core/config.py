"""Typed parameter dataclasses from YAML/TOML, with strict validation and dotted overrides.

Every subsystem keeps its parameters in a dataclass whose fields carry their unit in the
name (``spring_N_per_mm``) or in the field metadata. :func:`from_dict` builds one from a
nested mapping and rejects missing, unknown, non-numeric, negative and non-finite values
with an :class:`~lmp2drake.core.errors.InputError` naming the dotted key. :func:`apply_overrides`
applies ``--set key=value`` strings the same way.

Field metadata understood here (``dataclasses.field(metadata=...)``):

- ``min`` / ``max``: inclusive bounds (default ``min=0``: values are non-negative; default
  ``max`` and, with ``allow_negative``, ``min``: +-:data:`MAX_MAGNITUDE`);
- ``allow_negative=True``: no lower bound (coordinates, offsets, coefficients);
- ``choices``: allowed strings.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Mapping, TypeVar

import yaml

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from lmp2drake.core.errors import InputError

T = TypeVar("T")


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe YAML loader that refuses a key repeated in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                repeated = key in seen
            except TypeError:
                continue            # an unhashable key: the base class reports it
            if repeated:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (also earlier in this mapping)",
                    key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# Parsed files per process, keyed by their suffix and text (a study worker reads the same car
# file for every run; an edited file has another key). Callers get deep copies, so the cached
# mapping never changes. Size: docs/assumptions.d/studies.md.
_PARSED: dict = {}
_PARSED_SIZE = 16


def load_mapping(path: str | Path) -> dict:
    """Read a YAML or TOML file into a dict; malformed files (undecodable bytes, repeated
    keys, bad syntax) raise InputError. A file whose text was parsed before in this process
    is not parsed again (a deep copy of that result)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"{path}: cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: expected UTF-8 text, found undecodable bytes at byte "
                         f"{exc.start}") from None
    key = (path.suffix.lower(), text)
    if key in _PARSED:
        return copy.deepcopy(_PARSED[key])
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"{path}{line}: malformed YAML ({problem})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping at the top level, found {type(data).__name__}")
    if len(_PARSED) >= _PARSED_SIZE:
        _PARSED.pop(next(iter(_PARSED)))
    _PARSED[key] = copy.deepcopy(data)
    return data


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _unwrap_optional(tp: Any) -> tuple[Any, bool]:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return tp, False


# Magnitude ceiling of a number field without its own "max"/"min": far above any physical
# value in the project's SI parameters (the largest are stiffnesses of ~1e7 N/m and seeds
# up to 2**32), far below the values (1e308) whose products overflow to inf inside a run.
MAX_MAGNITUDE = 1e12


def _check_number(value: Any, key: str, meta: Mapping, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise InputError(f"{source}: {key}: expected a number, found {value!r}") from None
        else:
            raise InputError(f"{source}: {key}: expected a number, found {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{source}: {key}: expected a finite number, found {value}")
    lo = -MAX_MAGNITUDE if meta.get("allow_negative") else meta.get("min", 0.0)
    hi = meta.get("max", MAX_MAGNITUDE)
    if lo is not None and value < lo:
        what = "a non-negative number" if lo == 0.0 else f"a value >= {lo}"
        raise InputError(f"{source}: {key}: expected {what}, found {value}")
    if hi is not None and value > hi:
        raise InputError(f"{source}: {key}: expected a value <= {hi}, found {value}")
    return value


def _convert(tp: Any, value: Any, key: str, meta: Mapping, source: str) -> Any:
    tp, optional = _unwrap_optional(tp)
    if value is None:
        if optional:
            return None
        raise InputError(f"{source}: {key}: expected a value, found null")
    if _is_dataclass_type(tp):
        if not isinstance(value, Mapping):
            raise InputError(f"{source}: {key}: expected a mapping, found {value!r}")
        return from_dict(tp, value, source=source, prefix=f"{key}.")
    origin = typing.get_origin(tp)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise InputError(f"{source}: {key}: expected a list, found {value!r}")
        args = typing.get_args(tp)
        item_tp = args[0] if args else Any
        items = [_convert(item_tp, v, f"{key}[{i}]", meta, source) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if tp is float:
        return _check_number(value, key, meta, source)
    if tp is int:
        num = _check_number(value, key, meta, source)
        if num != int(num):
            raise InputError(f"{source}: {key}: expected a whole number, found {value!r}")
        return int(num)
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise InputError(f"{source}: {key}: expected true or false, found {value!r}")
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"{source}: {key}: expected a string, found {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise InputError(f"{source}: {key}: expected one of {', '.join(choices)}, found {value!r}")
        return value
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise InputError(f"{source}: {key}: expected a mapping, found {value!r}")
        return dict(value)
    return value


def from_dict(cls: type[T], data: Mapping, *, source: str = "parameters", prefix: str = "",
              partial: bool = False) -> T:
    """Build dataclass ``cls`` from ``data``; every field must be present unless ``partial``.

    With ``partial=True`` missing fields take their dataclass defaults.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"{source}: {prefix}{unknown[0]}: unknown key (expected one of "
                         f"{', '.join(sorted(names))})")
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        if f.name not in data:
            if partial or f.metadata.get("optional"):
                continue
            raise InputError(f"{source}: {key}: missing key")
        kwargs[f.name] = _convert(hints[f.name], data[f.name], key, f.metadata, source)
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if callable(check):
        check(source)
    return obj


def to_dict(obj: Any) -> Any:
    """A dataclass tree as plain dicts/lists (for YAML/JSON output)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def load(cls: type[T], path: str | Path) -> T:
    """Load dataclass ``cls`` from a YAML/TOML file with strict validation."""
    return from_dict(cls, load_mapping(path), source=str(path))


def parse_override(text: str) -> tuple[str, str]:
    """Split ``key=value``; a malformed override raises InputError."""
    if "=" not in text:
        raise InputError(f"--set {text!r}: expected key=value")
    key, value = text.split("=", 1)
    key, value = key.strip(), value.strip()
    if not key or not value or any(not part for part in key.split(".")):
        raise InputError(f"--set {text!r}: expected key=value with a dotted key")
    return key, value


def apply_overrides(obj: T, overrides: list[str] | tuple[str, ...] | Mapping[str, Any],
                    *, source: str = "--set") -> T:
    """Return a copy of dataclass ``obj`` with dotted-key overrides applied and validated."""
    if isinstance(overrides, Mapping):
        items = [(k, v) for k, v in overrides.items()]
    else:
        items = [parse_override(t) for t in overrides]
    data = to_dict(obj)
    for key, raw in items:
        parts = key.split(".")
        node = data
        for i, part in enumerate(parts[:-1]):
            if not isinstance(node, dict) or part not in node or not isinstance(node[part], dict):
                raise InputError(f"{source}: {key}: unknown key")
            node = node[part]
        if not isinstance(node, dict) or parts[-1] not in node:
            raise InputError(f"{source}: {key}: unknown key")
        if isinstance(raw, str):
            try:
                parsed = yaml.safe_load(raw)
            except yaml.YAMLError:
                parsed = raw
            if isinstance(parsed, str):
                low = parsed.strip().lower()
                if low in ("nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "-infinity"):
                    parsed = float(low.replace("infinity", "inf"))
        else:
            parsed = raw
        node[parts[-1]] = parsed
    return from_dict(type(obj), data, source=source)


def get_dotted(obj: Any, key: str) -> Any:
    """Value of a dotted key in a dataclass tree."""
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj

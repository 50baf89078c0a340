"""TOML -> typed, frozen, validated dataclasses, with one-line errors that name file, key and expectation.

Field types understood: bool, int, float, str, Path, Literal[...], X | None, tuple[X, ...], tuple[X, Y],
dict[str, X] and nested dataclasses. Ranges come from ``field(metadata=bounds(ge=..., ...))``; a
dataclass's own ``__post_init__`` may raise ValueError for cross-field rules. In ``dict[str, D]`` a
missing ``name`` field of ``D`` is filled from the table key.

Every number must also lie within +-``MAX_MAGNITUDE`` (fields add tighter bounds): no quantity of
a robot config or profile comes near it, and a typo such as ``1e300`` must not reach a register.
Files are UTF-8; a file that is not, or that nests too deeply to parse, is a ConfigError.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from robot_hal.errors import ConfigError

T = TypeVar("T")

# The largest magnitude a number without an explicit upper bound may have.
MAX_MAGNITUDE = 1e9


def bounds(ge: float | None = None, gt: float | None = None, le: float | None = None,
           lt: float | None = None) -> dict:
    """Field metadata with the numeric range a value must lie in."""
    return {"bounds": (ge, gt, le, lt)}


def read_text(path: Path | str) -> str:
    """A UTF-8 text file; a missing, unreadable or non-UTF-8 file raises ConfigError naming it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})") from None


def read_toml(path: Path | str) -> dict:
    """Parse a TOML file; an unreadable or malformed file raises ConfigError naming it."""
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: an integer of > 4300 digits
        raise ConfigError(f"{path}: not valid TOML ({str(e)[:80]})") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid TOML (nested too deeply)") from None


SHIPPED_PREFIX = "devlearn:"


def read_robot_toml(path: Path | str) -> dict:
    """A robot TOML with its ``extends`` resolved: the file named there (``"devlearn:body.toml"`` for a
    shipped description, else a path relative to this file) is read first and this file's tables merged
    over it, key by key. So the sim's and the emulated robot's configs say only how they differ from
    the one robot description; a file without ``extends`` stands alone."""
    path = Path(path)
    data = read_toml(path)
    seen, current = {path.resolve()}, path
    while "extends" in data:
        ref = data.pop("extends")
        if not isinstance(ref, str) or not ref:
            raise ConfigError(f"{current}: extends: expected the path of a robot TOML or \"devlearn:NAME.toml\"")
        if ref.startswith(SHIPPED_PREFIX):
            from devlearn_config import shipped  # shipped data, the one package every layer may read

            base = shipped(ref[len(SHIPPED_PREFIX):])
        else:
            base = current.parent / ref
        if base.resolve() in seen:
            raise ConfigError(f"{path}: extends: a cycle through {base}")
        seen.add(base.resolve())
        data = merge(read_toml(base), data)  # the base's own extends, if any, is resolved next
        current = base
    return data


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")  # json.loads would keep the last one silently
        out[key] = value
    return out


def read_json(path: Path | str) -> Any:
    """Parse a JSON file (one we wrote: config.json, a checkpoint manifest, a calibration); an
    unreadable or malformed file, or an object that repeats a key, raises ConfigError naming it.
    The caller checks the shape."""
    text = read_text(path)
    try:
        return json.loads(text, object_pairs_hook=_no_duplicate_keys)
    except ValueError as e:  # JSONDecodeError, a repeated key, or an integer of > 4300 digits
        raise ConfigError(f"{path}: not valid JSON ({str(e)[:80]})") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid JSON (nested too deeply)") from None


def load(cls: type[T], path: Path | str, section: str | None = None) -> T:
    """Read a robot TOML ``path`` (its ``extends`` resolved; optionally one top-level table) into ``cls``."""
    data: Any = read_robot_toml(path)
    if section is not None:
        if section not in data:
            raise ConfigError(f"{path}: {section}: missing table")
        data = data[section]
    return build(cls, data, source=str(path), key=section or "")


def build(cls: type[T], data: Any, *, source: str = "<config>", key: str = "") -> T:
    """Convert plain data (as from TOML) into ``cls``, raising ConfigError on the first problem."""
    return _convert(cls, data, source, key)


def merge(base: Mapping, override: Mapping) -> dict:
    """Deep-merge two plain TOML tables: tables merge key by key, any other value replaces."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def to_plain(obj: Any) -> Any:
    """A config object back to TOML-able plain data (for writing the config a run used)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if getattr(obj, f.name) is not None}
    if isinstance(obj, Mapping):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple | list):
        return [to_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _fail(source: str, key: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: {key or '(top level)'}: {msg}")


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def describe(value: Any) -> str:
    """A value as an error line shows it: its repr, cut to 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _convert_dataclass(tp, value, source, key)
    if origin in (Union, types.UnionType):
        members = [a for a in get_args(tp) if a is not type(None)]
        if value is None and len(members) < len(get_args(tp)):
            return None
        if len(members) == 1:
            return _convert(members[0], value, source, key)
        for m in members:
            try:
                return _convert(m, value, source, key)
            except ConfigError:
                continue
        raise _fail(source, key, f"expected one of {members}, got {describe(value)}")
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise _fail(source, key, f"expected one of {', '.join(map(repr, allowed))}, got {describe(value)}")
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise _fail(source, key, f"expected an array, got {describe(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, source, f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _fail(source, key, f"expected an array of {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, source, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin in (dict, Mapping, typing.Mapping):
        kt, vt = get_args(tp)
        if not isinstance(value, Mapping):
            raise _fail(source, key, f"expected a table, got {describe(value)}")
        out = {}
        for k, v in value.items():
            if dataclasses.is_dataclass(vt) and isinstance(v, Mapping) and "name" not in v and \
                    "name" in {f.name for f in dataclasses.fields(vt)}:
                v = {"name": k, **v}
            out[k] = _convert(vt, v, source, _join(key, k))
        return types.MappingProxyType(out)
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(source, key, f"expected true or false, got {describe(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(source, key, f"expected an integer, got {describe(value)}")
        if abs(value) > MAX_MAGNITUDE:
            raise _fail(source, key, f"expected an integer within +-{MAX_MAGNITUDE:g}, got {describe(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(source, key, f"expected a number, got {describe(value)}")
        if abs(value) > MAX_MAGNITUDE or not math.isfinite(value):  # also ints too big for a float
            raise _fail(source, key, f"expected a finite number within +-{MAX_MAGNITUDE:g}, got {describe(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise _fail(source, key, f"expected a string, got {describe(value)}")
        return value
    if tp is Path:
        if not isinstance(value, str | Path):
            raise _fail(source, key, f"expected a path string, got {describe(value)}")
        return Path(value)
    if tp is Any:
        return value
    raise TypeError(f"configfile: unsupported field type {tp!r} at {key}")


def _convert_dataclass(cls: type, value: Any, source: str, key: str) -> Any:
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise _fail(source, key, f"expected a table, got {describe(value)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise _fail(source, _join(key, unknown[0]), f"unknown key (expected one of: {', '.join(fields)})")
    hints = get_type_hints(cls)
    kwargs = {}
    for name, f in fields.items():
        sub = _join(key, name)
        if name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise _fail(source, sub, "missing required key")
            continue
        v = _convert(hints[name], value[name], source, sub)
        _check_bounds(f, v, source, sub)
        kwargs[name] = v
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as e:
        raise _fail(source, key, str(e)) from None


def _check_bounds(f: dataclasses.Field, v: Any, source: str, key: str) -> None:
    spec = f.metadata.get("bounds")
    if spec is None or v is None:
        return
    ge, gt, le, lt = spec
    values = v if isinstance(v, tuple) else (v,)
    for x in values:
        if ge is not None and x < ge:
            raise _fail(source, key, f"expected a value >= {ge}, got {x}")
        if gt is not None and x <= gt:
            raise _fail(source, key, f"expected a value > {gt}, got {x}")
        if le is not None and x > le:
            raise _fail(source, key, f"expected a value <= {le}, got {x}")
        if lt is not None and x >= lt:
            raise _fail(source, key, f"expected a value < {lt}, got {x}")

"""How a configuration is read from a table and written back: one function for every config.

Every settings dataclass (the robot links', the F/T sensor's, the cell file's own tables) is
frozen and validates itself in ``__post_init__``; what they share is how a table becomes one:
:func:`from_mapping` takes a parsed TOML table (a cell file's, a ROS 2 node's parameters, the
CLI's flags) and names every mistake in one line, prefixed with where it was::

    cell.toml: [robot]: unknown keys ['bind_hots']; allowed: bind_host, bind_port, ...
    cell.toml: [robot.limits]: max_step_mm=-1 is out of range; allowed: ...

It handles what TOML cannot say directly: a list where the dataclass holds a tuple, ``""`` for
None where a field is declared so (``metadata=EMPTY_IS_NONE``; TOML has no null), and a nested
dataclass given as a sub-table (``[robot.limits]``). :func:`to_mapping` and :func:`to_toml` go
the other way (``pegtube insert --print-config``, the ROS 2 node's parameters).

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Box:
...     size_mm: tuple[float, float] = (1.0, 2.0)
>>> from_mapping(Box, {"size_mm": [3.0, 4.0]}, "cell.toml: [box]")
Box(size_mm=(3.0, 4.0))
>>> from_mapping(Box, {"size": 3}, "cell.toml: [box]")
Traceback (most recent call last):
...
pegtube.errors.PegtubeError: cell.toml: [box]: unknown keys ['size']; allowed: size_mm
>>> print(to_toml({"box": to_mapping(Box())}), end="")
[box]
size_mm = [1.0, 2.0]
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from pegtube.errors import PegtubeError

#: field metadata: ``""`` in a table means None (TOML has no null), and None is written as ``""``
EMPTY_IS_NONE: Mapping[str, bool] = types.MappingProxyType({"empty_is_none": True})

C = TypeVar("C")

#: a key that moved: old key -> (the sub-table it moved to, its name there, a note)
Moved = Mapping[str, tuple[str, str, str]]


def subtable(where: str, name: str) -> str:
    """The prefix of sub-table ``name`` of the table at ``where``: inside the brackets of a cell
    file's table, else a dotted path (the ROS 2 parameters' and a campaign's ``search.safety``).

    >>> subtable("cell.toml: [robot]", "limits"), subtable("search", "safety"), subtable("", "safety")
    ('cell.toml: [robot.limits]', 'search.safety', 'safety')
    """
    if where.endswith("]"):
        return f"{where[:-1]}.{name}]"
    return f"{where}.{name}" if where else name


@functools.cache
def _field_kinds(cls: type) -> dict[str, tuple[bool, type | None, bool]]:
    """For each field: (holds a tuple, the dataclass it holds or None, holds a plain table)."""
    hints = typing.get_type_hints(cls)
    out: dict[str, tuple[bool, type | None, bool]] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        options = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
        is_tuple = any(typing.get_origin(o) is tuple or o is tuple for o in options)
        nested = next((o for o in options if isinstance(o, type) and dataclasses.is_dataclass(o)), None)
        is_table = any(typing.get_origin(o) is dict or o is dict for o in options)
        out[f.name] = (is_tuple, nested, is_table)
    return out


def _required(f: dataclasses.Field[Any]) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def from_mapping(cls: type[C], data: object, where: str, *, moved: Moved | None = None) -> C:
    """A ``cls`` (a frozen, self-validating dataclass) from a table, every error one line.

    Args:
        cls: the dataclass.
        data: the table (a dict, e.g. from ``tomllib``); a field holding a dataclass takes a
            sub-table (or an instance of it).
        where: the prefix of every error (``"cell.toml: [robot]"``; ``""``: none); a
            sub-table's is :func:`subtable` of it.
        moved: keys that moved elsewhere: named with where they are now, not as unknown.

    Raises:
        PegtubeError: on a table that is not one, an unknown or moved key, a missing required
            key, or a value the dataclass refuses (its message, prefixed with ``where``).
    """
    if not isinstance(data, dict):
        raise PegtubeError(f"{where or cls.__name__} must be a table, got {data!r}")
    at = f"{where}: " if where else ""
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    for key in unknown:
        if moved and key in moved:
            table, new, note = moved[key]
            if where.endswith("]"):  # set it in [robot.limits] (of "cell.toml: [robot]")
                there = f"{new} in {subtable(where[where.rfind('['):], table)}"
            else:  # set limits.max_step_mm
                there = f"{table}.{new}"
            raise PegtubeError(f"{at}{key} has moved: set {there}{note}")
    if unknown:
        raise PegtubeError(f"{at}unknown keys {unknown}; allowed: {', '.join(sorted(fields))}")
    kinds = _field_kinds(cls)  # type: ignore[arg-type]
    missing = [name for name, f in fields.items() if _required(f) and name not in data]
    for name in missing:
        if kinds[name][1] is not None or kinds[name][2]:
            raise PegtubeError(f"{at}[{name}] is missing")
    if missing:
        raise PegtubeError(f"{at}{', '.join(missing)} {'is' if len(missing) == 1 else 'are'} required")
    kw: dict[str, Any] = {}
    for key, value in data.items():
        is_tuple, nested, is_table = kinds[key]
        if value == "" and fields[key].metadata.get("empty_is_none"):
            value = None
        elif (nested is not None and not isinstance(value, nested)) or is_table:
            if not isinstance(value, dict):
                name = subtable(where, key) if nested is not None else f"{at}[{key}]"
                raise PegtubeError(f"{name} must be a table, got {value!r}")
            if nested is not None:
                value = from_mapping(nested, value, subtable(where, key))
        elif is_tuple and isinstance(value, list):
            value = tuple(value)
        kw[key] = value
    try:
        return cls(**kw)
    except PegtubeError as exc:
        raise PegtubeError(f"{at}{exc}") from None


def to_mapping(obj: Any, *, changed_only: bool = False) -> dict[str, Any]:
    """A dataclass as the table :func:`from_mapping` reads back to an equal one.

    Tuples become lists, nested dataclasses sub-tables, None ``""`` where the field is
    :data:`EMPTY_IS_NONE` (else it is left out, which must mean its default). ``changed_only``
    leaves out every value equal to its default.

    Raises:
        PegtubeError: on a None that TOML cannot carry (not declared, and not the default).
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
        if changed_only and not _required(f) and v == default:
            continue
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            sub = to_mapping(v, changed_only=changed_only)
            if sub or not changed_only:
                out[f.name] = sub
        elif v is None:
            if f.metadata.get("empty_is_none"):
                out[f.name] = ""
            elif default is not None:
                raise PegtubeError(f"{f.name}=None cannot be written to a table")
        else:
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def flatten(table: Mapping[str, Any], sep: str = ".") -> dict[str, Any]:
    """Sub-tables as dotted keys (the ROS 2 parameters' form): ``{"limits.max_step_mm": 0.5}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, Mapping):
            out.update({f"{k}{sep}{kk}": vv for kk, vv in flatten(v, sep).items()})
        else:
            out[k] = v
    return out


def unflatten(flat: Mapping[str, Any], sep: str = ".") -> dict[str, Any]:
    """The inverse of :func:`flatten`."""
    out: dict[str, Any] = {}
    for key, v in flat.items():
        *path, last = key.split(sep)
        node = out
        for p in path:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def default_of(cls: type, name: str) -> Any:
    """The default of field ``name`` of dataclass ``cls`` (for help texts and peers)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default if f.default_factory is dataclasses.MISSING else f.default_factory()


# --- a TOML writer: the few types a configuration holds ----------------------------------------
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _value(v: Any, key: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x, key) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {_value(x, k)}" for k, x in v.items()) + "}"
    raise PegtubeError(f"{key}={v!r}: not a TOML value (a number, a string, a boolean, a list)")


def to_toml(table: Mapping[str, Any]) -> str:
    """A TOML document of nested tables (keys before sub-tables, in the given order)."""
    lines: list[str] = []

    def emit(t: Mapping[str, Any], path: tuple[str, ...]) -> None:
        plain = [(k, v) for k, v in t.items() if not isinstance(v, Mapping)]
        subs = [(k, v) for k, v in t.items() if isinstance(v, Mapping)]
        if path and (plain or not subs):
            if lines:
                lines.append("")
            lines.append("[" + ".".join(_key(p) for p in path) + "]")
        lines.extend(f"{_key(k)} = {_value(v, k)}" for k, v in plain)
        for k, v in subs:
            emit(v, (*path, k))

    emit(table, ())
    return "\n".join(lines) + "\n"


__all__ = ["EMPTY_IS_NONE", "default_of", "flatten", "from_mapping", "subtable", "to_mapping", "to_toml",
           "unflatten"]

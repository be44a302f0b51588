"""Rebuild a message field by field as a type of another typestore.

Used for ROS 1 -> ROS 2 Jazzy (e.g. std_msgs/Header loses `seq`, sensor_msgs/CameraInfo
`D, K, R, P` become `d, k, r, p`) and for ROS 2 bags whose definitions differ from Jazzy.
Fields are matched by name (exactly, then case-insensitively); target fields without a
source are filled with zeros and reported, source fields without a target are dropped
and reported.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4  # rosbags.interfaces.Nodetype values
_INT_TYPES = {"int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "char", "byte", "octet"}
_FLOAT_TYPES = {"float32", "float64", "float128"}
_NP_DTYPES = {"bool": np.bool_, "char": np.uint8, "byte": np.uint8, "octet": np.uint8}
# ROS 1 types that live under another name in ROS 2
TYPE_ALIASES = {"tf/msg/tfMessage": "tf2_msgs/msg/TFMessage"}


class RebuildError(Exception):
    """A type (or one message) that cannot be rebuilt as the target type; the text says why."""


def _attr(name: str) -> str:
    from rosbags.typesys.base import normalize_fieldname

    return normalize_fieldname(name)


def _np_dtype(typ: str) -> Any:
    return _NP_DTYPES.get(typ) or np.dtype(typ).type


def _kind(desc: Any) -> int:
    return int(desc[0])


class Rebuilder:
    """Compiles and caches per-type converters from `src` typestore classes to `dst` ones."""

    def __init__(self, src: Any, dst: Any):
        self.src = src
        self.dst = dst
        self._cache: dict[tuple[str, str], Callable[[Any], Any]] = {}
        self.changes: list[str] = []  # "dropped std_msgs/msg/Header.seq", "defaulted ..."

    def converter(self, src_type: str, dst_type: str) -> Callable[[Any], Any]:
        key = (src_type, dst_type)
        if key in self._cache:
            return self._cache[key]
        if src_type not in self.src.fielddefs:
            raise RebuildError(f"the bag has no definition of {src_type}")
        if dst_type not in self.dst.fielddefs:
            raise RebuildError(f"{dst_type} is not a known ROS 2 type")
        src_fields = list(self.src.fielddefs[src_type][1])
        by_name = {n: (n, d) for n, d in src_fields}
        by_lower = {n.lower(): (n, d) for n, d in src_fields}
        plan: list[tuple[str, str | None, Callable[[Any], Any]]] = []
        used: set[str] = set()
        for name, ddesc in self.dst.fielddefs[dst_type][1]:
            match = by_name.get(name) or by_lower.get(name.lower())
            if match is None:
                default = self._default(ddesc)
                plan.append((_attr(name), None, lambda _v, d=default: d() if callable(d) else d))
                self.changes.append(f"defaulted {dst_type}.{name} (not in {src_type})")
                continue
            used.add(match[0])
            try:
                fn = self._value(match[1], ddesc)
            except RebuildError as exc:
                raise RebuildError(f"{src_type}.{match[0]} -> {dst_type}.{name}: {exc}") from None
            plan.append((_attr(name), _attr(match[0]), fn))
        for n, _ in src_fields:
            if n not in used:
                self.changes.append(f"dropped {src_type}.{n} (no such field in ROS 2 {dst_type})")
        cls = self.dst.types[dst_type]

        def convert(obj: Any) -> Any:
            return cls(**{a: fn(getattr(obj, s) if s is not None else None) for a, s, fn in plan})

        self._cache[key] = convert
        return convert

    def _value(self, sdesc: Any, ddesc: Any) -> Callable[[Any], Any]:
        dk, sk = _kind(ddesc), _kind(sdesc)
        if dk == BASE:
            if sk != BASE:
                raise RebuildError("a message or array cannot become a single value")
            return self._scalar(ddesc[1][0], sdesc[1][0])
        if dk == NAME:
            if sk != NAME:
                raise RebuildError("a value cannot become a message")
            return self.converter(sdesc[1], ddesc[1])
        if sk not in (ARRAY, SEQUENCE):
            raise RebuildError("a single value cannot become an array")
        dsub, ssub = ddesc[1][0], sdesc[1][0]
        length = int(ddesc[1][1]) if dk == ARRAY else 0
        if _kind(dsub) == NAME:
            if _kind(ssub) != NAME:
                raise RebuildError("an array of values cannot become an array of messages")
            item = self.converter(ssub[1], dsub[1])
            conv: Callable[[Any], Any] = lambda v: [item(x) for x in v]  # noqa: E731
        elif _kind(ssub) != BASE:
            raise RebuildError("an array of messages cannot become an array of values")
        elif dsub[1][0] in ("string", "wstring"):
            conv = lambda v: [str(x) for x in v]  # noqa: E731
        else:
            dtype = _np_dtype(dsub[1][0])
            conv = lambda v: np.asarray(v, dtype=dtype)  # noqa: E731
        if not length:
            return conv

        def fixed(v: Any) -> Any:
            if len(v) != length:
                raise RebuildError(f"fixed array of {length} elements holds {len(v)}")
            return conv(v)

        return fixed

    @staticmethod
    def _scalar(dtyp: str, styp: str) -> Callable[[Any], Any]:
        if dtyp in ("string", "wstring"):
            if styp not in ("string", "wstring"):
                raise RebuildError(f"{styp} cannot become a string")
            return str
        if styp in ("string", "wstring"):
            raise RebuildError(f"a string cannot become {dtyp}")
        if dtyp == "bool":
            return bool
        if dtyp in _INT_TYPES:
            return int
        if dtyp in _FLOAT_TYPES:
            return float
        raise RebuildError(f"unsupported field type {dtyp}")

    def _default(self, ddesc: Any) -> Any:
        dk = _kind(ddesc)
        if dk == BASE:
            typ = ddesc[1][0]
            return "" if typ in ("string", "wstring") else False if typ == "bool" else \
                0.0 if typ in _FLOAT_TYPES else 0
        if dk == NAME:
            return lambda: self.default_message(ddesc[1])
        sub = ddesc[1][0]
        n = int(ddesc[1][1]) if dk == ARRAY else 0
        if _kind(sub) == NAME:
            return lambda: [self.default_message(sub[1]) for _ in range(n)]
        if sub[1][0] in ("string", "wstring"):
            return lambda: [""] * n
        dtype = _np_dtype(sub[1][0])
        return lambda: np.zeros(n, dtype=dtype)

    def default_message(self, dst_type: str) -> Any:
        kwargs = {}
        for name, desc in self.dst.fielddefs[dst_type][1]:
            d = self._default(desc)
            kwargs[_attr(name)] = d() if callable(d) else d
        return self.dst.types[dst_type](**kwargs)


def closure(store: Any, typ: str) -> list[str]:
    """`typ` and every type it nests, as named in `store`."""
    seen: list[str] = []
    todo = [typ]
    while todo:
        t = todo.pop()
        if t in seen or t not in store.fielddefs:
            continue
        seen.append(t)
        for _, desc in store.fielddefs[t][1]:
            k = _kind(desc)
            if k == NAME:
                todo.append(desc[1])
            elif k in (ARRAY, SEQUENCE) and _kind(desc[1][0]) == NAME:
                todo.append(desc[1][0][1])
    return seen

"""Checks every resolved config gets on top of each field's own constraints (one place, all sections).

- every float is finite (`velocity: .inf`, a NaN `start_pose`): a NaN that passes a `gt=0` bound
  slips into GTSAM or the follower and dies there;
- a number field is not given `true` / `false` (`domain_id: true` would be domain 1);
- every topic name follows the ROS 2 grammar (`/cmd vel//` is not a topic).

`check(model, raw)` walks the validated model alongside the data it came from and raises
ValueError naming the dotted key in one sentence. Pure; no I/O.
"""

from __future__ import annotations

import math
import re
import typing
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

#: ROS 2 topic names (design: rcl's validate_topic_name): tokens of [A-Za-z0-9_], '/' between, '~' and
#: substitutions ({node}) allowed, no '//' and no trailing '/', not starting with a digit.
_TOPIC = re.compile(r"^(?:~|/)?(?:[A-Za-z_{][A-Za-z0-9_{}]*)(?:/[A-Za-z_{][A-Za-z0-9_{}]*)*$|^/$")


def is_topic_name(name: str) -> bool:
    return bool(_TOPIC.match(name))


def _is_topic_field(name: str) -> bool:
    return name == "topic" or name.endswith("_topic") or name == "topics" or name.endswith("_topics")


def _numeric(annotation: Any) -> bool:
    """int / float, or an optional / union / list / tuple holding them, and no bool among them."""
    if annotation is bool:
        return False
    if annotation in (int, float):
        return True
    inner = [a for a in typing.get_args(annotation) if a is not type(None) and a is not Ellipsis]
    return bool not in inner and any(_numeric(a) for a in inner)


def _bool_in(raw: Any) -> bool:
    if isinstance(raw, bool):
        return True
    return isinstance(raw, (list, tuple)) and any(isinstance(v, bool) for v in raw)


def _values(path: str, value: Any) -> list[tuple[str, Any]]:
    if isinstance(value, (list, tuple)):
        return [(f"{path}[{i}]", v) for i, v in enumerate(value)]
    return [(path, value)]


def check(model: BaseModel, raw: Any = None, path: str = "") -> None:
    """Raise ValueError for the first non-finite float, bool-as-number or bad topic name under `model`."""
    raw_map = raw if isinstance(raw, Mapping) else {}
    for name, field in type(model).model_fields.items():
        key = f"{path}.{name}" if path else name
        value, given = getattr(model, name), raw_map.get(name)
        if given is not None and _numeric(field.annotation) and _bool_in(given):
            raise ValueError(f"'{key}' should be a number, not {str(given).lower()}")
        if isinstance(value, BaseModel):
            check(value, given, key)
            continue
        if isinstance(value, dict) and value and isinstance(next(iter(value.values())), BaseModel):
            items = given if isinstance(given, Mapping) else {}
            for k, m in value.items():
                check(m, items.get(k), f"{key}.{k}")
            continue
        if isinstance(value, (list, tuple)) and value and isinstance(value[0], BaseModel):
            items = given if isinstance(given, (list, tuple)) else [None] * len(value)
            for i, (m, r) in enumerate(zip(value, list(items) + [None] * (len(value) - len(items)))):
                check(m, r, f"{key}[{i}]")
            continue
        for k, v in _values(key, value):
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"'{k}' must be a finite number (got {v})")
            if _is_topic_field(name) and isinstance(v, str) and v and not is_topic_name(v):
                raise ValueError(f"'{k}' is not a ROS 2 topic name (got {v!r}; for example /scan_left)")

"""The ROS 2 Jazzy typestore (rosbags) plus the message packages it lacks.

vision_msgs and foxglove_msgs are not part of rosbags' Jazzy store; their .msg
definitions ship in `msg_defs/<package>/` and are registered here, so nothing is
fetched at run time.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from mapg_robot.errors import MessageTypeError

MSG_DEFS_DIR = Path(__file__).with_name("msg_defs")


@lru_cache(maxsize=1)
def typestore():
    """The process-wide Jazzy typestore with the bundled extra packages registered."""
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    extra: dict[str, Any] = {}
    for path in sorted(MSG_DEFS_DIR.glob("*/*.msg")):
        name = f"{path.parent.name}/msg/{path.stem}"
        if name not in store.types:
            extra.update(get_types_from_msg(path.read_text(), name))
    store.register(extra)
    return store


def msg_class(msgtype: str):
    """The dataclass for `msgtype` ("pkg/msg/Name"); raises MessageTypeError if unknown."""
    types = typestore().types
    full = normalize_type(msgtype)
    if full not in types:
        raise MessageTypeError(f"unknown message type '{msgtype}' (not in the ROS 2 Jazzy typestore)")
    return types[full]


def normalize_type(msgtype: str) -> str:
    """Accept 'pkg/Name', 'pkg/msg/Name' or 'pkg::msg::Name'; return 'pkg/msg/Name'."""
    parts = [p for p in msgtype.replace("::", "/").split("/") if p]
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    return "/".join(parts)


def serialize(msg: Any, msgtype: str) -> bytes:
    """CDR bytes (with the 4-byte encapsulation header) of `msg`; raises MessageTypeError on an unknown type."""
    full = normalize_type(msgtype)
    msg_class(full)
    return bytes(typestore().serialize_cdr(msg, full))


_KNOWN: dict[str, str] = {}  # msgtype as given -> its checked 'pkg/msg/Name' (types are never unregistered)


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """Decode CDR bytes of `msgtype`; raises MessageTypeError on an unknown type."""
    full = _KNOWN.get(msgtype)
    if full is None:
        full = normalize_type(msgtype)
        msg_class(full)
        _KNOWN[msgtype] = full
    return typestore().deserialize_cdr(data if isinstance(data, bytes) else bytes(data), full)


def msgdef(msgtype: str) -> str:
    """The concatenated ros2msg definition, as MCAP's ros2msg schema encoding expects."""
    full = normalize_type(msgtype)
    msg_class(full)
    return typestore().generate_msgdef(full, ros_version=2)[0]


def rihs01(msgtype: str) -> str:
    """The RIHS01 type hash ('RIHS01_<64 hex>') used by rmw_zenoh key expressions."""
    full = normalize_type(msgtype)
    msg_class(full)
    return typestore().hash_rihs01(full)


def register_msgdef(msgtype: str, text: str) -> None:
    """Register a type (and its dependencies) from a concatenated ros2msg definition,
    such as an MCAP schema; raises MessageTypeError if the text does not parse."""
    from rosbags.typesys import get_types_from_msg

    full = normalize_type(msgtype)
    if full in typestore().types:
        return
    try:
        typestore().register(get_types_from_msg(text, full))
    except Exception:  # rosbags raises several parser and type-conflict error types
        raise MessageTypeError(
            f"the definition of message type '{msgtype}' in the log does not parse as ros2msg "
            "or conflicts with a known ROS 2 Jazzy type"
        ) from None

"""ROS 2 Jazzy messages: typestore, CDR, numpy converters."""

from mapg_robot.msgs.typestore import deserialize, msg_class, msgdef, normalize_type, rihs01, serialize, typestore

__all__ = ["deserialize", "msg_class", "msgdef", "normalize_type", "rihs01", "serialize", "typestore"]

"""Records the bus hands to callers: sample info, publication records, counters, callback types."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mapg_robot.bus.keys import Attachment, TopicKey


@dataclass(frozen=True)
class SampleInfo:
    """What arrived with a sample: the key, its rmw_zenoh attachment (None if absent/malformed), raw CDR."""

    key: str
    attachment: Attachment | None
    recv_time_ns: int  # wall clock at callback entry, ns since the UNIX epoch
    cdr: bytes


@dataclass(frozen=True)
class SentSample:
    """Record of one publication."""

    key: str
    attachment: Attachment
    size_bytes: int


@dataclass
class BusStats:
    """Counters; callbacks run on Zenoh threads, so they are updated under a lock."""

    published: int = 0
    received: int = 0
    decode_errors: int = 0
    callback_errors: int = 0
    foreign_keys: int = 0  # samples on `subscribe_any` whose key is not an rmw_zenoh data key


MsgCallback = Callable[[Any, SampleInfo], None]
CdrCallback = Callable[[bytes, SampleInfo], None]
AnyCallback = Callable[[TopicKey, SampleInfo], None]
RawCallback = Callable[[str, bytes], None]
QueryHandler = Callable[[str, bytes | None], "bytes | str | dict | list | None"]

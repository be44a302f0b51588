"""Write ROS 2 MCAP logs (profile ros2, schema encoding ros2msg, message encoding cdr, zstd chunks)."""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Any

from mapg_robot.msgs.typestore import msgdef, normalize_type, serialize


class McapLogWriter:
    """Deterministic MCAP writer: same messages in the same order give the same bytes.

    Written to `<path>.tmp` and renamed on a clean close, so an interrupted run never
    leaves a half-written log under the final name.
    """

    def __init__(self, path: str | Path, chunk_size: int = 1 << 20):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.name + ".tmp")
        self._fh = open(self._tmp, "wb")
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="mapg-robot")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.count = 0

    def channel(self, topic: str, msgtype: str) -> int:
        full = normalize_type(msgtype)
        key = (topic, full)
        if key not in self._channels:
            if full not in self._schemas:
                self._schemas[full] = self._writer.register_schema(
                    name=full, encoding="ros2msg", data=msgdef(full).encode()
                )
            self._channels[key] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[full]
            )
        return self._channels[key]

    def write(self, topic: str, msgtype: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        self.write_cdr(topic, msgtype, serialize(msg, msgtype), log_time_ns, publish_time_ns)

    def write_cdr(self, topic: str, msgtype: str, cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        cid = self.channel(topic, msgtype)
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(
            channel_id=cid, log_time=int(log_time_ns),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            data=cdr, sequence=seq,
        )
        self.count += 1

    def close(self) -> None:
        if self._fh.closed:
            return
        self._writer.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "McapLogWriter":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

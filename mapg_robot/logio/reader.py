"""Read ROS 2 MCAP logs in order, salvaging what a truncated or corrupt file still holds.

The Python mcap reader has no recovery mode (and skips an undecodable chunk silently), so a
damaged file is read again by logio/salvage.py: chunk by chunk from the summary section when
it is readable, else streaming with resynchronisation; what each topic lost is reported.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mapg_robot.errors import LogError, MessageTypeError, TruncatedLogError
from mapg_robot.logio import salvage
from mapg_robot.msgs.typestore import msg_class, normalize_type, register_msgdef

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class LogMessage:
    topic: str
    msgtype: str  # 'pkg/msg/Name'
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    cdr: bytes


def resolve_log(path: str | Path) -> Path:
    """The MCAP file of `path`: the path itself, or the storage file of a rosbag2 bag directory
    (`metadata.yaml` + one `.mcap`, as `mapg record --bag-dir` and `ros2 bag record -s mcap` write)."""
    p = Path(path)
    if not p.is_dir():
        return p
    meta = p / "metadata.yaml"
    if not meta.is_file():
        raise LogError(f"log {p} is a directory without metadata.yaml, so not a rosbag2 bag directory")
    import yaml

    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        storage, files = info["storage_identifier"], list(info["relative_file_paths"])
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise LogError(f"{meta} is not a rosbag2 metadata file ({exc.__class__.__name__}: {exc})") from None
    if storage != "mcap":
        raise LogError(f"bag {p} is stored as '{storage}', not mcap; convert it with mapg convert {p}")
    if len(files) != 1:
        raise LogError(f"bag {p} is split into {len(files)} files; only single-file bags are read directly "
                       f"(mapg convert {p} joins them)")
    return p / Path(files[0]).name


def check_mcap_file(path: Path) -> int:
    """Size in bytes of a file that starts with the MCAP magic; LogError otherwise."""
    path = resolve_log(path)
    if not path.exists():
        raise LogError(f"log {path} does not exist")
    if not path.is_file():
        raise LogError(f"log {path} is not a file")
    size = path.stat().st_size
    if size == 0:
        raise LogError(f"log {path} is empty (0 bytes)")
    with open(path, "rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise LogError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
    return size


def _resolve_type(topic: str, schema) -> str:
    """The message type of a channel; registers it from the log's schema if the typestore lacks it."""
    if schema is None:
        raise MessageTypeError(f"topic {topic} has no schema in the log, so its message type is unknown")
    full = normalize_type(schema.name)
    try:
        msg_class(full)
        return full
    except MessageTypeError:
        pass
    if schema.encoding == "ros2msg" and schema.data:
        register_msgdef(full, schema.data.decode("utf-8", errors="replace"))
        return full
    raise MessageTypeError(
        f"topic {topic} has message type '{schema.name}' (schema encoding '{schema.encoding or 'none'}'), "
        "which is not a ROS 2 Jazzy type and has no ros2msg definition in the log"
    )


def read_messages(path: str | Path, topics: set[str] | None = None) -> Iterator[LogMessage]:
    """Messages of a ROS 2 MCAP log, in log-time order for intact files.

    A damaged file yields every message that can be salvaged (logio/salvage.py: chunk by chunk
    from the summary section when it is readable, else streaming with resynchronisation) and
    then raises TruncatedLogError naming the first bad byte offset, the messages recovered of
    those the summary lists, and every topic that lost messages.
    """
    p = resolve_log(path)
    size = check_mcap_file(p)
    summary = _summary(p)
    tally = salvage.Tally(expected=_expected_counts(summary, topics))
    if summary is not None:
        seen: set[tuple[str, int, int]] = set()
        clean = yield from _read_indexed(p, topics, tally, seen)
        if not clean or tally.lost():  # a chunk failed, or the library skipped one without a word
            emit = _Emitter(topics, tally, dict(summary.schemas), dict(summary.channels), seen)
            for _, records in salvage.chunkwise(p, summary, tally):
                yield from emit(records)
    else:
        emit = _Emitter(topics, tally)
        for records in salvage.stream(p, tally):
            yield from emit(records)
    if tally.damaged:
        raise TruncatedLogError(tally.sentence(p, size), offset=size if tally.first_bad is None else tally.first_bad,
                                recovered=tally.total, warnings=tally.warnings(), lost=tally.lost())


def summary_counts(path: str | Path) -> dict[str, int] | None:
    """Messages per topic from the log's summary statistics (no decompression), or None
    when the log has no readable summary with statistics (then scan it instead)."""
    from mcap.reader import make_reader

    try:
        with open(resolve_log(path), "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception:  # no footer / summary
        return None
    if summary is None or summary.statistics is None:
        return None
    counts: dict[str, int] = {}
    for cid, n in summary.statistics.channel_message_counts.items():
        ch = summary.channels.get(cid)
        if ch is not None:
            counts[ch.topic] = counts.get(ch.topic, 0) + n
    return counts


def channel_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Each topic's channel metadata (rosbag2's `offered_qos_profiles`, `topic_type_hash`) from the
    log's summary; {} when the log has no readable summary."""
    from mcap.reader import make_reader

    try:
        with open(resolve_log(path), "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception:  # no footer / summary: a damaged log replays with default QoS
        return {}
    if summary is None:
        return {}
    return {ch.topic: dict(ch.metadata) for ch in summary.channels.values()}


def _summary(path: Path):
    """The log's summary section, or None when the footer or summary is missing or unreadable."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as fh:
            return make_reader(fh).get_summary()
    except Exception:  # a missing or unreadable footer/summary means: salvage by streaming
        return None


def _expected_counts(summary, topics: set[str] | None) -> dict[str, int] | None:
    if summary is None or summary.statistics is None:
        return None
    out: dict[str, int] = {}
    for cid, n in summary.statistics.channel_message_counts.items():
        ch = summary.channels.get(cid)
        if ch is not None and (not topics or ch.topic in topics):
            out[ch.topic] = out.get(ch.topic, 0) + n
    return out


def _read_indexed(path: Path, topics: set[str] | None, tally: salvage.Tally, seen: set[tuple[str, int, int]]):
    """Yield the messages through the library's indexed reader; return whether it ended cleanly."""
    from mcap.reader import make_reader

    types: dict[int, str] = {}
    with open(path, "rb") as fh:
        messages = make_reader(fh, validate_crcs=True).iter_messages(
            topics=list(topics) if topics else None, log_time_order=True
        )
        while True:
            try:
                schema, channel, message = next(messages)
            except StopIteration:
                return True
            except Exception:  # the summary looked fine but a chunk is corrupt: salvage the rest
                return False
            if channel.id not in types:
                types[channel.id] = _resolve_type(channel.topic, schema)
            seen.add((channel.topic, message.log_time, message.sequence))
            tally.recovered[channel.topic] += 1
            yield LogMessage(channel.topic, types[channel.id], message.log_time, message.publish_time,
                             message.sequence, bytes(message.data))


class _Emitter:
    """Turns salvaged records into LogMessages: remembers schemas and channels as they come (or from
    the summary), sorts each batch by log time, skips what the indexed pass already gave."""

    def __init__(self, topics: set[str] | None, tally: salvage.Tally, schemas: dict | None = None,
                 channels: dict | None = None, skip: set[tuple[str, int, int]] | None = None):
        self.topics, self.tally, self.skip = topics, tally, skip or set()
        self.schemas, self.channels = schemas or {}, channels or {}
        self.types: dict[int, str] = {}

    def __call__(self, records) -> Iterator[LogMessage]:
        from mcap.records import Channel, Message, Schema

        msgs = []
        for rec in records:
            if isinstance(rec, Schema):
                self.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, Message):
                msgs.append(rec)
        msgs.sort(key=lambda m: m.log_time)
        for m in msgs:
            ch = self.channels.get(m.channel_id)
            if ch is None:
                self.tally.orphans += 1
                continue
            if self.topics and ch.topic not in self.topics:
                continue
            if (ch.topic, m.log_time, m.sequence) in self.skip:
                continue
            if m.channel_id not in self.types:
                self.types[m.channel_id] = _resolve_type(ch.topic, self.schemas.get(ch.schema_id))
            self.tally.recovered[ch.topic] += 1
            yield LogMessage(ch.topic, self.types[m.channel_id], m.log_time, m.publish_time, m.sequence, bytes(m.data))

"""Reading a log's sensors: `inspect_log` reads the MCAP summary (channels, schemas, counts, time
span) and then only the first messages of each candidate topic (LaserScan, PointCloud2, Image,
CameraInfo, Odometry, TFMessage), stopping as soon as each has them or the window of log time has
gone by."""

from __future__ import annotations

import contextlib
from pathlib import Path

from mapg_robot.mapping.autoconfig.samples import _Collector, _grow
from mapg_robot.mapping.autoconfig.sensors import LogSensors


def _log_summary(path: Path) -> tuple[dict[str, str], dict[str, int], float | None] | None:
    """(topic -> type in channel order, counts, duration) from the MCAP summary; None without one."""
    from mcap.reader import make_reader

    from mapg_robot.msgs.typestore import normalize_type

    try:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception:  # no footer / summary: the caller reads the stream instead
        return None
    if summary is None:
        return None
    topics: dict[str, str] = {}
    for cid in sorted(summary.channels):
        ch = summary.channels[cid]
        schema = summary.schemas.get(ch.schema_id)
        topics.setdefault(ch.topic, normalize_type(schema.name) if schema is not None else "unknown")
    counts: dict[str, int] = {}
    duration = None
    st = summary.statistics
    if st is not None:
        for cid, n in st.channel_message_counts.items():
            ch = summary.channels.get(cid)
            if ch is not None:
                counts[ch.topic] = counts.get(ch.topic, 0) + n
        if st.message_end_time > st.message_start_time:
            duration = (st.message_end_time - st.message_start_time) * 1e-9
    return topics, counts, duration


def inspect_log(path: str | Path, max_samples: int = 20, window_s: float = 30.0) -> LogSensors:
    """The sensors of an MCAP log: its summary plus at most `max_samples` messages of each candidate
    topic (fewer for clouds and images), read from the start until each has them, or `window_s` of
    log time has passed with at least 5 of each, or 10 x `window_s` (a sensor that starts late).
    LogError for a file that is not a readable MCAP log."""
    from mapg_robot.errors import MessageTypeError, TruncatedLogError
    from mapg_robot.logio.reader import check_mcap_file, read_messages

    p = Path(path)
    check_mcap_file(p)
    head = _log_summary(p)
    topics, counts, duration = head if head is not None else ({}, {}, None)
    collector = _Collector(topics, counts, scale=max_samples / 20.0)
    wanted = set(collector.limit) if head is not None else None
    if wanted is not None and not wanted:
        return collector.build(str(p), duration)
    t0 = None
    try:
        with contextlib.closing(read_messages(p, wanted)) as messages:
            for m in messages:
                t0 = m.log_time_ns if t0 is None else t0
                if head is None and m.topic not in collector.topics:  # no summary: learn the topics as they come
                    collector.topics[m.topic] = m.msgtype
                    collector = _grow(collector)
                if collector.wants(m.topic) and not collector.add_cdr(m.topic, m.cdr, m.msgtype):
                    continue
                # without a summary an unseen topic may still come: only the window ends the read
                if head is not None and collector.done():
                    break
                age = m.log_time_ns - t0
                if age > window_s * 1e9 and (head is None or collector.done(at_least=5)) or age > 10 * window_s * 1e9:
                    break
    except (TruncatedLogError, MessageTypeError):
        pass  # what was read decides; the mapping run itself reports the damage
    return collector.build(str(p), duration)

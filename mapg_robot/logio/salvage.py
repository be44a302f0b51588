"""Salvage of damaged MCAP logs, the way `mcap recover` does it (issue 16 item 5).

The Python mcap library has no recovery mode, and its indexed reader skips an undecodable chunk
without a word (a log damaged in its first chunk gave 8,669 of 9,164 messages and no /tf_static,
silently). So a log is read in two passes when it must be:

- **Chunk by chunk from the summary section** (`chunkwise`): the summary repeats every schema and
  channel and indexes every chunk, so damage anywhere in the data section (even in the first
  chunk, which defines the channels) costs only the damaged chunks.
- **Streaming with resynchronisation** (`stream`, when the summary is gone: a truncated file):
  records are read in order; after an unreadable stretch the next chunk is found by its header,
  whose length fields must agree with each other, and reading goes on from there.

`Tally` counts what came out per topic against what the summary's statistics say went in, so
the error at the end names every topic that lost messages ("no /tf_static: static transforms are
missing"). Pure file reading; the caller (logio/reader.py) turns messages into LogMessages.
"""

from __future__ import annotations

import mmap
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

_CHUNK = 0x06
_COMPRESSIONS = (b"", b"zstd", b"lz4")
_LIMIT = 1 << 31
#: topics whose loss changes what the log means, with what it means
CRITICAL = {"/tf_static": "static transforms are missing, so sensor frames cannot be placed on the robot"}


@dataclass
class Tally:
    """What a read recovered per topic, and the damage met on the way."""

    expected: dict[str, int] | None = None  # per topic, from the summary's statistics (None: unknown)
    recovered: Counter = field(default_factory=Counter)
    orphans: int = 0  # messages whose channel definition was lost with a damaged chunk
    first_bad: int | None = None
    reason: str = ""
    bad_chunks: int = 0

    def damage(self, offset: int, reason: str, skipped: bool = True) -> None:
        """Record damage at `offset`; `skipped`: reading went on after it (else the file ended there)."""
        self.bad_chunks += skipped
        if self.first_bad is None:
            self.first_bad, self.reason = offset, reason

    @property
    def total(self) -> int:
        return sum(self.recovered.values())

    def lost(self) -> dict[str, int]:
        """Topic -> messages missing, where the summary says how many there were."""
        if self.expected is None:
            return {}
        return {t: n - self.recovered.get(t, 0) for t, n in sorted(self.expected.items())
                if n > self.recovered.get(t, 0)}

    @property
    def damaged(self) -> bool:
        return self.first_bad is not None or bool(self.lost()) or self.orphans > 0

    def warnings(self) -> list[str]:
        """One line per topic that lost messages, critical ones first."""
        lost, out = self.lost(), []
        for topic, what in CRITICAL.items():
            if topic in lost and self.recovered.get(topic, 0) == 0:
                out.append(f"no {topic}: {what}")
        for topic, n in lost.items():
            if not (topic in CRITICAL and self.recovered.get(topic, 0) == 0):
                out.append(f"{topic}: {n} of {self.expected[topic]} messages lost")  # type: ignore[index]
        if self.orphans:
            out.append(f"{self.orphans} messages of channels whose definition was lost")
        return out

    def sentence(self, path: Path, size: int) -> str:
        """One sentence: where, how much of how much, and what matters most (the per-topic lines are
        `warnings()`, which the CLI prints before it)."""
        where = (f"truncated or corrupt at byte {self.first_bad} of {size} ({self.reason})" if self.first_bad is not None
                 else "missing messages its summary lists")
        of = f" of {sum(self.expected.values())}" if self.expected else ""
        bad = f", {self.bad_chunks} damaged record{'s' * (self.bad_chunks != 1)} skipped" if self.bad_chunks else ""
        lost, critical = self.lost(), [w for w in self.warnings() if w.startswith("no ")]
        tail = f"; {len(lost)} topic{'s' * (len(lost) != 1)} lost messages" if lost else ""
        tail += "".join(f"; {c}" for c in critical)
        if self.orphans:
            tail += f"; {self.orphans} messages belong to channels whose definition was lost"
        return f"log {path} is {where}; recovered {self.total}{of} messages{bad}{tail}"


def records_of_chunk(chunk: Any) -> tuple[list[Any], str | None]:
    """The schema / channel / message records of a chunk, up to the first undecodable one
    (a chunk whose data does not decompress or whose CRC fails gives none): (records, problem)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import get_chunk_data_stream

    try:
        stream, length = get_chunk_data_stream(chunk, validate_crc=True)
    except Exception as exc:  # zstd/lz4 error, CRC mismatch
        return [], f"corrupt chunk ({exc.__class__.__name__})"
    out: list[Any] = []
    try:
        while stream.count < length:
            opcode, size = stream.read1(), stream.read8()
            if opcode == 0x04:
                out.append(Channel.read(stream))
            elif opcode == 0x05:
                out.append(Message.read(stream, size))
            elif opcode == 0x03:
                out.append(Schema.read(stream))
            else:
                stream.read(size)
    except Exception as exc:
        return out, f"a record inside a chunk is unreadable ({exc.__class__.__name__})"
    return out, None


def _read_record_at(fh, offset: int) -> Any:
    from mcap.stream_reader import StreamReader

    fh.seek(offset)
    return next(StreamReader(fh, skip_magic=True, emit_chunks=True, record_size_limit=_LIMIT).records)


def chunkwise(path: Path, summary: Any, tally: Tally) -> Iterator[tuple[Any, list[Any]]]:
    """(chunk index, its records) for every chunk the summary indexes, in file order; damaged ones
    are counted in `tally` and skipped."""
    from mcap.records import Chunk

    with open(path, "rb") as fh:
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            try:
                rec = _read_record_at(fh, ci.chunk_start_offset)
            except Exception as exc:
                tally.damage(ci.chunk_start_offset, f"unreadable chunk header ({exc.__class__.__name__})")
                continue
            if not isinstance(rec, Chunk):
                tally.damage(ci.chunk_start_offset, "the summary points at a record that is not a chunk")
                continue
            records, problem = records_of_chunk(rec)
            if problem:
                tally.damage(ci.chunk_start_offset, problem)
            yield ci, records


def next_chunk_offset(buf: mmap.mmap | bytes, start: int) -> int | None:
    """The offset of the next plausible chunk record at or after `start`: opcode 0x06, and a header
    whose compression is known and whose lengths add up to the record's length."""
    n = len(buf)
    pos = start
    while True:
        pos = buf.find(b"\x06", pos)
        if pos < 0 or pos + 9 + 40 > n:
            return None
        length = struct.unpack_from("<Q", buf, pos + 1)[0]
        body = pos + 9
        if 40 <= length <= n - body:
            t0, t1 = struct.unpack_from("<QQ", buf, body)
            clen = struct.unpack_from("<I", buf, body + 28)[0]
            if t0 <= t1 and clen <= 4 and body + 32 + clen + 8 <= n:
                comp = bytes(buf[body + 32: body + 32 + clen])
                rlen = struct.unpack_from("<Q", buf, body + 32 + clen)[0]
                if comp in _COMPRESSIONS and 32 + clen + 8 + rlen == length:
                    return pos
        pos += 1


def stream(path: Path, tally: Tally) -> Iterator[list[Any]]:
    """Lists of schema / channel / message records in file order, for a log without a summary;
    an unreadable stretch is counted in `tally` and skipped to the next plausible chunk."""
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    size = path.stat().st_size
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        offset = 8  # after the magic
        while offset < size:
            fh.seek(offset)
            reader = StreamReader(fh, skip_magic=True, emit_chunks=True, record_size_limit=_LIMIT).records
            while True:
                at = fh.tell()
                try:
                    rec = next(reader)
                except StopIteration:
                    return
                except Exception as exc:  # truncated record, bad length, garbage
                    nxt = next_chunk_offset(buf, at + 1)
                    tally.damage(at, _why(buf, at, size, exc), skipped=nxt is not None)
                    if nxt is None:
                        return
                    offset = nxt
                    break
                if isinstance(rec, Chunk):
                    records, problem = records_of_chunk(rec)
                    if problem:
                        tally.damage(at, problem)
                    yield records
                elif isinstance(rec, (Schema, Channel, Message)):
                    yield [rec]
                elif isinstance(rec, Footer):  # the end of the file (its magic follows)
                    return
            else:
                return


def _why(buf, offset: int, size: int, exc: Exception) -> str:
    if offset + 9 > size:
        return "the file ends inside a record header"
    length = struct.unpack_from("<Q", buf, offset + 1)[0]
    if offset + 9 + length > size:
        return f"the file ends inside a {length}-byte record"
    return f"unreadable record with opcode 0x{buf[offset]:02x} ({exc.__class__.__name__})"

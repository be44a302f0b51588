"""Salvage of damaged logs (issue 16 item 5), on copies of the bundled default log damaged on purpose:
a damaged first chunk (which defines the channels) costs only that chunk when the summary is intact; the
library's silent skip of an undecodable chunk is caught and reported per topic; a truncated file is read
past a damaged stretch by resynchronising on the next chunk header."""

from __future__ import annotations

import collections
import struct

import pytest

from mapg_robot.errors import TruncatedLogError
from mapg_robot.logio import salvage
from mapg_robot.logio.reader import read_messages
from tests.conftest import REPO
from tests.test_cli import one_sentence_error, run

LOG = REPO / "logs" / "default.mcap"


def _chunks():
    from mcap.reader import make_reader

    with open(LOG, "rb") as fh:
        summary = make_reader(fh).get_summary()
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset), summary.statistics.message_count


def _messages_in_chunk(ci) -> int:
    with open(LOG, "rb") as fh:
        rec = salvage._read_record_at(fh, ci.chunk_start_offset)
    records, problem = salvage.records_of_chunk(rec)
    assert problem is None
    return sum(type(r).__name__ == "Message" for r in records)


def _read(path):
    counts = collections.Counter()
    with pytest.raises(TruncatedLogError) as e:
        for m in read_messages(path):
            counts[m.topic] += 1
    return counts, e.value


def _damaged(tmp_path, name, mutate):
    data = bytearray(LOG.read_bytes())
    p = tmp_path / f"{name}.mcap"
    p.write_bytes(bytes(mutate(data)))
    return p


def test_an_intact_log_reads_whole_without_a_word():
    counts = collections.Counter(m.topic for m in read_messages(LOG))
    assert sum(counts.values()) == _chunks()[1] and counts["/tf_static"] >= 1


def test_a_damaged_first_chunk_costs_only_that_chunk_when_the_summary_is_intact(tmp_path):
    chunks, total = _chunks()
    first = chunks[0].chunk_start_offset
    readable = total - _messages_in_chunk(chunks[0])

    def header(b):  # the chunk header after opcode + length: times, sizes, compression garbled
        b[first + 9:first + 60] = b"\xff" * 51
        return b

    counts, err = _read(_damaged(tmp_path, "hdr0", header))
    assert sum(counts.values()) >= 0.9 * readable and sum(counts.values()) == readable  # was 0 before
    assert counts["/tf_static"] == 0 and err.warnings[0].startswith("no /tf_static: static transforms are missing")
    assert f"truncated or corrupt at byte {first}" in str(err) and f"recovered {readable} of {total}" in str(err)
    assert err.lost["/scan_left"] > 0 and sum(err.lost.values()) == total - readable


def test_the_librarys_silent_skip_of_an_undecodable_chunk_is_reported(tmp_path):
    chunks, total = _chunks()
    first = chunks[0].chunk_start_offset

    def zeros(b):  # an empty, uncompressed chunk header: the library reads it as holding nothing
        b[first + 20:first + 2000] = b"\x00" * 1980
        return b

    counts, err = _read(_damaged(tmp_path, "zeros0", zeros))
    assert "missing messages its summary lists" in str(err) and "no /tf_static" in str(err)
    assert sum(counts.values()) == total - sum(err.lost.values())


def test_a_truncated_log_is_read_past_a_damaged_stretch(tmp_path):
    chunks, _ = _chunks()
    second, third = chunks[1].chunk_start_offset, chunks[2].chunk_start_offset
    end = chunks[6].chunk_start_offset

    def cut_and_hurt(b):  # no summary (cut after chunk 5), and chunk 1's header garbled
        b = b[:end + 100]
        b[second + 9:second + 60] = b"\xff" * 51
        return b

    counts, err = _read(_damaged(tmp_path, "cut", cut_and_hurt))
    in_first = _messages_in_chunk(chunks[0])
    after = sum(_messages_in_chunk(c) for c in chunks[2:6])
    assert sum(counts.values()) == in_first + after  # chunks 2-5 found again by their headers
    assert f"truncated or corrupt at byte {second}" in str(err) and "1 damaged record skipped" in str(err)
    assert salvage.next_chunk_offset(LOG.read_bytes(), second + 1) == third


def test_next_chunk_offset_wants_a_consistent_header():
    body = struct.pack("<QQQI", 1, 2, 3, 0) + struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", 5) + b"x" * 5
    rec = b"\x06" + struct.pack("<Q", len(body)) + body
    assert salvage.next_chunk_offset(b"\x06\x06junk" + rec, 0) == 6
    bad = b"\x06" + struct.pack("<Q", len(body) + 1) + body + b"y"  # lengths disagree
    assert salvage.next_chunk_offset(bad, 0) is None


def test_mapg_info_shows_the_salvage_figures(tmp_path):
    chunks, _ = _chunks()
    first = chunks[0].chunk_start_offset

    def header(b):
        b[first + 9:first + 60] = b"\xff" * 51
        return b

    p = run("info", str(_damaged(tmp_path, "info", header)))
    line = one_sentence_error(p)
    assert "10 topics lost messages" in line and "no /tf_static" in line
    assert "warning: no /tf_static" in p.stderr and "warning: /odom:" in p.stderr
    assert "Lost" in p.stdout and "(salvaged)" in p.stdout

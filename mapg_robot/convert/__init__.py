"""Import logs from other stacks into our ROS 2 MCAP conventions: CARMEN, ROS 1 and ROS 2 bags.

    from mapg_robot.convert import convert
    summary = convert("intel.clf.bz2", "cache/logs/intel.mcap")
"""

from __future__ import annotations

from pathlib import Path

from mapg_robot.convert.common import ConvertSummary, Progress, TopicStats, TruncatedInputError, parse_renames
from mapg_robot.convert.detect import InputKind, default_output, detect_input
from mapg_robot.errors import MapgError

__all__ = ["ConvertSummary", "InputKind", "TopicStats", "TruncatedInputError", "convert", "default_output",
           "detect_input", "parse_renames"]


def convert(src: str | Path, out: str | Path | None = None, *, topics: set[str] | None = None,
            renames: dict[str, str] | None = None, scan_odom: bool = True, max_range: float | None = None,
            reorder_window_s: float = 2.0, progress: Progress | None = None) -> ConvertSummary:
    """Convert a CARMEN log, a ROS 1 bag or a ROS 2 bag to a ROS 2 MCAP log (written atomically).

    `out` defaults to `cache/logs/<stem>.mcap`. `topics` selects and `renames` renames
    topics by their input names (for CARMEN: /scan, /scan_rear, /odom, /tf, /tf_static,
    /ground_truth/pose). `scan_odom`, `max_range` and `reorder_window_s` apply to CARMEN.
    Raises MapgError with one sentence on bad input.
    """
    kind = detect_input(src)
    out_path = Path(out) if out is not None else default_output(src)
    if out_path.exists() and out_path.resolve() == Path(src).resolve():
        raise MapgError(f"output {out_path} is the input; choose another output path")
    if out_path.is_dir():
        raise MapgError(f"output {out_path} is a directory; give a file name such as {out_path / 'log.mcap'}")
    try:
        if kind.kind == "carmen":
            from mapg_robot.convert.carmen import convert_carmen

            return convert_carmen(kind.path, out_path, scan_odom=scan_odom, max_range=max_range,
                                  reorder_window_s=reorder_window_s, progress=progress,
                                  topics=topics, renames=renames)
        from mapg_robot.convert.rosbag import convert_bag

        return convert_bag(Path(src), out_path, read_path=kind.path, topics=topics, renames=renames,
                           progress=progress)
    except OSError as exc:
        raise MapgError(f"cannot convert {src} to {out_path}: {exc.strerror or exc}"
                        + (f" ({exc.filename})" if getattr(exc, "filename", None) else "")) from None

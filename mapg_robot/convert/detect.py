"""What kind of log a path holds, judged by content first and by name second."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mapg_robot.errors import MapgError

ROSBAG1_MAGIC = b"#ROSBAG V2.0"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
CARMEN_RECORDS = {"FLASER", "RLASER", "ODOM", "PARAM", "TRUEPOS", "SYNC", "ROBOTLASER1", "ROBOTLASER2",
                  "RAWLASER1", "RAWLASER2", "LASER", "NMEA-GGA", "NMEA-RMC", "SONAR", "BUMPER"}
CARMEN_SUFFIXES = {".clf", ".log", ".carmen"}
COMPRESSED_SUFFIXES = {".bz2", ".gz"}
DEFAULT_OUT_DIR = Path("cache/logs")


@dataclass(frozen=True)
class InputKind:
    kind: str  # "carmen" | "ros1" | "ros2"
    path: Path  # what the converter opens (a ROS 2 bag directory, a storage file, a log file)
    what: str  # for messages: "CARMEN log (bzip2)", "ROS 2 bag (sqlite3)", ...


def _looks_like_carmen(head: bytes) -> bool:
    text = head.decode("utf-8", errors="replace")
    for line in text.splitlines()[:50]:
        words = line.split()
        if words and words[0] in CARMEN_RECORDS:
            return True
    return False


def _ros2_dir_of(path: Path) -> Path | None:
    """The bag directory when a storage file sits next to a metadata.yaml naming it."""
    meta = path.parent / "metadata.yaml"
    if meta.is_file():
        try:
            text = meta.read_text(errors="replace")
        except OSError:
            return None
        if path.name in text:
            return path.parent
    return None


def detect_input(src: str | Path) -> InputKind:
    """Classify `src`; MapgError with one sentence when it is missing or not a log we can read."""
    path = Path(src)
    if not path.exists():
        raise MapgError(f"input {path} does not exist")
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return InputKind("ros2", path, "ROS 2 bag directory")
        raise MapgError(f"{path} is a directory without metadata.yaml, so it is not a ROS 2 bag")
    if path.name == "metadata.yaml":
        return InputKind("ros2", path.parent, "ROS 2 bag directory")
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise MapgError(f"cannot read {path} ({exc.strerror or exc})") from None
    if size == 0:
        raise MapgError(f"input {path} is empty (0 bytes)")
    if head.startswith(ROSBAG1_MAGIC):
        if path.suffix != ".bag":
            raise MapgError(f"{path} is a ROS 1 bag; name it *.bag (rosbags picks the reader by extension)")
        return InputKind("ros1", path, "ROS 1 bag")
    if head.startswith(MCAP_MAGIC) or head.startswith(SQLITE_MAGIC):
        storage = "mcap" if head.startswith(MCAP_MAGIC) else "sqlite3"
        if storage == "mcap" and path.suffix != ".mcap" or storage == "sqlite3" and path.suffix != ".db3":
            raise MapgError(f"{path} holds {storage} data; name it *.{'mcap' if storage == 'mcap' else 'db3'} "
                            "(rosbags picks the storage plugin by extension)")
        bag_dir = _ros2_dir_of(path)
        if bag_dir is not None:
            return InputKind("ros2", bag_dir, f"ROS 2 bag directory ({storage})")
        return InputKind("ros2", path, f"ROS 2 bag ({storage} file)")
    if head.startswith(b"BZh"):
        return InputKind("carmen", path, "CARMEN log (bzip2)")
    if head.startswith(b"\x1f\x8b"):
        return InputKind("carmen", path, "CARMEN log (gzip)")
    suffixes = [s.lower() for s in path.suffixes]
    if _looks_like_carmen(head) or (suffixes and suffixes[-1] in CARMEN_SUFFIXES and b"\x00" not in head):
        return InputKind("carmen", path, "CARMEN log")
    raise MapgError(f"{path} is not a CARMEN log, a ROS 1 bag or a ROS 2 bag (unrecognised content)")


def output_stem(src: Path) -> str:
    """'intel' for intel.clf.bz2, 'run1' for run1.bag or a ROS 2 bag directory run1/."""
    name = src.name
    if src.is_dir() or not src.suffix:
        return name or "converted"
    for suffix in (".bz2", ".gz"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
    for suffix in (".clf", ".log", ".carmen", ".bag", ".db3", ".mcap"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    return name or "converted"


def default_output(src: str | Path) -> Path:
    """`cache/logs/<stem>.mcap` (relative to the working directory)."""
    path = Path(src)
    if path.name == "metadata.yaml":
        path = path.parent
    return DEFAULT_OUT_DIR / f"{output_stem(path)}.mcap"

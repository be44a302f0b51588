"""Self-configuration: the mapping front end and its topics chosen from what a log (or the bus) holds.

    sensors = inspect_log("cache/logs/intel.mcap")   # the summary + the first few messages per sensor topic
    choice = choose_sensors(sensors, cfg, calibration=calib)   # pure: which front end, which topics, why
    cfg, calib = choice.config, choice.calibration(calib)
    choice.summary    # one line: what was chosen and why
    choice.notes      # sentences: what is missing or assumed
    choice.as_dict()  # what `mapg map` writes into summary.json as "autoconfig"

`inspect_log` reads the MCAP summary (channels, schemas, counts, time span) and then only the first
`max_samples` messages of each candidate topic (LaserScan, PointCloud2, Image, CameraInfo, Odometry,
TFMessage), stopping as soon as each has them or `window_s` of log time has gone by. `inspect_bus`
builds the same `LogSensors` from the publishers the bus advertises (rmw_zenoh liveliness tokens)
and the first samples of each candidate topic, within a bounded wait; `configure_live` is what the
live mapping node calls once at start-up.

Modules: sensors.py (LogSensors and its dataclasses), samples.py (sampled messages -> LogSensors),
inspect.py (`inspect_log`), overrides.py (what the user set, the configured inputs, the merge),
plans.py (one plan per front end), choose.py (`choose_sensors` and its rules), choice.py
(`SensorChoice`), live.py (`inspect_bus`, `configure_live`).
"""

from mapg_robot.mapping.autoconfig.choice import SensorChoice
from mapg_robot.mapping.autoconfig.choose import choose_sensors
from mapg_robot.mapping.autoconfig.inspect import inspect_log
from mapg_robot.mapping.autoconfig.live import configure_live, inspect_bus
from mapg_robot.mapping.autoconfig.overrides import configured_inputs, explicit_paths
from mapg_robot.mapping.autoconfig.plans import NO_RETURN_FRACTION
from mapg_robot.mapping.autoconfig.sensors import (
    CLOUD,
    COLOUR_ENCODINGS,
    DEPTH_ENCODINGS,
    IMAGE,
    INFO,
    LASER,
    MAX_LISTED_TOPICS,
    ODOM,
    RANGE_TYPES,
    TF,
    CameraInfoInfo,
    CloudInfo,
    ImageInfo,
    LaserInfo,
    LogSensors,
    OdomInfo,
)

__all__ = [
    "CLOUD", "COLOUR_ENCODINGS", "DEPTH_ENCODINGS", "IMAGE", "INFO", "LASER", "MAX_LISTED_TOPICS", "NO_RETURN_FRACTION",
    "ODOM", "RANGE_TYPES", "TF", "CameraInfoInfo", "CloudInfo", "ImageInfo", "LaserInfo", "LogSensors", "OdomInfo",
    "SensorChoice", "choose_sensors", "configure_live", "configured_inputs", "explicit_paths", "inspect_bus",
    "inspect_log",
]

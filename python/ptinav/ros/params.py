"""The node's parameters: a standard ``ros__parameters`` YAML file (docs/ros.md).

::

    ptinav:                       # the node's name (or /**)
      ros__parameters:
        use_sim_time: false
        ros:                      # the node's own: topics, frames, rates
          cmd_vel_stamped: true
        steering:                 # every table of the robot TOML, same names and checks
          max_speed_mps: 0.4
        task:
          gyro_calibration_s: 5.0

Everything but ``use_sim_time`` and the ``ros`` table is a table of the robot
configuration (docs/configuration.md) and goes through :func:`ptinav.config.config_from_dict`,
so a key means the same and is checked the same in both files. The device tables
(``lms``, ``gyro``, ``robot``) name serial ports and have no meaning here: they are refused.
Dotted names (``steering.max_speed_mps: 0.4``), as ``ros2 param dump`` writes them, are
accepted as well.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping, Union

from ptinav.config import Config, ConfigError, config_from_dict

_DEVICE_TABLES = ("lms", "gyro", "robot")


@dataclass(frozen=True)
class RosParams:
    """The node's own parameters (the ``ros`` table).

    Attributes
    ----------
    scan_topic, imu_topic, odom_topic, goal_topic : str
        Inputs: sensor_msgs/LaserScan (with intensities), sensor_msgs/Imu,
        nav_msgs/Odometry, geometry_msgs/PoseStamped (``/goal_pose``, the RViz and Nav2
        convention).
    cmd_vel_topic : str
        Output: geometry_msgs/Twist, or TwistStamped with ``cmd_vel_stamped``.
    cmd_vel_stamped : bool
        Publish TwistStamped, stamped with the header stamp of the scan that completed the
        cycle (a stop outside a cycle: the node's clock), frame ``base_frame``.
    traversability_topic, elevation_topic, markers_topic, diagnostics_topic : str
        nav_msgs/OccupancyGrid (transient local), sensor_msgs/PointCloud2,
        visualization_msgs/MarkerArray, diagnostic_msgs/DiagnosticArray.
    odom_frame, base_frame, laser_frame : str
        REP-105 frames: the odometry frame the goal and the maps are given in, the body,
        the scanner.
    map_period_s : float
        Least time between two publications of the maps [s] (1.0).
    diagnostics_period_s : float
        Time between two DiagnosticArrays [s] (1.0).
    sensor_qos : str
        Reliability of the three sensor subscriptions: ``"best_effort"`` (default: takes
        any publisher, as the sensor-data QoS of most drivers is best effort) or
        ``"reliable"`` (only reliable publishers, and no loss between them).
    queue_depth : int
        History of each subscription (keep last) [messages] (20: more than a cycle's 7
        scans, so that a busy executor drops none).
    """

    scan_topic: str = "scan"
    imu_topic: str = "imu"
    odom_topic: str = "odom"
    goal_topic: str = "/goal_pose"
    cmd_vel_topic: str = "cmd_vel"
    cmd_vel_stamped: bool = False
    traversability_topic: str = "traversability"
    elevation_topic: str = "elevation"
    markers_topic: str = "pti_histogram"
    diagnostics_topic: str = "/diagnostics"
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    laser_frame: str = "laser"
    map_period_s: float = 1.0
    diagnostics_period_s: float = 1.0
    sensor_qos: str = "best_effort"
    queue_depth: int = 20

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "str" and (not isinstance(v, str) or not v or any(c.isspace() for c in v)):
                raise ValueError(f"ros.{f.name}: must be a non-empty name without spaces, got {v!r}")
        if not isinstance(self.cmd_vel_stamped, bool):
            raise ValueError(f"ros.cmd_vel_stamped: must be true or false, got {self.cmd_vel_stamped!r}")
        for name in ("map_period_s", "diagnostics_period_s"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and 0.05 <= v <= 3600.0)
            ):
                raise ValueError(f"ros.{name}: must lie in [0.05, 3600] s, got {v!r}")
        if self.sensor_qos not in ("best_effort", "reliable"):
            raise ValueError(f"ros.sensor_qos: must be 'best_effort' or 'reliable', got {self.sensor_qos!r}")
        q = self.queue_depth
        if isinstance(q, bool) or not isinstance(q, int) or not 1 <= q <= 1000:
            raise ValueError(f"ros.queue_depth: must be an integer in 1 … 1000, got {q!r}")


@dataclass(frozen=True)
class NodeParams:
    """Everything the node is configured with: ``config`` (the robot tables),
    ``ros`` (:class:`RosParams`) and ``use_sim_time``."""

    config: Config
    ros: RosParams
    use_sim_time: bool = False


def _unflatten(table: Mapping[str, Any], source: str) -> dict:
    out: dict = {}
    for key, value in table.items():
        if not isinstance(key, str):
            raise ConfigError(str(key), "parameter names must be text", source)
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(key, "is both a value and a table", source)
        if isinstance(value, Mapping):
            sub = _unflatten(value, source)
            existing = node.setdefault(parts[-1], {})
            if not isinstance(existing, dict):
                raise ConfigError(key, "is both a value and a table", source)
            existing.update(sub)
        else:
            node[parts[-1]] = value
    return out


def node_params_from_dict(params: Mapping[str, Any], source: str = "") -> NodeParams:
    """:class:`NodeParams` of the contents of ``ros__parameters``.

    Raises ConfigError naming ``source`` and the dotted key."""
    if not isinstance(params, Mapping):
        raise ConfigError("ros__parameters", "must be a mapping of parameter names", source)
    tables = _unflatten(params, source)
    sim_time = tables.pop("use_sim_time", False)
    if not isinstance(sim_time, bool):
        raise ConfigError("use_sim_time", f"must be true or false, got {sim_time!r}", source)
    ros_table = tables.pop("ros", {})
    if not isinstance(ros_table, Mapping):
        raise ConfigError("ros", "must be a table", source)
    known = {f.name for f in fields(RosParams)}
    for key in ros_table:
        if key not in known:
            raise ConfigError(f"ros.{key}", "unknown parameter", source)
    try:
        ros = RosParams(**dict(ros_table))
    except ValueError as exc:
        key, _, reason = str(exc).partition(": ")
        raise ConfigError(key, reason, source) from None
    for name in _DEVICE_TABLES:
        if name in tables:
            raise ConfigError(
                name, "names a serial device; ptinav ros reads topics (see the ros table)", source
            )
    return NodeParams(config_from_dict(tables, source), ros, sim_time)


def load_node_params(path: Union[str, os.PathLike, None], node_name: str = "ptinav") -> NodeParams:
    """Read a ``ros__parameters`` YAML file (None: the defaults). The file's top-level key
    is the node's name (``node_name``, with or without a leading slash) or ``/**``.

    Raises ConfigError for an unreadable file, bad YAML or a bad parameter."""
    if path is None:
        return node_params_from_dict({})
    import yaml

    source = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", "no such parameter file", source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"cannot read: {exc}", source) from None
    if len(text) > 1_000_000:
        raise ConfigError("", "larger than 1 MB: not a parameter file", source)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = " ".join(str(exc).split())
        raise ConfigError("", f"not YAML: {first}", source) from None
    if doc is None:
        return node_params_from_dict({}, source)
    if not isinstance(doc, Mapping):
        raise ConfigError("", "a parameter file maps node names to their ros__parameters", source)
    names = (node_name, "/" + node_name.lstrip("/"), "/**")
    for name in names:
        if name in doc:
            entry = doc[name]
            break
    else:
        raise ConfigError(
            "", f"no entry for node {node_name!r} (or /**); found {sorted(map(str, doc))}", source
        )
    if not isinstance(entry, Mapping) or "ros__parameters" not in entry:
        raise ConfigError(str(name), "must hold ros__parameters", source)
    return node_params_from_dict(entry["ros__parameters"] or {}, source)

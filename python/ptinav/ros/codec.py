"""ROS 2 messages ↔ ptinav samples and outputs (docs/ros.md). No I/O.

Messages are the rosbags type store's classes and travel as CDR bytes
(:func:`serialize`, :func:`deserialize`): the node hands rclpy the bytes, the recorder
writes them into a rosbag2, the replay reads them back, so all three see one encoding,
bit for bit.

Conventions (REP-103, REP-105, sensor_msgs): SI units; a header stamp is an integer of
nanoseconds; ``LaserScan.header.stamp`` is the time of the first beam, beam i is measured
``i · time_increment`` later and lies at ``angle_min + i · angle_increment`` (counter-
clockwise, the LMS 200's order: value 0 is the rightmost); a range outside
[range_min, range_max] or not finite is no return (REP-117). ``intensities`` are the
scanner's reflectivity in its own units (the LMS 200's 8-bit value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from rosbags.typesys import Stores, get_typestore

from ptinav import frames

#: The message definitions of the ROS 2 release the PyPI wheels are built from.
TYPESTORE = get_typestore(Stores.ROS2_KILTED)

LASER_SCAN = "sensor_msgs/msg/LaserScan"
IMU = "sensor_msgs/msg/Imu"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
POINT_CLOUD2 = "sensor_msgs/msg/PointCloud2"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"

_T = TYPESTORE.types
Time = _T["builtin_interfaces/msg/Time"]
Duration = _T["builtin_interfaces/msg/Duration"]
Header = _T["std_msgs/msg/Header"]
ColorRGBA = _T["std_msgs/msg/ColorRGBA"]
Vector3 = _T["geometry_msgs/msg/Vector3"]
Point = _T["geometry_msgs/msg/Point"]
Quaternion = _T["geometry_msgs/msg/Quaternion"]
Pose = _T["geometry_msgs/msg/Pose"]
PoseWithCovariance = _T["geometry_msgs/msg/PoseWithCovariance"]
Twist = _T["geometry_msgs/msg/Twist"]
TwistStamped = _T["geometry_msgs/msg/TwistStamped"]
TwistWithCovariance = _T["geometry_msgs/msg/TwistWithCovariance"]
PoseStamped = _T["geometry_msgs/msg/PoseStamped"]
LaserScan = _T[LASER_SCAN]
Imu = _T[IMU]
Odometry = _T[ODOMETRY]
OccupancyGrid = _T[OCCUPANCY_GRID]
MapMetaData = _T["nav_msgs/msg/MapMetaData"]
PointCloud2 = _T[POINT_CLOUD2]
PointField = _T["sensor_msgs/msg/PointField"]
Marker = _T["visualization_msgs/msg/Marker"]
MarkerArray = _T[MARKER_ARRAY]
DiagnosticArray = _T[DIAGNOSTIC_ARRAY]
DiagnosticStatus = _T["diagnostic_msgs/msg/DiagnosticStatus"]
KeyValue = _T["diagnostic_msgs/msg/KeyValue"]
Clock = _T[CLOCK]

_COV9 = np.zeros(9, dtype=np.float64)
_COV36 = np.zeros(36, dtype=np.float64)
_NO_ORIENTATION = np.array([-1.0] + [0.0] * 8)  # sensor_msgs/Imu: covariance[0] = -1


def serialize(msg) -> bytes:
    """CDR bytes of a message (what rclpy publishes and rosbag2 stores)."""
    return bytes(TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def deserialize(data, msgtype: str):
    """The message of CDR bytes ``data`` of type ``msgtype`` (e.g. :data:`LASER_SCAN`).

    Raises ValueError when the bytes are not such a message."""
    try:
        return TYPESTORE.deserialize_cdr(bytes(data), msgtype)
    except Exception as exc:  # the deserializer's errors are of many kinds: truncated, bad sizes
        raise ValueError(f"not a {msgtype}: {type(exc).__name__}: {exc}") from None


# --- time -------------------------------------------------------------------------------


def stamp_ns(header) -> int:
    """A header's stamp [ns]."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def seconds_to_ns(t: float) -> int:
    """Seconds to the nearest nanosecond."""
    return int(round(float(t) * 1e9))


def ns_to_seconds(ns: int) -> float:
    """Nanoseconds to seconds (the loop's and the navigator's clock unit)."""
    return ns * 1e-9


def time_msg(ns: int):
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int, frame_id: str):
    return Header(stamp=time_msg(ns), frame_id=frame_id)


def clock_msg(ns: int):
    return Clock(clock=time_msg(ns))


def quaternion_from_yaw(yaw: float):
    """The Quaternion message of Rz(yaw) (:func:`ptinav.frames.quaternion_from_yaw`)."""
    x, y, z, w = frames.quaternion_from_yaw(yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def yaw_of(q) -> float:
    """Yaw [rad] of a Quaternion message (ZYX Euler angles, REP-103)."""
    return frames.yaw_from_quaternion(q.x, q.y, q.z, q.w)


def forward_axis(q) -> np.ndarray:
    """The body x axis of orientation ``q`` in the parent frame (unit length)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError("orientation: not a quaternion")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])


# --- scans ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RosScan:
    """A decoded LaserScan in the form of :class:`ptinav.nav.interfaces.Laser` readings.

    Attributes
    ----------
    t_monotonic : float
        Arrival at the node, on the node's clock [s].
    t_scan : float
        Time of the scan's middle beam (stamp + (n − 1)/2 · time_increment) [s]; the
        navigator registers the scan at the pose of this time.
    ranges_m, valid, reflectivity : numpy.ndarray
        float64 ranges [m] (NaN where no return), validity, reflectivity (float64; zeros
        when the message has no intensities).
    stamp_ns : int
        The header stamp [ns].
    """

    t_monotonic: float
    t_scan: float
    ranges_m: np.ndarray
    valid: np.ndarray
    reflectivity: np.ndarray
    stamp_ns: int


def decode_scan(msg, layout, t_arrival: Optional[float] = None) -> RosScan:
    """A LaserScan as a :class:`RosScan`, checked against the navigator's
    :class:`ptinav.core.ScanLayout` (beam count, first bearing, step; 1e-4 rad, since the
    angles are float32).

    Raises ValueError naming the mismatch."""
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    n = ranges.shape[0]
    if n != layout.beams:
        raise ValueError(f"LaserScan: {n} ranges, the parameters say scan.beams = {layout.beams}")
    if abs(float(msg.angle_min) - layout.first_bearing_rad) > 1e-4:
        raise ValueError(
            f"LaserScan: angle_min {float(msg.angle_min):.6f} rad, the parameters say "
            f"scan.first_bearing_rad = {layout.first_bearing_rad:.6f}"
        )
    if abs(float(msg.angle_increment) - layout.angular_step_rad) > 1e-4:
        raise ValueError(
            f"LaserScan: angle_increment {float(msg.angle_increment):.6f} rad, the "
            f"parameters say scan.angular_step_rad = {layout.angular_step_rad:.6f}"
        )
    inten = np.asarray(msg.intensities, dtype=np.float64)
    if inten.shape[0] == 0:
        refl = np.zeros(n)
    elif inten.shape[0] != n:
        raise ValueError(f"LaserScan: {inten.shape[0]} intensities for {n} ranges")
    else:
        refl = np.where(np.isfinite(inten), inten, 0.0)
    lo, hi = float(msg.range_min), float(msg.range_max)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(ranges) & (ranges >= lo) & (ranges <= hi)
    ranges = np.where(valid, ranges, np.nan)
    ns = stamp_ns(msg.header)
    t0 = ns_to_seconds(ns)
    t_mid = t0 + 0.5 * (n - 1) * float(msg.time_increment)
    return RosScan(t_arrival if t_arrival is not None else t0, t_mid, ranges, valid, refl, ns)


def encode_scan(
    ns: int,
    ranges,
    reflectivity,
    valid,
    layout,
    *,
    time_increment_s: float,
    scan_time_s: float,
    range_min_m: float = 0.0,
    range_max_m: float = 8.183,
    frame_id: str = "laser",
):
    """A LaserScan of one scan stamped ``ns`` (its first beam) [ns]; invalid values are
    +inf (no return, REP-117); the reflectivity goes into ``intensities``."""
    r = np.asarray(ranges, dtype=np.float64)
    v = np.asarray(valid, dtype=bool)
    out = np.where(v, r, np.inf).astype(np.float32)
    return LaserScan(
        header=header(ns, frame_id),
        angle_min=float(layout.first_bearing_rad),
        angle_max=float(layout.first_bearing_rad + (layout.beams - 1) * layout.angular_step_rad),
        angle_increment=float(layout.angular_step_rad),
        time_increment=float(time_increment_s),
        scan_time=float(scan_time_s),
        range_min=float(range_min_m),
        range_max=float(range_max_m),
        ranges=out,
        intensities=np.asarray(reflectivity, dtype=np.float32),
    )


# --- IMU --------------------------------------------------------------------------------

#: Standard gravity [m/s²] (the Imu's linear acceleration unit; the VG700M reports g).
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class RosRates:
    """A decoded Imu's body rates, as a :class:`ptinav.nav.interfaces.Gyro` reading:
    ``t_monotonic`` (the stamp) [s], ``rates_radps`` (x, y, z) [rad/s] and
    ``gravity_body``, the direction of gravity in body axes [g] when the message carries a
    linear acceleration (None when it is marked unknown)."""

    t_monotonic: float
    rates_radps: Tuple[float, float, float]
    stamp_ns: int
    gravity_body: Optional[Tuple[float, float, float]] = None


def decode_imu(msg) -> RosRates:
    """The angular velocity of an Imu (its frame is taken as base_link's axes) and, unless
    its covariance marks it unknown (element 0 = −1, sensor_msgs/Imu), the linear
    acceleration as gravity: an accelerometer at rest measures the specific force, +1 g
    up, so gravity is its negative."""
    w = msg.angular_velocity
    ns = stamp_ns(msg.header)
    gravity = None
    cov = msg.linear_acceleration_covariance
    if len(cov) and float(cov[0]) != -1.0:
        a = msg.linear_acceleration
        gravity = (
            -float(a.x) / STANDARD_GRAVITY,
            -float(a.y) / STANDARD_GRAVITY,
            -float(a.z) / STANDARD_GRAVITY,
        )
    return RosRates(ns_to_seconds(ns), (float(w.x), float(w.y), float(w.z)), ns, gravity)


def encode_imu(ns: int, rates, frame_id: str = "base_link", gravity=None):
    """An Imu with the angular velocity ``rates`` [rad/s] and, if given, the linear
    acceleration of a unit at rest that feels ``gravity`` (body axes [g]: the specific
    force −gravity · g₀ [m/s²]); the orientation, and the acceleration when not given,
    are marked unknown (covariance[0] = −1)."""
    wx, wy, wz = (float(v) for v in rates)
    if gravity is None:
        acc, acc_cov = Vector3(x=0.0, y=0.0, z=0.0), _NO_ORIENTATION.copy()
    else:
        gx, gy, gz = (-float(v) * STANDARD_GRAVITY for v in gravity)
        acc, acc_cov = Vector3(x=gx, y=gy, z=gz), _COV9.copy()
    return Imu(
        header=header(ns, frame_id),
        orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=_NO_ORIENTATION.copy(),
        angular_velocity=Vector3(x=wx, y=wy, z=wz),
        angular_velocity_covariance=_COV9.copy(),
        linear_acceleration=acc,
        linear_acceleration_covariance=acc_cov,
    )


# --- odometry ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RosTravel:
    """Wheel travel since the previous Odometry, as a :class:`ptinav.nav.interfaces.Base`
    encoder reading: ``t_monotonic`` (the stamp) [s], ``d_left_m`` = ``d_right_m`` [m]."""

    t_monotonic: float
    d_left_m: float
    d_right_m: float
    stamp_ns: int


class OdometryTravel:
    """Odometry poses → travel along the body x axis between consecutive messages.

    The pose estimator uses only the mean wheel travel of each interval (docs/pose-
    estimator.md: the attitude comes from the gyro), so both wheels get the travel: the
    length of the displacement, negative when it points backwards (its projection on the
    mean of the two body x axes). The first message gives no travel; it is the origin.
    """

    def __init__(self) -> None:
        self._last: Optional[Tuple[np.ndarray, np.ndarray]] = None
        #: Newest odometry pose (x, y, z, yaw) in the odom frame.
        self.pose: Optional[Tuple[float, float, float, float]] = None

    def reset(self) -> None:
        self._last = None

    def feed(self, msg) -> RosTravel:
        """Travel up to this message (ValueError for a non-finite pose)."""
        p = msg.pose.pose
        pos = np.array([p.position.x, p.position.y, p.position.z], dtype=np.float64)
        if not np.all(np.isfinite(pos)):
            raise ValueError("Odometry: position not finite")
        fwd = forward_axis(p.orientation)
        ns = stamp_ns(msg.header)
        d = 0.0
        if self._last is not None:
            dp = pos - self._last[0]
            d = float(math.sqrt(float(dp @ dp)))
            if float(dp @ (fwd + self._last[1])) < 0.0:
                d = -d
        self._last = (pos, fwd)
        self.pose = (float(pos[0]), float(pos[1]), float(pos[2]), yaw_of(p.orientation))
        return RosTravel(ns_to_seconds(ns), d, d, ns)


class WheelOdometry:
    """Planar wheel odometry: encoder travel increments → Odometry messages (what a
    differential-drive base's driver publishes; the simulated robot's, here).

    Parameters
    ----------
    track_m : float
        Distance between the wheels' contact lines [m] (the heading comes from the
        difference of the two wheels' travel).
    """

    def __init__(self, track_m: float, odom_frame: str = "odom", base_frame: str = "base_link") -> None:
        self.track_m = float(track_m)
        self.odom_frame, self.base_frame = odom_frame, base_frame
        self.x = self.y = self.yaw = 0.0

    def step(self, ns: int, d_left_m: float, d_right_m: float, dt_s: float):
        """Advance by one increment and return its Odometry (twist over ``dt_s``)."""
        ds = 0.5 * (d_left_m + d_right_m)
        dyaw = (d_right_m - d_left_m) / self.track_m
        mid = self.yaw + 0.5 * dyaw
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.yaw += dyaw
        v = ds / dt_s if dt_s > 0 else 0.0
        w = dyaw / dt_s if dt_s > 0 else 0.0
        return Odometry(
            header=header(ns, self.odom_frame),
            child_frame_id=self.base_frame,
            pose=PoseWithCovariance(
                pose=Pose(
                    position=Point(x=self.x, y=self.y, z=0.0), orientation=quaternion_from_yaw(self.yaw)
                ),
                covariance=_COV36.copy(),
            ),
            twist=TwistWithCovariance(
                twist=Twist(linear=Vector3(x=v, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=w)),
                covariance=_COV36.copy(),
            ),
        )


# --- commands and goals -----------------------------------------------------------------


def encode_twist(v: float, omega: float, *, stamped: bool = False, ns: int = 0, frame_id: str = "base_link"):
    """cmd_vel: Twist, or TwistStamped stamped ``ns`` in ``frame_id``."""
    t = Twist(linear=Vector3(x=float(v), y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=float(omega)))
    if stamped:
        return TwistStamped(header=header(ns, frame_id), twist=t)
    return t


def decode_twist(msg) -> Tuple[float, float]:
    """(v [m/s], ω [rad/s]) of a Twist or TwistStamped."""
    t = getattr(msg, "twist", msg)
    return float(t.linear.x), float(t.angular.z)


@dataclass(frozen=True)
class Goal:
    """A goal pose: ``frame_id``, ``x``, ``y`` [m], ``yaw`` [rad], ``stamp_ns``."""

    frame_id: str
    x: float
    y: float
    yaw: float
    stamp_ns: int


def decode_goal(msg) -> Goal:
    p = msg.pose
    x, y = float(p.position.x), float(p.position.y)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError("goal_pose: position not finite")
    return Goal(str(msg.header.frame_id), x, y, yaw_of(p.orientation), stamp_ns(msg.header))


def encode_goal(ns: int, x: float, y: float, frame_id: str = "odom", yaw: float = 0.0):
    return PoseStamped(
        header=header(ns, frame_id),
        pose=Pose(position=Point(x=float(x), y=float(y), z=0.0), orientation=quaternion_from_yaw(yaw)),
    )


# --- outputs ----------------------------------------------------------------------------


def encode_occupancy(
    ns: int,
    values: np.ndarray,
    cell_m: float,
    origin_xy: Tuple[float, float],
    origin_yaw: float,
    frame_id: str = "odom",
):
    """An OccupancyGrid of ``values`` (int8, rows +y, columns +x; −1 unknown, 0 … 100),
    its cell (0, 0)'s outer corner at ``origin_xy`` [m] with the grid's x axis at
    ``origin_yaw`` [rad] in ``frame_id``."""
    v = np.ascontiguousarray(values, dtype=np.int8)
    rows, cols = v.shape
    stamp = time_msg(ns)
    info = MapMetaData(
        map_load_time=stamp,
        resolution=float(cell_m),
        width=cols,
        height=rows,
        origin=Pose(
            position=Point(x=float(origin_xy[0]), y=float(origin_xy[1]), z=0.0),
            orientation=quaternion_from_yaw(origin_yaw),
        ),
    )
    return OccupancyGrid(header=header(ns, frame_id), info=info, data=v.reshape(-1))


def decode_occupancy(msg) -> np.ndarray:
    """The values of an OccupancyGrid (rows +y, columns +x)."""
    return np.asarray(msg.data, dtype=np.int8).reshape(int(msg.info.height), int(msg.info.width))


_FLOAT32 = 7  # sensor_msgs/PointField FLOAT32


def encode_cloud(ns: int, xyz: np.ndarray, frame_id: str = "odom"):
    """A PointCloud2 of float32 x, y, z points (the elevation map's cell centres)."""
    pts = np.ascontiguousarray(xyz, dtype=np.float32).reshape(-1, 3)
    fields = [PointField(name=n, offset=4 * k, datatype=_FLOAT32, count=1) for k, n in enumerate("xyz")]
    return PointCloud2(
        header=header(ns, frame_id),
        height=1,
        width=pts.shape[0],
        fields=fields,
        is_bigendian=False,
        point_step=12,
        row_step=12 * pts.shape[0],
        data=pts.view(np.uint8).reshape(-1),
        is_dense=True,
    )


def decode_cloud(msg) -> np.ndarray:
    return np.asarray(msg.data, dtype=np.uint8).view(np.float32).reshape(-1, 3)


_ADD, _DELETEALL = 0, 3
_LINE_LIST, _LINE_STRIP = 5, 4


def _color(r, g, b, a=1.0):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _marker(ns_stamp, frame_id, ns_name, mtype, points, colors, width, action=_ADD):
    zero = Point(x=0.0, y=0.0, z=0.0)
    return Marker(
        header=header(ns_stamp, frame_id),
        ns=ns_name,
        id=0,
        type=mtype,
        action=action,
        pose=Pose(position=zero, orientation=quaternion_from_yaw(0.0)),
        scale=Vector3(x=float(width), y=0.0, z=0.0),
        color=_color(1, 1, 1),
        lifetime=Duration(sec=0, nanosec=0),
        frame_locked=False,
        points=points,
        colors=colors,
        texture_resource="",
        texture=_T["sensor_msgs/msg/CompressedImage"](
            header=header(0, ""), format="", data=np.zeros(0, dtype=np.uint8)
        ),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=_T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False,
    )


def encode_histogram_markers(
    ns: int,
    histogram: np.ndarray,
    blocked: np.ndarray,
    valleys,
    winning: int,
    heading_rad: float,
    yaw_rad: float,
    *,
    radius_m: float = 0.5,
    scale_m: float = 1.0,
    frame_id: str = "base_link",
):
    """The PTI histogram as a MarkerArray around the robot (``base_link``): one radial
    line per sector, of length radius + scale·h/max(h) (grey free, red blocked), the
    winning valley's arc in green, and the chosen heading as a blue line. Sector k spans
    [k, k + 1)·360°/n, measured in the navigation frame from its x axis, as does
    ``heading_rad``; the robot's yaw there, ``yaw_rad``, turns both into base_link."""
    h = np.nan_to_num(np.asarray(histogram, dtype=np.float64), nan=0.0)
    n = h.shape[0]
    top = float(h.max()) if n and h.max() > 0 else 1.0
    b = np.asarray(blocked, dtype=bool) if blocked is not None and len(blocked) == n else np.zeros(n, bool)
    pts, cols = [], []
    step = 2.0 * math.pi / max(n, 1)
    for k in range(n):
        a = (k + 0.5) * step - yaw_rad
        r1 = radius_m + scale_m * h[k] / top
        c, s = math.cos(a), math.sin(a)
        pts += [Point(x=radius_m * c, y=radius_m * s, z=0.0), Point(x=r1 * c, y=r1 * s, z=0.0)]
        col = _color(0.9, 0.1, 0.1) if b[k] else _color(0.6, 0.6, 0.6)
        cols += [col, col]
    markers = [
        _marker(ns, frame_id, "", _LINE_LIST, [], [], 0.0, action=_DELETEALL),
        _marker(ns, frame_id, "pti_histogram", _LINE_LIST, pts, cols, 0.02),
    ]
    arc = []
    if 0 <= winning < len(valleys):
        k0, k1 = valleys[winning]
        k = k0
        while True:
            a = (k + 0.5) * step - yaw_rad
            arc.append(Point(x=radius_m * math.cos(a), y=radius_m * math.sin(a), z=0.0))
            if k == k1 or len(arc) > n:
                break
            k = (k + 1) % n
    markers.append(
        _marker(ns, frame_id, "pti_valley", _LINE_STRIP, arc, [_color(0.1, 0.8, 0.1)] * len(arc), 0.04)
    )
    hx, hy = math.cos(heading_rad - yaw_rad), math.sin(heading_rad - yaw_rad)
    tip = radius_m + scale_m
    markers.append(
        _marker(
            ns,
            frame_id,
            "pti_heading",
            _LINE_LIST,
            [Point(x=0.0, y=0.0, z=0.0), Point(x=tip * hx, y=tip * hy, z=0.0)],
            [_color(0.1, 0.3, 1.0)] * 2,
            0.03,
        )
    )
    return MarkerArray(markers=markers)


OK, WARN, ERROR, STALE = 0, 1, 2, 3


def encode_diagnostics(
    ns: int, name: str, level: int, message: str, values: dict, hardware_id: str = "ptinav"
):
    """A DiagnosticArray of one status whose key/values are ``values`` (as text)."""
    kv = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    status = DiagnosticStatus(
        level=int(level), name=name, message=message, hardware_id=hardware_id, values=kv
    )
    return DiagnosticArray(header=header(ns, ""), status=[status])


def _text(v) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.6g}"
    return str(v)

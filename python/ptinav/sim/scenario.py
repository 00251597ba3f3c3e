"""Scenario files of the urban-terrain simulator (docs/simulator.md, "Scenario files").

A scenario is a TOML file (or the same structure built in Python): the world's extent and
raster, the start and the goal, a time limit, and an ordered list of terrain features
(boxes, ramps, bumps). Unknown keys and impossible values raise :class:`ScenarioError`,
whose message starts with the dotted key, e.g. ``features[2].size: must be two positive
numbers`` (list indices count from 0).

Angles are degrees in the file (``yaw``), as the file format fixes; the Python classes name them
``yaw_deg`` and offer ``yaw_rad``. Everything else is SI.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

from ptinav import tomlfile
from ptinav.frames import wrap_2pi

__all__ = [
    "Box",
    "Bumps",
    "Goal",
    "Limits",
    "Ramp",
    "Scenario",
    "ScenarioError",
    "Start",
    "World",
    "bundled_scenarios",
    "load_scenario",
    "scenario_from_dict",
]

#: Finest and coarsest simulator raster [m]. The simulator needs ≤ 2 cm to render curbs,
#: depth edges and mixed pixels; finer than 2 mm only costs memory.
MIN_RESOLUTION_M = 0.002
MAX_RESOLUTION_M = 0.02
#: Largest raster the simulator allocates (nodes). Rasterizing peaks at about 45 bytes a
#: node on flat ground (1.1 GB at this limit) and 100 bytes a node when features cover
#: the world (2.4 GB): measured with scripts/world_memory.py (docs/simulator.md).
MAX_NODES = 25_000_000
#: Largest magnitude of any number in a scenario (metres, degrees, seconds): beyond it a
#: value is a mistake, and squaring it would overflow.
MAX_MAGNITUDE = 1e4
#: Longest side of a world [m], longest time limit [s], tallest feature [m], most features.
MAX_EXTENT_M = 1000.0
MAX_TIME_S = 3600.0
MAX_HEIGHT_M = 100.0
MAX_FEATURES = 1000

OPS = ("max", "set", "add")


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message starts with the offending key.

    Attributes
    ----------
    key : str
        Dotted key, e.g. ``"features[2].size"`` (empty for file-level problems).
    reason : str
        What is wrong with it.
    """

    def __init__(self, key: str, reason: str):
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}" if key else reason)

    def within(self, prefix: str) -> "ScenarioError":
        """The same error with ``prefix`` put in front of its key."""
        return ScenarioError(f"{prefix}.{self.key}" if self.key else prefix, self.reason)


# --- value checks (each raises ScenarioError naming `key`) ----------------------------


def _number(
    key: str,
    value: Any,
    *,
    lo: Optional[float] = None,
    lo_open: bool = False,
    hi: Optional[float] = None,
    what: str = "a number",
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(key, f"must be {what}, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond any double
        raise ScenarioError(key, f"must be {what}, got {value!r}") from None
    if not math.isfinite(v):
        raise ScenarioError(key, f"must be {what}, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ScenarioError(key, f"must be {what}, got {value!r}")
    if hi is not None and v > hi:
        raise ScenarioError(key, f"must be {what}, got {value!r}")
    if abs(v) > MAX_MAGNITUDE:
        raise ScenarioError(key, f"must be {what} of magnitude at most {MAX_MAGNITUDE:g}, got {value!r}")
    return v


def _pair(key: str, value: Any, *, positive: bool = False) -> Tuple[float, float]:
    what = (
        "two positive numbers" if positive else "two numbers"
    ) + f", each of magnitude at most {MAX_MAGNITUDE:g}"
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ScenarioError(key, f"must be {what}")
    try:
        a = _number(key, value[0], lo=0.0 if positive else None, lo_open=positive)
        b = _number(key, value[1], lo=0.0 if positive else None, lo_open=positive)
    except ScenarioError:
        raise ScenarioError(key, f"must be {what}") from None
    return (a, b)


def _integer(key: str, value: Any, *, lo: int = 0, hi: int = 2**63 - 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ScenarioError(key, f"must be an integer in {lo} … {hi}, got {value!r}")
    return int(value)


def _text(key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ScenarioError(key, f"must be a string, got {value!r}")
    return value


def _fraction(key: str, value: Any) -> float:
    return _number(key, value, lo=0.0, hi=1.0, what="a number in [0, 1]")


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# --- sections ---------------------------------------------------------------------------


@dataclass(frozen=True)
class World:
    """``[world]``: extent, raster and ground of the simulated world.

    Attributes
    ----------
    size : (float, float)
        Extent in x and y [m]; the world is [0, sx] × [0, sy].
    resolution : float
        Node spacing of the simulator's height field [m], 0.002 … 0.02 (default 0.02).
    roughness : float
        Standard deviation of the ground-height noise [m] (default 0: smooth).
    reflectivity : float
        Ground material, 0 … 1 of the device's full scale (default 0.5).
    seed : int
        Seed of the ground noise and of the bumps (default 0).
    roughness_length : float
        Correlation length of the ground noise [m] (default 0.10; project extension).
    """

    size: Tuple[float, float]
    resolution: float = 0.02
    roughness: float = 0.0
    reflectivity: float = 0.5
    seed: int = 0
    roughness_length: float = 0.10

    def __post_init__(self) -> None:
        _set(self, "size", _pair("size", self.size, positive=True))
        if max(self.size) > MAX_EXTENT_M:
            raise ScenarioError("size", f"must be at most {MAX_EXTENT_M:g} m a side, got {self.size}")
        res = _number(
            "resolution",
            self.resolution,
            lo=MIN_RESOLUTION_M,
            hi=MAX_RESOLUTION_M,
            what=f"a raster in [{MIN_RESOLUTION_M}, {MAX_RESOLUTION_M}] m",
        )
        _set(self, "resolution", res)
        nodes = (math.floor(self.size[0] / res + 1e-9) + 1) * (math.floor(self.size[1] / res + 1e-9) + 1)
        if nodes > MAX_NODES:
            raise ScenarioError(
                "size",
                f"with resolution {res} m needs {nodes} nodes, more than "
                f"{MAX_NODES}: shrink the world or coarsen the raster",
            )
        if min(self.size) < 2 * res:
            raise ScenarioError("size", "must span at least two raster cells")
        _set(
            self,
            "roughness",
            _number("roughness", self.roughness, lo=0.0, hi=1.0, what="a number in [0, 1] m"),
        )
        _set(self, "reflectivity", _fraction("reflectivity", self.reflectivity))
        _set(self, "seed", _integer("seed", self.seed))
        _set(
            self,
            "roughness_length",
            _number(
                "roughness_length",
                self.roughness_length,
                lo=res,
                hi=max(self.size),
                what=f"a length between the resolution ({res} m) and the world's size",
            ),
        )


@dataclass(frozen=True)
class Start:
    """``[start]``: where the robot's body origin starts, and its heading.

    Attributes
    ----------
    xy : (float, float)
        Position [m].
    yaw_deg : float
        Heading [deg] from +x, counter-clockwise (TOML key ``yaw``).
    """

    xy: Tuple[float, float]
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "xy", _pair("xy", self.xy))
        _set(self, "yaw_deg", _number("yaw", self.yaw_deg, what="a heading [°]"))

    @property
    def yaw_rad(self) -> float:
        """Heading [rad], wrapped into [0, 2π)."""
        return wrap_2pi(math.radians(self.yaw_deg))


@dataclass(frozen=True)
class Goal:
    """``[goal]``: the target and how close counts as reached.

    Attributes
    ----------
    xy : (float, float)
        Target position [m].
    tolerance : float
        Radius around the target that counts as reached [m] (default 0.3).
    """

    xy: Tuple[float, float]
    tolerance: float = 0.3

    def __post_init__(self) -> None:
        _set(self, "xy", _pair("xy", self.xy))
        _set(
            self,
            "tolerance",
            _number(
                "tolerance",
                self.tolerance,
                lo=0.0,
                lo_open=True,
                hi=MAX_EXTENT_M,
                what=f"a number in (0, {MAX_EXTENT_M:g}] m",
            ),
        )


@dataclass(frozen=True)
class Limits:
    """``[limits]``: when a run counts as failed.

    Attributes
    ----------
    time_s : float
        Simulated seconds before the run counts as failed (TOML key ``time``).
    """

    time_s: float

    def __post_init__(self) -> None:
        _set(
            self,
            "time_s",
            _number(
                "time",
                self.time_s,
                lo=0.0,
                lo_open=True,
                hi=MAX_TIME_S,
                what=f"a number of seconds in (0, {MAX_TIME_S:g}]",
            ),
        )


class _Feature:
    """Fields and checks shared by every feature: a yaw-rotated rectangle and an op."""

    kind: str = ""

    def _check_common(self) -> None:
        _set(self, "center", _pair("center", self.center))
        _set(self, "size", _pair("size", self.size, positive=True))
        _set(self, "yaw_deg", _number("yaw", self.yaw_deg, what="an angle [°]"))
        if self.op not in OPS:
            raise ScenarioError("op", f"must be one of {', '.join(OPS)}, got {self.op!r}")
        if self.reflectivity is not None:
            _set(self, "reflectivity", _fraction("reflectivity", self.reflectivity))

    @property
    def yaw_rad(self) -> float:
        """Rotation of the feature's own x axis from +x [rad]."""
        return math.radians(self.yaw_deg)


@dataclass(frozen=True)
class Box(_Feature):
    """A solid block: sidewalk or platform (its edges are curbs), obstacle, step.

    Attributes
    ----------
    center : (float, float)
        Centre of the rectangle [m].
    size : (float, float)
        Length along the feature's own x and width along its own y [m].
    height : float
        Height of its top [m] (for ``op = "add"``: added height).
    yaw_deg : float
        Rotation of the feature's x axis from +x [deg] (TOML ``yaw``).
    op : str
        ``"max"`` (default), ``"set"`` (also carves, e.g. a depression) or ``"add"``.
    reflectivity : float or None
        Material where the feature forms the surface, 0 … 1; None keeps what is there.
    """

    center: Tuple[float, float]
    size: Tuple[float, float]
    height: float
    yaw_deg: float = 0.0
    op: str = "max"
    reflectivity: Optional[float] = None
    kind = "box"

    def __post_init__(self) -> None:
        self._check_common()
        _set(
            self,
            "height",
            _number(
                "height",
                self.height,
                lo=-MAX_HEIGHT_M,
                hi=MAX_HEIGHT_M,
                what=f"a height in [-{MAX_HEIGHT_M:g}, {MAX_HEIGHT_M:g}] m",
            ),
        )


@dataclass(frozen=True)
class Ramp(_Feature):
    """A plane rising along the feature's own +x (curb ramp, wheelchair ramp).

    Attributes
    ----------
    center, size, yaw_deg, op, reflectivity
        As for :class:`Box`; ``size`` is [length, width], ``yaw`` the uphill direction.
    rise : float
        Height gained over the length [m].
    base : float
        Height at the low end [m] (default 0).
    """

    center: Tuple[float, float]
    size: Tuple[float, float]
    rise: float
    base: float = 0.0
    yaw_deg: float = 0.0
    op: str = "max"
    reflectivity: Optional[float] = None
    kind = "ramp"

    def __post_init__(self) -> None:
        self._check_common()
        _set(
            self,
            "rise",
            _number(
                "rise",
                self.rise,
                lo=-MAX_HEIGHT_M,
                hi=MAX_HEIGHT_M,
                what=f"a height in [-{MAX_HEIGHT_M:g}, {MAX_HEIGHT_M:g}] m",
            ),
        )
        _set(
            self,
            "base",
            _number(
                "base",
                self.base,
                lo=-MAX_HEIGHT_M,
                hi=MAX_HEIGHT_M,
                what=f"a height in [-{MAX_HEIGHT_M:g}, {MAX_HEIGHT_M:g}] m",
            ),
        )

    @property
    def slope_rad(self) -> float:
        """Inclination of the ramp [rad]."""
        return math.atan2(self.rise, self.size[0])


@dataclass(frozen=True)
class Bumps(_Feature):
    """Smooth uneven ground over a rectangle, tapered to zero at its border.

    The bump height lies in [0, amplitude]: a sum of three cosine waves of random
    direction and phase (wavelengths 0.7–1.3 × ``wavelength``), seeded.

    Attributes
    ----------
    center, size, yaw_deg, op, reflectivity
        As for :class:`Box`.
    amplitude : float
        Highest bump [m], ≥ 0.
    wavelength : float
        Typical distance between bumps [m], > 0.
    seed : int or None
        Seed of the waves; None derives one from the world seed and the feature's index.
    """

    center: Tuple[float, float]
    size: Tuple[float, float]
    amplitude: float
    wavelength: float
    yaw_deg: float = 0.0
    op: str = "max"
    reflectivity: Optional[float] = None
    seed: Optional[int] = None
    kind = "bumps"

    def __post_init__(self) -> None:
        self._check_common()
        _set(
            self,
            "amplitude",
            _number(
                "amplitude",
                self.amplitude,
                lo=0.0,
                hi=MAX_HEIGHT_M,
                what=f"a number in [0, {MAX_HEIGHT_M:g}] m",
            ),
        )
        _set(
            self,
            "wavelength",
            _number(
                "wavelength",
                self.wavelength,
                lo=0.01,
                hi=MAX_EXTENT_M,
                what=f"a number in [0.01, {MAX_EXTENT_M:g}] m",
            ),
        )
        if self.seed is not None:
            _set(self, "seed", _integer("seed", self.seed))


Feature = Union[Box, Ramp, Bumps]
_FEATURE_KINDS = {"box": Box, "ramp": Ramp, "bumps": Bumps}


@dataclass(frozen=True)
class Scenario:
    """A whole scenario (docs/simulator.md, "Scenario files").

    Attributes
    ----------
    name : str
        Short name (the file's stem when the file has none).
    world, start, goal, limits
        The sections of the same names.
    features : tuple of Box, Ramp, Bumps
        Terrain features, applied in order.
    description : str
        What the scenario is for and how its geometry was chosen.
    lidar : dict
        Overrides of :class:`ptinav.sim.lidar.Lms200Params` fields (``[lidar]``).
    robot : dict
        Overrides of :class:`ptinav.sim.robot.P3dxParams` fields (``[robot]``).
    """

    name: str
    world: World
    start: Start
    goal: Goal
    limits: Limits
    features: Tuple[Feature, ...] = ()
    description: str = ""
    lidar: Mapping[str, Any] = field(default_factory=dict)
    robot: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _text("name", self.name)
        _text("description", self.description)
        for key, cls in (("world", World), ("start", Start), ("goal", Goal), ("limits", Limits)):
            if not isinstance(getattr(self, key), cls):
                raise ScenarioError(key, f"must be a {cls.__name__}")
        feats = tuple(self.features)
        for i, f in enumerate(feats):
            if not isinstance(f, (Box, Ramp, Bumps)):
                raise ScenarioError(f"features[{i}]", "must be a Box, Ramp or Bumps")
        _set(self, "features", feats)
        sx, sy = self.world.size
        for key, xy in (("start.xy", self.start.xy), ("goal.xy", self.goal.xy)):
            if not (0.0 <= xy[0] <= sx and 0.0 <= xy[1] <= sy):
                raise ScenarioError(key, f"({xy[0]}, {xy[1]}) lies outside the world [0, {sx}] × [0, {sy}]")
        _set(self, "lidar", _checked_overrides("lidar", self.lidar))
        _set(self, "robot", _checked_overrides("robot", self.robot))

    # -- model parameters --------------------------------------------------------------
    def lidar_params(self):
        """:class:`ptinav.sim.lidar.Lms200Params` with this scenario's overrides."""
        from ptinav.sim.lidar import Lms200Params

        return Lms200Params(**self.lidar)

    def robot_params(self):
        """:class:`ptinav.sim.robot.P3dxParams` with this scenario's overrides."""
        from ptinav.sim.robot import P3dxParams

        return P3dxParams(**self.robot)

    # -- serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict:
        """The scenario as the TOML structure of docs/simulator.md (keys as in the file)."""
        d: dict = {"name": self.name}
        if self.description:
            d["description"] = self.description
        w = self.world
        d["world"] = {
            "size": list(w.size),
            "resolution": w.resolution,
            "roughness": w.roughness,
            "reflectivity": w.reflectivity,
            "seed": w.seed,
            "roughness_length": w.roughness_length,
        }
        d["start"] = {"xy": list(self.start.xy), "yaw": self.start.yaw_deg}
        d["goal"] = {"xy": list(self.goal.xy), "tolerance": self.goal.tolerance}
        d["limits"] = {"time": self.limits.time_s}
        if self.lidar:
            d["lidar"] = dict(self.lidar)
        if self.robot:
            d["robot"] = dict(self.robot)
        feats = []
        for f in self.features:
            fd: dict = {"kind": f.kind}
            for fld in dataclasses.fields(f):
                value = getattr(f, fld.name)
                if value is None:
                    continue
                key = "yaw" if fld.name == "yaw_deg" else fld.name
                fd[key] = list(value) if isinstance(value, tuple) else value
            feats.append(fd)
        if feats:
            d["features"] = feats
        return d

    def to_toml(self) -> str:
        """The scenario as TOML text that :func:`load_scenario` reads back equal."""
        d = self.to_dict()
        lines = []
        for key in ("name", "description"):
            if key in d:
                lines.append(f"{key} = {_toml_value(d[key])}")
        for table in ("world", "start", "goal", "limits", "lidar", "robot"):
            if table in d:
                lines.append("")
                lines.append(f"[{table}]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in d[table].items())
        for fd in d.get("features", []):
            lines.append("")
            lines.append("[[features]]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in fd.items())
        return "\n".join(lines) + "\n"

    def save(self, path: Union[str, os.PathLike]) -> Path:
        """Write :meth:`to_toml` to ``path``; returns the path."""
        p = Path(path)
        p.write_text(self.to_toml(), encoding="utf-8")
        return p


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest round-trip form; finite values only (checked on entry)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


_PARAM_MESSAGE = re.compile(r"^\w+\.(\w+): (.*)$", re.S)


def _checked_overrides(section: str, overrides: Any) -> dict:
    """Validate ``[lidar]`` / ``[robot]`` overrides against the model's parameter class."""
    if not isinstance(overrides, Mapping):
        raise ScenarioError(section, "must be a table of parameter overrides")
    if not overrides:
        return {}
    if section == "lidar":
        from ptinav.sim.lidar import Lms200Params as cls
    else:
        from ptinav.sim.robot import P3dxParams as cls
    names = [f.name for f in dataclasses.fields(cls)]
    for key in overrides:
        if key not in names:
            raise ScenarioError(f"{section}.{key}", f"unknown key (known: {', '.join(names)})")
    try:
        cls(**overrides)
    except (TypeError, ValueError) as exc:
        m = _PARAM_MESSAGE.match(str(exc))
        if m:
            raise ScenarioError(f"{section}.{m.group(1)}", m.group(2)) from None
        raise ScenarioError(section, str(exc)) from None
    return dict(overrides)


# --- reading ----------------------------------------------------------------------------

_TOP_KEYS = ("name", "description", "world", "start", "goal", "limits", "features", "lidar", "robot")
_REQUIRED_TABLES = ("world", "start", "goal", "limits")
_TABLE_KEYS = {
    "world": ({"size"}, {"size", "resolution", "roughness", "reflectivity", "seed", "roughness_length"}),
    "start": ({"xy"}, {"xy", "yaw"}),
    "goal": ({"xy"}, {"xy", "tolerance"}),
    "limits": ({"time"}, {"time"}),
}
_FEATURE_KEYS = {
    "box": ({"center", "size", "height"}, {"kind", "center", "size", "height", "yaw", "op", "reflectivity"}),
    "ramp": (
        {"center", "size", "rise"},
        {"kind", "center", "size", "rise", "base", "yaw", "op", "reflectivity"},
    ),
    "bumps": (
        {"center", "size", "amplitude", "wavelength"},
        {"kind", "center", "size", "amplitude", "wavelength", "yaw", "op", "reflectivity", "seed"},
    ),
}


def _check_keys(prefix: str, table: Any, required: set, allowed: set) -> dict:
    if not isinstance(table, Mapping):
        raise ScenarioError(prefix, "must be a table")
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{prefix}.{key}", f"unknown key (known: {', '.join(sorted(allowed))})")
    for key in sorted(required):
        if key not in table:
            raise ScenarioError(f"{prefix}.{key}", "is required")
    return dict(table)


def _build(prefix: str, cls, kwargs: dict):
    try:
        return cls(**kwargs)
    except ScenarioError as exc:
        raise exc.within(prefix) from None


def scenario_from_dict(data: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the TOML structure of docs/simulator.md.

    Parameters
    ----------
    data : mapping
        The parsed TOML document.
    default_name : str
        Name to use when ``data`` has none (the file's stem).

    Raises
    ------
    ScenarioError
        On an unknown key, a missing required key, or an impossible value; the message
        names the key.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("", "a scenario must be a TOML table")
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(key, f"unknown key (known: {', '.join(_TOP_KEYS)})")
    for key in _REQUIRED_TABLES:
        if key not in data:
            raise ScenarioError(key, "is required")
    name = _text("name", data.get("name", default_name))
    description = _text("description", data.get("description", ""))

    w = _check_keys("world", data["world"], *_TABLE_KEYS["world"])
    world = _build("world", World, w)
    s = _check_keys("start", data["start"], *_TABLE_KEYS["start"])
    start = _build("start", Start, {"xy": s["xy"], "yaw_deg": s.get("yaw", 0.0)})
    g = _check_keys("goal", data["goal"], *_TABLE_KEYS["goal"])
    goal = _build("goal", Goal, g)
    lim = _check_keys("limits", data["limits"], *_TABLE_KEYS["limits"])
    limits = _build("limits", Limits, {"time_s": lim["time"]})

    raw_features = data.get("features", [])
    if not isinstance(raw_features, list):
        raise ScenarioError("features", "must be an array of tables ([[features]])")
    if len(raw_features) > MAX_FEATURES:
        raise ScenarioError("features", f"at most {MAX_FEATURES} features, got {len(raw_features)}")
    features = []
    for i, raw in enumerate(raw_features):
        prefix = f"features[{i}]"
        if not isinstance(raw, Mapping):
            raise ScenarioError(prefix, "must be a table")
        kind = raw.get("kind")
        if kind not in _FEATURE_KINDS:
            raise ScenarioError(f"{prefix}.kind", f"must be one of {', '.join(_FEATURE_KINDS)}, got {kind!r}")
        fd = _check_keys(prefix, raw, *_FEATURE_KEYS[kind])
        fd.pop("kind")
        if "yaw" in fd:
            fd["yaw_deg"] = fd.pop("yaw")
        features.append(_build(prefix, _FEATURE_KINDS[kind], fd))

    return Scenario(
        name=name,
        description=description,
        world=world,
        start=start,
        goal=goal,
        limits=limits,
        features=tuple(features),
        lidar=data.get("lidar", {}),
        robot=data.get("robot", {}),
    )


def _scenario_dir():
    from importlib import resources

    return resources.files("ptinav.sim") / "scenarios"


def bundled_scenarios() -> list:
    """Names of the scenarios shipped with ptinav (``ptinav/sim/scenarios/*.toml``)."""
    return sorted(p.name[:-5] for p in _scenario_dir().iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: Union[str, os.PathLike]) -> Scenario:
    """Load a bundled scenario by name (``"fig7"``) or any scenario file by path.

    Parameters
    ----------
    name_or_path : str or path-like
        A bundled name (see :func:`bundled_scenarios`) or the path of a ``.toml`` file.

    Raises
    ------
    ScenarioError
        If there is no such scenario, the file is not TOML, or the scenario is invalid.
    """
    text_name = os.fspath(name_or_path)
    is_path = (
        isinstance(name_or_path, os.PathLike)
        or text_name.endswith(".toml")
        or os.sep in text_name
        or (os.altsep is not None and os.altsep in text_name)
    )
    if is_path:
        path = Path(text_name)
        if not path.is_file():
            raise ScenarioError("", f"{text_name}: no such scenario file")
        try:
            text = tomlfile.read_text(path)
        except (FileNotFoundError, tomlfile.TomlFileError) as exc:
            raise ScenarioError("", f"{text_name}: {exc}") from None
        stem, source = path.stem, text_name
    else:
        res = _scenario_dir() / f"{text_name}.toml"
        if not res.is_file():
            raise ScenarioError(
                "", f"unknown scenario {text_name!r}; bundled: {', '.join(bundled_scenarios())}"
            )
        text = res.read_text(encoding="utf-8")
        stem, source = text_name, f"{text_name}.toml"
    try:
        data = tomlfile.loads(text)
    except tomlfile.TomlFileError as exc:
        raise ScenarioError("", f"{source}: {exc}") from None
    return scenario_from_dict(data, default_name=stem)

"""Typed, validated configuration of ``ptinav run`` (docs/configuration.md).

A robot configuration is a TOML file with one table per concern:

- ``[lms]``, ``[gyro]``, ``[robot]``: ports and line rates of the three devices;
- ``[limits]``, ``[watchdog]``, ``[loop]``: the robot's velocity envelope, the silences
  that stop it, the loop's housekeeping (:mod:`ptinav.nav.params`);
- ``[navigation]``, ``[mount]``, ``[scan]``, ``[segmenter]``, ``[mixed_pixel]``, ``[map]``,
  ``[traversability]``, ``[histogram]``, ``[steering]``, ``[pose]``: every algorithm
  parameter, mapped one to one onto :class:`ptinav.core.NavigationParams` and its stage
  groups.

The algorithm and loop tables are generated from the fields of those frozen dataclasses,
so every default lives in one place: the dataclass. Their value checks are the
dataclasses' own. Every table is optional; a missing key keeps its default. An unknown
key, a value of the wrong type or an impossible value is a :class:`ConfigError` whose
message names the file and the dotted key, e.g.
``robot.toml: steering.max_speed_mps: must be finite and > 0``.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import os
import re
import textwrap
from pathlib import Path
from typing import Annotated, Any, ClassVar, Dict, Literal, Mapping, Optional, Tuple, Type, Union

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictStr,
    ValidationError,
    create_model,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ptinav import tomlfile
from ptinav.core import NavigationCycle, NavigationParams
from ptinav.devices.clock import port_problem
from ptinav.nav.navigator import TaskParams
from ptinav.nav.params import LoopParams, RobotLimits, WatchdogParams
from ptinav.protocols.arcos import P3DXParams
from ptinav.protocols.lms200 import BAUD_CODES as LMS_BAUDRATES, MIRROR_HZ as LMS_MIRROR_HZ
from ptinav.protocols.vg700 import BAUDRATE as GYRO_BAUDRATE

__all__ = ["Config", "ConfigError", "config_from_dict", "config_from_toml", "load_config", "SECTIONS"]


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the file and the key.

    Attributes
    ----------
    key : str
        Dotted key, e.g. ``"steering.max_speed_mps"`` (empty for file-level problems).
    reason : str
        What is wrong with it.
    source : str
        The file (or ``"<string>"``), empty if unknown.
    """

    def __init__(self, key: str, reason: str, source: str = "") -> None:
        self.key, self.reason, self.source = key, reason, source
        parts = [p for p in (source, key) if p]
        super().__init__(": ".join(parts + [reason]))


# --- value types ---------------------------------------------------------------------


def _real(value: Any) -> float:
    """A finite real number (an integer is welcome where a float is expected)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PydanticCustomError("ptinav_type", "must be a number, got {value}", {"value": repr(value)})
    v = float(value)
    if not math.isfinite(v):
        raise PydanticCustomError(
            "ptinav_type", "must be a finite number, got {value}", {"value": repr(value)}
        )
    return v


def _int32(value: Any) -> int:
    """An integer that fits the core's 32-bit integers (every integer key is far smaller;
    the key's own bound comes from its dataclass)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise PydanticCustomError("ptinav_type", "must be an integer, got {value}", {"value": repr(value)})
    if not -(2**31) <= value < 2**31:
        raise PydanticCustomError(
            "ptinav_type",
            "must be an integer in −2147483648 … 2147483647, got {value}",
            {"value": repr(value)},
        )
    return value


def _port(value: Any) -> str:
    """A device path or ``socket://HOST:PORT`` (:func:`ptinav.devices.clock.port_problem`)."""
    if not isinstance(value, str):
        raise PydanticCustomError("ptinav_type", "must be a string, got {value}", {"value": repr(value)})
    problem = port_problem(value)
    if problem is not None:
        raise PydanticCustomError("ptinav_type", "{problem}", {"problem": problem})
    return value


Real = Annotated[float, BeforeValidator(_real)]
Int = Annotated[int, BeforeValidator(_int32)]
Port = Annotated[str, BeforeValidator(_port)]
_TYPES = {"int": Int, "float": Real, "bool": StrictBool, "str": StrictStr}


def _attribute_docs(cls: type) -> Dict[str, str]:
    """Field descriptions from the numpydoc "Attributes" section of ``cls``."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    out: Dict[str, str] = {}
    try:
        i = (
            next(
                k
                for k in range(len(lines) - 1)
                if lines[k].strip() == "Attributes" and set(lines[k + 1].strip()) == {"-"}
            )
            + 2
        )
    except StopIteration:
        return out
    names: list = []
    text: list = []

    def flush() -> None:
        for n in names:
            out[n] = " ".join(text).strip()

    while i < len(lines):
        line = lines[i]
        if i + 1 < len(lines) and line.strip() and set(lines[i + 1].strip()) == {"-"}:
            break  # the next section
        if line and not line[0].isspace():
            flush()
            names = [n.strip() for n in line.split(" : ")[0].split(",")]
            text = []
        elif line.strip():
            text.append(line.strip())
        i += 1
    flush()
    return out


_PARAM_MESSAGE = re.compile(r"^\w+\.([\w.]+?)(?:/[\w]+)?: (.*)$", re.S)


def _split_message(message: str) -> Tuple[str, str]:
    """("field or dotted key", "reason") of a ``Class.field: reason`` message."""
    m = _PARAM_MESSAGE.match(message.strip())
    if m:
        return m.group(1), m.group(2)
    return "", message.strip()


# --- sections ------------------------------------------------------------------------


class _Section(BaseModel):
    """A table of the configuration: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: The dataclass the table's values build (and that checks them), if any.
    source_dataclass: ClassVar[Optional[type]] = None

    @model_validator(mode="after")
    def _check_values(self):
        cls = type(self).source_dataclass
        if cls is not None:
            try:
                self.build()
            except ValueError as exc:
                field, reason = _split_message(str(exc))
                known = type(self).model_fields
                raise PydanticCustomError(
                    "ptinav_value", "{reason}", {"field": field if field in known else "", "reason": reason}
                ) from None
        return self

    def build(self):
        """The table as its dataclass."""
        return type(self).source_dataclass(**self.model_dump())


def _section(defaults: Any, name: str) -> Type[_Section]:
    """A table model with one key per scalar field of the dataclass instance
    ``defaults`` (nested dataclasses are tables of their own), its value there as the
    default and its documented meaning."""
    cls = type(defaults)
    docs = _attribute_docs(cls)
    fields: dict = {}
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            continue  # a nested stage group has its own table
        fields[f.name] = (_TYPES[f.type], Field(default=value, description=docs.get(f.name, "")))
    model = create_model(name, __base__=_Section, **fields)
    model.source_dataclass = cls
    model.__doc__ = (inspect.getdoc(cls) or "").split("\n\n")[0]
    return model


def _nested_tables(obj: Any, into: Dict[str, Any]) -> Dict[str, Any]:
    """Every nested dataclass of ``obj``, depth first, by field name (one table per name:
    a group that appears twice, as the histogram's TI parameters would, is one table)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            into.setdefault(f.name, value)
            _nested_tables(value, into)
    return into


class LmsSection(_Section):
    """The SICK LMS 200 (docs/devices.md, "SICK LMS 2xx")."""

    port: Port = Field(
        default="/dev/ttyUSB0",
        description=(
            "Serial device of the RS-422 adapter (a stable udev name such as /dev/ptinav-lms is best)."
        ),
    )
    baud: Literal[tuple(sorted(LMS_BAUDRATES))] = Field(
        default=500000,
        description=(
            "Session line rate [bit/s]. The scanner boots at 9600; the driver starts there "
            "(probing the other rates), then switches the scanner and the port to this rate."
        ),
    )
    reflectivity: Literal["auto", "required", "off"] = Field(
        default="auto",
        description=(
            "Range + reflectivity output (0xC4): 'auto' falls back to ranges only if the model "
            "refuses, 'required' makes that an error, 'off' never asks."
        ),
    )
    output_delay_s: Real = Field(
        default=0.0,
        ge=0.0,
        lt=1.0,
        description=(
            "Time from the end of a sweep to the first byte of its telegram [s]; the driver "
            "dates each scan from its arrival less this, the telegram's line time and half "
            "the sweep (docs/devices.md, 'When a scan was taken'). 0 = output as the sweep "
            "ends; measure it on your scanner."
        ),
    )


class GyroSection(_Section):
    """The rate gyro (docs/devices.md, "Rate gyro")."""

    model: Literal["vg700m"] = Field(
        default="vg700m", description=("Gyro protocol: 'vg700m' (Crossbow VG700M, the only one implemented).")
    )
    port: Port = Field(default="/dev/ttyUSB1", description="Serial device of the gyro.")
    baud: Literal[GYRO_BAUDRATE] = Field(
        default=GYRO_BAUDRATE, description=("Line rate [bit/s]; the VG700M talks at 38400 only.")
    )
    mode: Literal["scaled", "angle"] = Field(
        default="scaled",
        description=("Measurement type: 'scaled' (rates, accelerations) or 'angle' (also roll, pitch)."),
    )
    rate_range_dps: Real = Field(
        default=200.0,
        gt=0.0,
        le=2000.0,
        description=("RR: the unit's rate range [deg/s] (its data sheet; 200 for the VG700MB-200)."),
    )
    accel_range_g: Real = Field(
        default=4.0, gt=0.0, le=100.0, description=("GR: the unit's acceleration range [g].")
    )


class RobotSection(_Section):
    """The Pioneer P3-DX (docs/devices.md, "Pioneer P3-DX")."""

    port: Port = Field(
        default="/dev/ttyS0",
        description=(
            "Serial device of the robot, or socket://HOST:PORT for a TCP server "
            "(simulators and the emulator listen on socket://127.0.0.1:8101)."
        ),
    )
    baud: Literal[9600, 19200, 38400, 57600, 115200] = Field(
        default=115200, description=("Serial line rate [bit/s] (ignored for TCP).")
    )
    ticks_per_m: Real = Field(
        default=P3DXParams().ticks_per_m,
        ge=1000.0,
        le=1e7,
        description=(
            "Encoder ticks per metre of wheel travel (an assumption to calibrate, docs/devices.md)."
        ),
    )
    pulse_period_s: Real = Field(
        default=0.5,
        ge=0.02,
        lt=2.0,
        description=(
            "Keep-alive: PULSE whenever nothing was written for this long [s], 0.02 … < 2 "
            "(ARCOS stops the motors after 2 s of silence)."
        ),
    )


def _table_class_name(table: str) -> str:
    return "".join(part.title() for part in table.split("_")) + "Section"


#: Default instance of every table built from a dataclass. The algorithm tables are the
#: groups of NavigationParams() — so its defaults (e.g. the navigator's
#: ``histogram.equalize_sectors = true``) are the file's — with its own scalars in
#: [navigation]; the loop tables come from ptinav.nav.params.
_DEFAULTS: Dict[str, Any] = {
    "limits": RobotLimits(),
    "watchdog": WatchdogParams(),
    "loop": LoopParams(),
    "task": TaskParams(),
    "navigation": NavigationParams(),
}
_nested_tables(_DEFAULTS["navigation"], _DEFAULTS)

#: Tables in file order, with their models.
SECTIONS: Dict[str, Type[_Section]] = {"lms": LmsSection, "gyro": GyroSection, "robot": RobotSection}
for _name, _defaults in _DEFAULTS.items():
    if _name in SECTIONS:  # pragma: no cover - a new stage group named like a device table
        raise RuntimeError(f"configuration table [{_name}] would be defined twice")
    SECTIONS[_name] = _section(_defaults, _table_class_name(_name))

#: The scan layout the LMS 2xx driver delivers (its 180°/1° variant, docs/conventions.md).
LMS_VALUES = 181
LMS_FIRST_BEARING_RAD = math.radians(-90.0)
LMS_STEP_RAD = math.radians(1.0)
#: One scan per mirror turn in that variant (TL p. 19).
LMS_SCAN_PERIOD_S = 1.0 / LMS_MIRROR_HZ


class _ConfigBase(BaseModel):
    """A whole robot configuration: one attribute per table of :data:`SECTIONS`; every
    table defaults to its documented defaults.

    Examples
    --------
    >>> cfg = load_config("robot.toml")                      # doctest: +SKIP
    >>> cfg.navigation_params().steering.max_speed_mps       # doctest: +SKIP
    0.4
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="after")
    def _consistent(self):
        s = self.scan
        if s.beams != LMS_VALUES:
            _fail("scan.beams", f"must be {LMS_VALUES}: the LMS 2xx driver runs the 180°/1° variant")
        if abs(s.first_bearing_rad - LMS_FIRST_BEARING_RAD) > 1e-9:
            _fail(
                "scan.first_bearing_rad",
                f"must be {LMS_FIRST_BEARING_RAD!r} (−90°): value 0 of "
                "the LMS 2xx 180° variant is the rightmost",
            )
        if abs(s.angular_step_rad - LMS_STEP_RAD) > 1e-9:
            _fail(
                "scan.angular_step_rad",
                f"must be {LMS_STEP_RAD!r} (1°): the LMS 2xx driver runs the 180°/1° variant",
            )
        if abs(s.scan_period_s - LMS_SCAN_PERIOD_S) > 1e-12:
            _fail(
                "scan.scan_period_s",
                f"must be {LMS_SCAN_PERIOD_S!r} (1/75 s): the LMS 2xx mirror "
                "turns at 75 Hz in the 180°/1° variant the driver runs",
            )
        try:
            NavigationCycle(self.navigation_params())  # the core's cross-checks
        except ValueError as exc:
            key, reason = _split_message(str(exc))
            if key and key.split(".")[0] not in SECTIONS:
                key = f"navigation.{key}"
            _fail(key or "navigation", reason)
        return self

    # -- the objects the loop needs ----------------------------------------------------
    def navigation_params(self) -> NavigationParams:
        """Every algorithm parameter as :class:`ptinav.core.NavigationParams`."""
        return self._assemble(NavigationParams, "navigation")

    def _assemble(self, cls: type, table: str):
        """``cls`` from the scalars of ``table`` and, for each nested group, the table of
        that group's name."""
        values = getattr(self, table).model_dump()
        for f in dataclasses.fields(cls):
            if f.name not in values:
                group = type(getattr(_DEFAULTS[table], f.name))
                values[f.name] = self._assemble(group, f.name)
        return cls(**values)

    def robot_limits(self) -> RobotLimits:
        """The ``[limits]`` table as :class:`ptinav.nav.RobotLimits`."""
        return self._assemble(RobotLimits, "limits")

    def watchdog_params(self) -> WatchdogParams:
        """The ``[watchdog]`` table as :class:`ptinav.nav.WatchdogParams`."""
        return self._assemble(WatchdogParams, "watchdog")

    def loop_params(self) -> LoopParams:
        """The ``[loop]`` table as :class:`ptinav.nav.LoopParams`."""
        return self._assemble(LoopParams, "loop")

    def task_params(self) -> TaskParams:
        """The ``[task]`` table as :class:`ptinav.nav.TaskParams`."""
        return self._assemble(TaskParams, "task")

    def replace(self, **tables: Mapping[str, Any]) -> "_ConfigBase":
        """A copy with some keys of some tables changed, validated like a file, e.g.
        ``cfg.replace(lms={"port": "/dev/pts/3"}, steering={"goal_tolerance_m": 0.2})``."""
        data = self.to_dict()
        for name, values in tables.items():
            if name not in SECTIONS:
                raise ConfigError(name, f"unknown table (known: {', '.join(SECTIONS)})")
            data[name] = {**data[name], **dict(values)}
        return config_from_dict(data)

    # -- writing -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Every table and key, as plain values."""
        return {name: getattr(self, name).model_dump() for name in SECTIONS}

    def to_toml(self, comments: bool = True, header: str = "") -> str:
        """The configuration as TOML that :func:`config_from_toml` reads back equal.

        Parameters
        ----------
        comments : bool
            Put each table's and key's description above it as a comment.
        header : str
            Text for comment lines at the top of the file.
        """
        lines = [f"# {line}".rstrip() for line in header.splitlines()]
        for name, model in SECTIONS.items():
            section = getattr(self, name)
            if lines:
                lines.append("")
            if comments and model.__doc__:
                lines.extend(_comment(model.__doc__.strip()))
            lines.append(f"[{name}]")
            for key, info in model.model_fields.items():
                if comments and info.description:
                    lines.extend(_comment(info.description))
                lines.append(f"{key} = {_toml_value(getattr(section, key))}")
        return "\n".join(lines) + "\n"

    def save(self, path: Union[str, os.PathLike], header: str = "") -> Path:
        p = Path(path)
        p.write_text(self.to_toml(header=header), encoding="utf-8")
        return p


Config = create_model(
    "Config",
    __base__=_ConfigBase,
    **{name: (model, Field(default_factory=model)) for name, model in SECTIONS.items()},
)
Config.__doc__ = _ConfigBase.__doc__


def _fail(key: str, reason: str):
    raise PydanticCustomError("ptinav_value", "{reason}", {"key": key, "reason": reason})


_ROLE = re.compile(r":\w+:`~?([^`]+)`")


def _comment(text: str) -> list:
    """Comment lines for a description, without reStructuredText markup."""
    plain = _ROLE.sub(r"\1", text).replace("``", "")
    return ["# " + line for line in textwrap.wrap(" ".join(plain.split()), 86)]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back as the same double
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    raise TypeError(f"cannot write {v!r} as TOML")


# --- reading -------------------------------------------------------------------------


#: Keys of earlier versions that live elsewhere now, and where.
MOVED_KEYS = {
    "loop.gyro_calibration_s": "[task] gyro_calibration_s (docs/navigator.md)",
    "loop.nominal_scan_rate_hz": "[scan] scan_period_s, its inverse (docs/configuration.md)",
}


def _error(exc: ValidationError, source: str) -> ConfigError:
    """The first problem of a pydantic ``ValidationError`` as a :class:`ConfigError`."""
    err = exc.errors()[0]
    loc = [str(p) for p in err["loc"]]
    ctx = err.get("ctx") or {}
    if err["type"] == "ptinav_value":
        key = ctx.get("key") or ".".join(loc + ([ctx["field"]] if ctx.get("field") else []))
        return ConfigError(key, ctx["reason"], source)
    key = ".".join(loc)
    if err["type"] == "extra_forbidden" and key in MOVED_KEYS:
        return ConfigError(key, f"moved: it is now {MOVED_KEYS[key]}", source)
    if err["type"] == "extra_forbidden":
        model: Any = Config
        for part in loc[:-1]:
            model = model.model_fields[part].annotation
        known = ", ".join(model.model_fields)
        what = "table" if model is Config else "key"
        return ConfigError(key, f"unknown {what} (known: {known})", source)
    msg = err["msg"]
    if err["type"] in ("ptinav_type",):
        return ConfigError(key, msg, source)
    if err["type"] == "literal_error":
        return ConfigError(
            key, f"must be {ctx.get('expected', 'one of the allowed values')}, got {err['input']!r}", source
        )
    if err["type"] == "model_type":
        return ConfigError(key, "must be a table", source)
    if err["type"] == "greater_than":
        return ConfigError(key, f"must be > {ctx.get('gt'):g}, got {err['input']!r}", source)
    reason = msg[:1].lower() + msg[1:]
    reason = reason.replace("input should be", "must be")
    return ConfigError(key, f"{reason}, got {err['input']!r}", source)


def config_from_dict(data: Mapping[str, Any], source: str = "") -> Config:
    """Build a :class:`Config` from a parsed TOML document.

    Raises
    ------
    ConfigError
        Naming ``source`` and the dotted key of the first problem.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("", "a configuration must be a TOML table", source)
    try:
        return Config.model_validate(dict(data))
    except ValidationError as exc:
        raise _error(exc, source) from None


def config_from_toml(text: str, source: str = "<string>") -> Config:
    """Parse and validate TOML text (``source`` names it in errors)."""
    try:
        data = tomlfile.loads(text)
    except tomlfile.TomlFileError as exc:
        raise ConfigError("", str(exc), source) from None
    return config_from_dict(data, source)


def load_config(path: Union[str, os.PathLike, None]) -> Config:
    """Load a robot configuration file; ``None`` gives the defaults.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or holds an unknown key or a bad value.
    """
    if path is None:
        return Config()
    p = Path(path)
    source = os.fspath(path)
    try:
        text = tomlfile.read_text(p)
    except FileNotFoundError:
        raise ConfigError("", "no such configuration file", source) from None
    except tomlfile.TomlFileError as exc:
        raise ConfigError("", str(exc), source) from None
    return config_from_toml(text, source)

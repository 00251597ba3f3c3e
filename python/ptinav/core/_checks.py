"""Argument checks shared by the wrappers of :mod:`ptinav.core`.

Each check raises :class:`ValueError` naming the argument, so that a wrong shape, dtype or
value never reaches the compiled core.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

#: Valid range of every coordinate, range and travel given to the core [m]: far beyond
#: any street (1000 km), far below where squares and cross products overflow a double.
MAX_COORDINATE_M = 1e6
#: Valid range of every angle [rad] (angles need not be wrapped; beyond this their sine
#: and cosine lose all precision) and of every angular rate [rad/s].
MAX_ANGLE_RAD = 1e6
MAX_RATE_RADPS = 1e3

_KINDS = {
    "b": "booleans",
    "c": "complex numbers",
    "M": "datetimes",
    "m": "time spans",
    "U": "strings",
    "S": "bytes",
    "V": "raw records",
    "O": "Python objects",
}


def float_array(
    name: str,
    value,
    ndim: int | None = None,
    shape: tuple | None = None,
    finite: bool = False,
    limit: float | None = None,
) -> np.ndarray:
    """``value`` as a C-contiguous float64 array, checked for dtype (integers or floats
    only: booleans, complex numbers, datetimes and strings are refused rather than taken
    as numbers), rank, shape, finiteness and, with ``limit``, |value| ≤ limit for every
    finite element."""
    raw = value if isinstance(value, np.ndarray) else None
    if raw is None:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: cannot be read as an array of numbers ({exc})") from None
    if raw.dtype.kind not in "iuf":
        if raw.dtype.kind == "O" and all(
            isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in raw.flat
        ):
            pass  # numbers that numpy kept as objects (e.g. huge Python ints): converted below
        else:
            raise ValueError(
                f"{name}: expected numbers, got {_KINDS.get(raw.dtype.kind, 'values')} (dtype {raw.dtype})"
            )
    try:
        arr = np.ascontiguousarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{name}: cannot be read as an array of numbers ({exc})") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    if shape is not None:
        for axis, (want, got) in enumerate(zip(shape, arr.shape)):
            if want is not None and want != got:
                raise ValueError(f"{name}: expected size {want} on axis {axis}, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinity")
    if limit is not None and arr.size:
        with np.errstate(invalid="ignore"):
            big = np.abs(arr) > limit
        if np.any(big & np.isfinite(arr)):
            raise ValueError(f"{name}: values beyond ±{limit:g} lie outside the valid range")
    return arr


def pose(name: str, value, pose_type) -> object:
    """``value``, a ``pose_type`` (:class:`ptinav.core.Pose`) with finite coordinates
    within ±MAX_COORDINATE_M and angles within ±MAX_ANGLE_RAD."""
    if not isinstance(value, pose_type):
        raise ValueError(f"{name}: expected a ptinav.core.Pose, got {type(value).__name__}")
    for f, lim in (
        ("x", MAX_COORDINATE_M),
        ("y", MAX_COORDINATE_M),
        ("z", MAX_COORDINATE_M),
        ("roll", MAX_ANGLE_RAD),
        ("pitch", MAX_ANGLE_RAD),
        ("yaw", MAX_ANGLE_RAD),
    ):
        v = getattr(value, f)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f"{name}.{f}: must be a finite number, got {v!r}")
        if abs(v) > lim:
            raise ValueError(f"{name}.{f}: must lie within ±{lim:g}, got {v!r}")
    return value


def angle(name: str, value) -> float:
    """A finite angle [rad] within ±MAX_ANGLE_RAD (booleans are not numbers)."""
    v = number(name, value, unit="radians")
    if abs(v) > MAX_ANGLE_RAD:
        raise ValueError(f"{name}: must lie within ±{MAX_ANGLE_RAD:g} rad, got {value!r}")
    return v


def bool_array(name: str, value, length: int) -> np.ndarray:
    """``value`` as a 1-D bool array of ``length`` elements."""
    arr = np.ascontiguousarray(value)
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "iu":
            raise ValueError(f"{name}: expected booleans, got dtype {arr.dtype}")
        arr = arr.astype(np.bool_)
    if arr.shape != (length,):
        raise ValueError(f"{name}: expected shape ({length},), got {arr.shape}")
    return arr


def positive(name: str, value: float) -> float:
    """``value`` as a finite float greater than zero."""
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def number(name: str, value, minimum: float = -math.inf, strict: bool = False, unit: str = "") -> float:
    """``value`` as a finite float, at least ``minimum`` (above it if ``strict``); ``unit``
    (e.g. "seconds") only words the message. Booleans are not numbers."""
    of = f" of {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: must be a number{of}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < minimum or (strict and v == minimum):
        bound = "" if minimum == -math.inf else f" {'>' if strict else '>='} {minimum:g}"
        raise ValueError(f"{name}: must be a finite number{bound}{of}, got {value!r}")
    return v


def real(name: str, value) -> float:
    """Any real number, NaN and infinities included (booleans are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: must be a number, got {value!r}")
    return float(value)


def integer(name: str, value, lo: int, hi: int) -> int:
    """``value`` as an int in ``lo … hi`` (booleans are not integers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: must be an integer, got {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name}: must be in {lo} … {hi}, got {v}")
    return v


def params_or_default(name: str, value, cls):
    """``value`` if it is a ``cls``, ``cls()`` if it is None, else an error naming both."""
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise ValueError(f"{name}: expected {cls.__name__}, got {type(value).__name__}")
    return value


def native_params(params, native_cls, validate) -> object:
    """A frozen parameter dataclass checked field by field (bool, int or finite number, by
    its annotation) and then by the core's ``validate`` (which names the first bad field),
    and returned as the compiled core's struct ``native_cls``."""
    from dataclasses import fields

    cls = type(params).__name__
    native = native_cls()
    for f in fields(params):
        v = getattr(params, f.name)
        if f.type == "bool":
            if not isinstance(v, bool):
                raise ValueError(f"{cls}.{f.name}: must be true or false")
        elif f.type == "int":
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise ValueError(f"{cls}.{f.name}: must be an integer")
        elif isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f"{cls}.{f.name}: must be a finite number")
        setattr(native, f.name, v)
    try:
        validate(native)
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    return native

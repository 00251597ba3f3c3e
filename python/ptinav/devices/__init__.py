"""Device drivers on pyserial (docs/devices.md): SICK LMS 2xx, Pioneer P3-DX (ARCOS), rate gyro.

Each driver does the I/O of one device: it opens the port, sends requests, retries,
reconnects and stamps what arrives; the bytes themselves (framing, checksum, packets,
unit conversions) are its codec's in :mod:`ptinav.protocols`, which the emulators in
:mod:`ptinav.emulators` share. Faults are the typed errors of :mod:`ptinav.devices.errors`.
Every timestamp is ``time.monotonic()`` at byte arrival.

The decoded data types a driver returns (``Scan``, ``Sip``) and the P3-DX conversion
factors (``P3DXParams``) are defined with their codecs and exported here too.
"""

from ptinav.devices.errors import (
    ConnectionLost,
    DeviceError,
    DeviceRefused,
    DeviceTimeout,
    PortNotFound,
    ProtocolError,
    WrongDevice,
)
from ptinav.devices.gyro import CrossbowVG700, GyroSample, RateGyro
from ptinav.devices.lms200 import LMS200
from ptinav.devices.p3dx import P3DX, EncoderReading, VelocityLimits
from ptinav.protocols.arcos import P3DXParams, Sip
from ptinav.protocols.lms200 import Scan

__all__ = [
    "ConnectionLost",
    "DeviceError",
    "DeviceRefused",
    "DeviceTimeout",
    "PortNotFound",
    "ProtocolError",
    "WrongDevice",
    "CrossbowVG700",
    "GyroSample",
    "RateGyro",
    "LMS200",
    "Scan",
    "P3DX",
    "EncoderReading",
    "P3DXParams",
    "Sip",
    "VelocityLimits",
]

"""The base of the device layer's errors, and the one a codec raises (docs/devices.md).

:class:`ProtocolError` is raised by the codecs of :mod:`ptinav.protocols` for bytes that
contradict their protocol; the drivers let it through. Every other typed error (a port
that does not exist, a timeout, a lost connection …) is a driver's and lives in
:mod:`ptinav.devices.errors`, which also re-exports these two, so that a caller catches
every fault of the device layer as :class:`DeviceError`.
"""

from __future__ import annotations


class DeviceError(Exception):
    """Base class of every device-layer error."""


class ProtocolError(DeviceError):
    """The device sent something its protocol does not allow."""

"""The bytes each device speaks (docs/devices.md, "Layout").

One codec module per device: framing, checksum or CRC, streaming parser, packet builders
and decoders, and the conversions between device units and SI. A codec does no I/O: it
opens no port or socket, starts no thread and reads no clock; every timestamp it carries
was handed to it with the bytes. The drivers in :mod:`ptinav.devices` and the emulators in
:mod:`ptinav.emulators` both import these modules; a codec imports neither of them
(``tests/python/test_layering.py`` checks both directions).

- :mod:`ptinav.protocols.lms200`: SICK LMS 2xx telegrams (SICK telegram listing LMS2xx).
- :mod:`ptinav.protocols.arcos`: ARCOS packets of the Pioneer P3-DX (Pioneer 3
  Operations Manual, ch. 6).
- :mod:`ptinav.protocols.vg700`: Crossbow VG700M packets (VG700M User's Manual, §3).
- :mod:`ptinav.protocols.errors`: the error a codec raises for bytes its protocol forbids.
"""

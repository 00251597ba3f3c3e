"""Throughput of the LMS telegram parser on a valid stream and on an adversarial one
(repeated ``02 80 2C 03``: a header announcing 812 bytes every 4 bytes, each a false start
that must be checked and given up on), against the 50 kB/s of the line at 500 kbaud.

    python scripts/lms_parser_rate.py
"""

from __future__ import annotations

import time

import numpy as np

from ptinav.protocols import lms200 as lms


def rate(stream: bytes) -> tuple:
    parser = lms.TelegramParser()
    t0 = time.perf_counter()
    n = 0
    for i in range(0, len(stream), 4096):
        n += len(parser.feed(stream[i : i + 4096], 0.0))
    n += len(parser.flush())
    return len(stream) / (time.perf_counter() - t0), n, parser.counters


def main() -> None:
    codes = lms.range_codes(np.full(181, 2.0))
    valid = lms.reply(lms.REPLY_RANGE_REFLECTIVITY & ~lms.REPLY_BIT, lms.encode_c4(codes, np.full(181, 60)))
    for name, stream in (
        ("valid 0xC4 telegrams", valid * 500),
        ("repeated 02 80 2C 03", bytes.fromhex("02802c03") * 50_000),
    ):
        bps, n, c = rate(stream)
        print(
            f"{name:<22} {len(stream):>7} bytes: {bps / 1e3:7.0f} kB/s ({bps / 50e3:5.1f} x the "
            f"line at 500 kbaud), {n} telegrams, {c.crc_errors} CRC errors"
        )


if __name__ == "__main__":
    main()

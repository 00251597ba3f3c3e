"""How many corrupted frames each driver accepts, before and after the plausibility
checks (docs/devices.md, "Corruption that passes the checksum").

Each trial takes one clean frame of a plausible stream, flips two bits in it and runs it
through the protocol's checksum and then through the driver's plausibility check, primed
with the clean frame before it. "harmful" counts accepted frames whose content moved by
more than a threshold: a range by > 0.1 m, a gyro rate by > 5 °/s, a wheel by > 1 cm.

    python scripts/blind_spot_fuzz.py --frames 20000 --mode random
    python scripts/blind_spot_fuzz.py --frames 20000 --mode blind

``random``: two uniformly random bits of the frame; ``blind``: two bits from the
checksum's blind spot (LMS: bit k of byte i and bit k+d of byte i+d; ARCOS and the gyro:
the same bit of two bytes at the same position of the sum, flipped either way).
"""

from __future__ import annotations

import argparse
import math
import struct

import numpy as np

from ptinav.protocols import arcos, lms200 as lms, vg700 as vg


def scene(t: float) -> np.ndarray:
    """Ranges of a street-like scan [m]: ground ahead, a wall to the right, two boxes, no
    echo to the left beyond 8 m; the robot creeps forward 5 mm per scan."""
    beta = lms.bearings()
    r = np.full(beta.size, np.nan)
    ahead = np.abs(beta) < math.radians(50)
    r[ahead] = (3.0 - 0.005 * t) / np.cos(beta[ahead]) ** 0.5
    right = beta <= -math.radians(50)
    r[right] = (1.2 - 0.0) / np.abs(np.sin(beta[right]))
    r[(beta > math.radians(10)) & (beta < math.radians(16))] = 1.8 - 0.005 * t
    r[(beta > math.radians(-25)) & (beta < math.radians(-22))] = 2.2 - 0.005 * t
    return np.where(np.isfinite(r) & (r < 8.0), r, np.nan)


def flip_random(frame: bytearray, rng) -> None:
    n = len(frame) * 8
    a, b = rng.choice(n, 2, replace=False)
    for bit in (a, b):
        frame[bit // 8] ^= 1 << (bit % 8)


def lms_trials(n: int, mode: str, rng) -> dict:
    out = {"frames": n, "checksum_accepted": 0, "plausible": 0, "harmful_checksum": 0, "harmful_plausible": 0}
    for trial in range(n):
        t = trial % 200
        prev_r, r = scene(t), scene(t + 1)
        payload = lms.encode_c4(lms.range_codes(r), np.full(r.size, 60))
        frame = bytearray(lms.reply(lms.REPLY_RANGE_REFLECTIVITY & ~lms.REPLY_BIT, payload))
        if mode == "random":
            flip_random(frame, rng)
        else:  # within the CRC's coverage, byte i + d not the last one covered
            d = int(rng.integers(1, 8))
            k = int(rng.integers(0, 8 - d))
            i = int(rng.integers(0, len(frame) - 2 - d - 1))
            frame[i] ^= 1 << k
            frame[i + d] ^= 1 << (k + d)
        parser = lms.TelegramParser()
        tel = [e for e in parser.feed(bytes(frame)) + parser.flush() if isinstance(e, lms.Telegram)]
        if not tel or tel[0].command != lms.REPLY_RANGE_REFLECTIVITY:
            continue
        try:
            scan = lms.scan_from_raw(lms.decode_c4(tel[0].data, tel[0].status), 0.0)
        except lms.ProtocolError:
            continue
        out["checksum_accepted"] += 1
        got = scan.ranges_m
        harmful = bool(
            np.any(
                (np.isfinite(got) != np.isfinite(r))
                | (np.isfinite(got) & np.isfinite(r) & (np.abs(got - np.nan_to_num(r)) > 0.1))
            )
        )
        out["harmful_checksum"] += harmful
        check = lms.ScanPlausibility()
        check.check(prev_r, lms.STATUS_OK)
        if check.check(got, scan.status) is None:
            out["plausible"] += 1
            out["harmful_plausible"] += harmful
    return out


def gyro_trials(n: int, mode: str, rng) -> dict:
    rr = 200.0
    out = {"frames": n, "checksum_accepted": 0, "plausible": 0, "harmful_checksum": 0, "harmful_plausible": 0}
    for trial in range(n):
        t = 0.01 * trial
        w = 150.0 * np.array([0.2 * math.sin(t), 0.2 * math.cos(t), math.sin(t / 3.0)])
        w_prev = 150.0 * np.array(
            [0.2 * math.sin(t - 0.01), 0.2 * math.cos(t - 0.01), math.sin((t - 0.01) / 3.0)]
        )
        counts = vg.rate_counts(w, rr)
        frame = bytearray(
            vg.build_packet(
                vg.VgPacket("scaled", tuple(int(c) for c in counts), (0, 0, 4096), 2000, trial & 0xFFFF)
            )
        )
        if mode == "random":
            flip_random(frame, rng)
        else:  # the same bit of two body bytes, opposite directions (or bit 7 either way)
            i, j = rng.choice(np.arange(1, len(frame) - 1), 2, replace=False)
            k = int(rng.integers(0, 8))
            frame[i] ^= 1 << k
            frame[j] ^= 1 << k
        if frame[0] != vg.HEADER or vg.checksum(frame[1:-1]) != frame[-1]:
            continue
        out["checksum_accepted"] += 1
        got = vg.rate_dps(vg.parse_packet(bytes(frame), "scaled").rates, rr)
        harmful = bool(np.any(np.abs(got - vg.rate_dps(counts, rr)) > 5.0))
        out["harmful_checksum"] += harmful
        check = vg.RatePlausibility(rr)
        check.check(vg.rate_dps(vg.rate_counts(w_prev, rr), rr))
        if check.check(got) is None:
            out["plausible"] += 1
            out["harmful_plausible"] += harmful
    return out


def encoder_trials(n: int, mode: str, rng) -> dict:
    params = arcos.P3DXParams()
    k = params.ticks_per_m
    out = {"frames": n, "checksum_accepted": 0, "plausible": 0, "harmful_checksum": 0, "harmful_plausible": 0}
    for trial in range(n):
        base = int(rng.integers(-(2**30), 2**30))
        step = int(0.05 * k)
        payload = bytearray(arcos.build_encoder_packet(base + step, base + step))
        frame = bytearray(
            arcos.HEADER
            + bytes((len(payload) + 2,))
            + payload
            + struct.pack(">H", arcos.checksum(bytes(payload)))
        )
        if mode == "random":
            flip_random(frame, rng)
        else:  # the same bit of two payload bytes at the same position of the sum's words
            pos = int(rng.integers(0, 2))
            words = [w for w in range(0, len(payload) - 1, 2)]
            a, b = rng.choice(words, 2, replace=False)
            bit = int(rng.integers(0, 8))
            frame[3 + a + pos] ^= 1 << bit
            frame[3 + b + pos] ^= 1 << bit
        parser = arcos.ArcosParser()
        pkts = parser.feed(bytes(frame)) + parser.flush()
        if not pkts or pkts[0].payload[0] != arcos.ENCODER_PACKET:
            continue
        try:
            left, right = arcos.parse_encoder_packet(pkts[0].payload)
        except arcos.ProtocolError:
            continue
        out["checksum_accepted"] += 1
        dl, dr = arcos.encoder_increment(base, left) / k, arcos.encoder_increment(base, right) / k
        harmful = max(abs(dl - 0.05), abs(dr - 0.05)) > 0.01
        out["harmful_checksum"] += harmful
        check = arcos.EncoderPlausibility(params)
        check.check(base, base, 0.0)
        if check.check(left, right, 0.1) is not None:
            out["plausible"] += 1
            out["harmful_plausible"] += harmful
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--mode", choices=("random", "blind"), default="random")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    print(f"two-bit errors ({a.mode}), {a.frames} frames per protocol, seed {a.seed}")
    print("protocol  frames  passed checksum (harmful)  passed plausibility too (harmful)")
    for name, fn in (("LMS 0xC4", lms_trials), ("VG700M", gyro_trials), ("ENCODERpac", encoder_trials)):
        o = fn(a.frames, a.mode, rng)
        print(
            f"{name:<10}{o['frames']:>7}  {o['checksum_accepted']:>8} ({o['harmful_checksum']:>5})"
            f"            {o['plausible']:>8} ({o['harmful_plausible']:>5})"
        )


if __name__ == "__main__":
    main()

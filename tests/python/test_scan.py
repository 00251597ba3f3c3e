"""Python face of scan preprocessing (Eqs. 1–10, paper §4.1): the public contract
(docs/conventions.md), argument errors, and properties of arbitrary scans."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from ptinav.core import (
    LABEL_INVALID,
    LABEL_ISOLATED,
    MixedPixelParams,
    MixedPixelStats,
    MountParams,
    SegmenterParams,
    filter_mixed_pixels,
    preprocess_scan,
    scan_to_points,
    segment_scan,
)

STEP = math.radians(1.0)
AXLE_HEIGHT = 0.0975  # P3-DX: the floor lies this far below the body origin [m]


def floor_ranges() -> np.ndarray:
    """The 151 central returns of the tilted LRF on a flat floor: the floor meets the scan
    plane in the line x_r = d, so l(β) = d / cos β with d = receiver height / sin α."""
    mt = MountParams()
    z0 = mt.bracket_z_m + math.cos(mt.tilt_rad) * mt.receiver_z_m + AXLE_HEIGHT
    beta = np.radians(np.arange(-75, 76))
    return z0 / math.sin(mt.tilt_rad) / np.cos(beta), beta


def mixed_pixel_scan():
    """Front surface (0–9, a line at 2 m), a mixed pixel (10), background (11–20, 3 m)."""
    beta = np.radians(np.arange(21) - 10)
    r = np.where(np.arange(21) < 11, 2.0, 3.0) / np.cos(beta)
    r[10] += 0.5
    refl = np.where(np.arange(21) < 10, 100.0, 120.0)
    return r, refl


# --- contract (docs/conventions.md) ------------------------------------------------


def test_floor_ranges_lie_on_the_floor():
    r, beta = floor_ranges()
    assert scan_to_points(r, beta)[:, 2] == pytest.approx(-AXLE_HEIGHT, abs=1e-12)


def test_flat_floor_is_one_segment_and_fully_kept():
    r, _ = floor_ranges()
    rng = np.random.default_rng(3)
    noisy = r + rng.normal(0.0, 0.005, r.shape)  # half of σ_r: no false break expected
    labels = segment_scan(noisy, np.ones(151, bool), STEP)
    assert labels.dtype == np.int32 and labels.shape == (151,)
    assert np.all(labels == 0)
    keep = filter_mixed_pixels(noisy, np.full(151, 128.0), np.ones(151, bool), STEP)
    assert keep.dtype == np.bool_ and keep.shape == (151,) and keep.all()


def test_range_step_splits_the_scan():
    r, _ = floor_ranges()
    r[75:] += 0.15 / np.cos(np.radians(np.arange(76)))  # floor 2.6 cm lower from beam 75 on
    labels = segment_scan(r, np.ones(151, bool), STEP)
    assert np.array_equal(labels, np.where(np.arange(151) < 75, 0, 1))


def test_mixed_pixel_brighter_than_both_surfaces_is_removed():
    r, refl = mixed_pixel_scan()
    refl[10] = 200.0  # 100 above the front, 80 above the background; threshold 60
    out = preprocess_scan(r, refl, np.ones(21, bool), STEP)
    expected = np.array([0] * 10 + [LABEL_ISOLATED] * 2 + [1] * 9, dtype=np.int32)
    assert np.array_equal(out.labels, expected)
    assert np.array_equal(out.keep, np.arange(21) != 10)
    assert out.segments == 2
    assert out.stats == MixedPixelStats(isolated=2, removed=1, invalid=0)
    assert np.array_equal(filter_mixed_pixels(r, refl, np.ones(21, bool), STEP), out.keep)


def test_mixed_pixel_like_one_surface_is_kept_unless_the_threshold_is_lower():
    r, refl = mixed_pixel_scan()
    refl[10] = 150.0  # 50 above the front: the same surface at threshold 60
    assert filter_mixed_pixels(r, refl, np.ones(21, bool), STEP).all()
    strict = MixedPixelParams(reflectivity_threshold=25.0)
    assert not filter_mixed_pixels(r, refl, np.ones(21, bool), STEP, strict)[10]


def test_invalid_and_non_finite_returns_are_labelled_invalid_and_dropped():
    r, refl = mixed_pixel_scan()
    valid = np.ones(21, bool)
    valid[2] = False
    r[5], r[6], r[15] = np.nan, -np.inf, 0.0
    out = preprocess_scan(r, refl, valid, STEP)
    for i in (2, 5, 6, 15):
        assert out.labels[i] == LABEL_INVALID and not out.keep[i]
    assert out.labels[0] == out.labels[1] == LABEL_ISOLATED  # two returns before the gap
    assert out.stats.invalid == 4


def test_valid_accepts_integer_flags():
    r, _ = floor_ranges()
    flags = np.ones(151, dtype=np.uint8)
    flags[0] = 0
    assert segment_scan(r, flags, STEP)[0] == LABEL_INVALID


def test_wider_gate_and_longer_segments_change_the_labels():
    r = np.array([2.0, 1.0, 2.09])  # at δ = 60°: ζ = 0.09² / 18.25e-4 = 4.44 (see docs)
    assert np.array_equal(segment_scan(r, [1, 1, 1], math.radians(60)), [-1, -1, -1])
    assert np.array_equal(segment_scan(r, [1, 1, 1], math.radians(60), SegmenterParams(gate=4.5)), [0, 0, 0])
    r, _ = floor_ranges()
    assert np.all(
        segment_scan(r[:4], np.ones(4, bool), STEP, SegmenterParams(min_segment_points=5)) == LABEL_ISOLATED
    )


def test_defaults_are_the_spec_values():
    p = SegmenterParams()
    assert (p.range_sigma_m, p.process_sigma_m, p.gate, p.min_segment_points) == (0.010, 0.005, 3.84, 3)
    m = MixedPixelParams()
    assert (m.reflectivity_threshold, m.use_segment_mean, m.mixed_run_max_points) == (60.0, True, 0)


def test_empty_scan():
    assert segment_scan([], np.zeros(0, bool), STEP).shape == (0,)
    assert filter_mixed_pixels([], [], np.zeros(0, bool), STEP).shape == (0,)


# --- argument errors ------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: segment_scan(np.ones((3, 2)), np.ones(3, bool), STEP), "ranges"),
        (lambda: segment_scan(["a", "b"], [1, 1], STEP), "ranges"),
        (lambda: segment_scan(np.ones(3), np.ones(4, bool), STEP), "valid"),
        (lambda: segment_scan(np.ones(3), np.ones(3), STEP), "valid"),
        (lambda: segment_scan(np.ones(3), None, STEP), "valid"),
        (lambda: segment_scan(np.ones(3), np.ones(3, bool), 0.0), "angular_step"),
        (lambda: segment_scan(np.ones(3), np.ones(3, bool), math.pi / 2), "angular_step"),
        (lambda: segment_scan(np.ones(3), np.ones(3, bool), float("nan")), "angular_step"),
        (lambda: segment_scan(np.ones(3), np.ones(3, bool), "1deg"), "angular_step"),
        (lambda: segment_scan(np.ones(3), np.ones(3, bool), STEP, MixedPixelParams()), "params"),
        (lambda: filter_mixed_pixels(np.ones(3), np.ones(2), np.ones(3, bool), STEP), "reflectivity"),
        (lambda: filter_mixed_pixels(np.ones(3), [1, np.nan, 1], np.ones(3, bool), STEP), "reflectivity"),
        (
            lambda: filter_mixed_pixels(np.ones(3), np.ones(3), np.ones(3, bool), STEP, SegmenterParams()),
            "params",
        ),
        (
            lambda: filter_mixed_pixels(
                np.ones(3), np.ones(3), np.ones(3, bool), STEP, segmenter=MixedPixelParams()
            ),
            "segmenter",
        ),
        (
            lambda: preprocess_scan(np.ones(3), np.ones(3), np.ones(3, bool), STEP, mixed_pixel=3),
            "mixed_pixel",
        ),
        (lambda: SegmenterParams(range_sigma_m=0.0), "range_sigma_m"),
        (lambda: SegmenterParams(process_sigma_m=-1e-3), "process_sigma_m"),
        (lambda: SegmenterParams(gate=float("inf")), "gate"),
        (lambda: SegmenterParams(min_segment_points=2), "min_segment_points"),
        (lambda: SegmenterParams(min_segment_points=3.5), "min_segment_points"),
        (lambda: SegmenterParams(min_segment_points=True), "min_segment_points"),
        (lambda: MixedPixelParams(reflectivity_threshold=-1.0), "reflectivity_threshold"),
        (lambda: MixedPixelParams(reflectivity_threshold="high"), "reflectivity_threshold"),
        (lambda: MixedPixelParams(use_segment_mean=1), "use_segment_mean"),
        (lambda: MixedPixelParams(mixed_run_max_points=-1), "mixed_run_max_points"),
        (lambda: MixedPixelParams(mixed_run_max_points=2.5), "mixed_run_max_points"),
        (lambda: MixedPixelParams(mixed_run_max_points=True), "mixed_run_max_points"),
        (lambda: MixedPixelParams(mixed_run_max_points=181), "mixed_run_max_points"),
    ],
)
def test_bad_arguments_are_value_errors_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


# --- properties of arbitrary scans -----------------------------------------------------


def nearest_segment(labels, i, step):
    """Walk from i over isolated returns; the segment index reached, or None at a gap or
    the border (docs/scan-preprocessing.md, "Mixed-pixel and noise removal")."""
    j = i + step
    while 0 <= j < len(labels) and labels[j] == LABEL_ISOLATED:
        j += step
    if 0 <= j < len(labels) and labels[j] >= 0:
        return labels[j]
    return None


def segment_mean(labels, refl, s):
    members = refl[labels == s].tolist()
    return sum(members) / len(members)  # summed in scan order, as the core does


def expected_keep(labels, refl, threshold):
    keep = labels != LABEL_INVALID
    for i in np.flatnonzero(labels == LABEL_ISOLATED):
        sides = [s for s in (nearest_segment(labels, i, -1), nearest_segment(labels, i, +1)) if s is not None]
        if sides and all(abs(refl[i] - segment_mean(labels, refl, s)) > threshold for s in sides):
            keep[i] = False
    return keep


near_line = st.sampled_from([2.0, 2.0001, 2.0002, 2.0003])  # a near-line at small steps
range_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=0.5, max_value=3.0),
    near_line,
    near_line,
    near_line,
)
reflectivity_values = st.one_of(
    st.floats(min_value=0.0, max_value=255.0), st.sampled_from([100.0, 120.0, 200.0])
)


@st.composite
def scans(draw):
    n = draw(st.integers(min_value=0, max_value=60))
    ranges = draw(hnp.arrays(np.float64, n, elements=range_values))
    valid = draw(hnp.arrays(np.bool_, n, elements=st.sampled_from([True, True, True, False])))
    refl = draw(hnp.arrays(np.float64, n, elements=reflectivity_values))
    step = draw(
        st.one_of(
            st.sampled_from([math.radians(0.5), math.radians(1.0)]), st.floats(min_value=1e-3, max_value=1.5)
        )
    )
    return ranges, valid, refl, step


@settings(max_examples=200, deadline=None)
@given(scans(), st.floats(min_value=0.0, max_value=255.0))
def test_any_scan_gets_consistent_labels_and_keep_mask(scan, threshold):
    ranges, valid, refl, step = scan
    n = len(ranges)
    out = preprocess_scan(
        ranges, refl, valid, step, mixed_pixel=MixedPixelParams(reflectivity_threshold=threshold)
    )
    labels, keep = out.labels, out.keep
    assert labels.dtype == np.int32 and labels.shape == (n,)
    assert keep.dtype == np.bool_ and keep.shape == (n,)

    with np.errstate(invalid="ignore"):
        invalid = ~valid | ~np.isfinite(ranges) | ~(ranges > 0)
    assert np.array_equal(labels == LABEL_INVALID, invalid)
    assert np.all(labels >= LABEL_INVALID)

    # Segments: indices 0 … k−1 in scan order, each one contiguous run of ≥ 3 returns.
    seg_positions = np.flatnonzero(labels >= 0)
    in_order = labels[seg_positions]
    assert np.all(np.diff(in_order) >= 0)
    assert out.segments == (int(in_order.max()) + 1 if in_order.size else 0)
    for s in range(out.segments):
        where = np.flatnonzero(labels == s)
        assert where.size >= 3
        assert where[-1] - where[0] + 1 == where.size

    # keep ⇒ valid; segment returns are always kept; the counts add up.
    assert not np.any(keep & invalid)
    assert np.all(keep[labels >= 0])
    assert out.stats.invalid == int(invalid.sum())
    assert out.stats.isolated == int((labels == LABEL_ISOLATED).sum())
    assert out.stats.removed == int(((labels == LABEL_ISOLATED) & ~keep).sum())
    assert np.array_equal(keep, expected_keep(labels, refl, threshold))

    # The three entry points agree.
    assert np.array_equal(segment_scan(ranges, valid, step), labels)
    assert np.array_equal(
        filter_mixed_pixels(ranges, refl, valid, step, MixedPixelParams(reflectivity_threshold=threshold)),
        keep,
    )

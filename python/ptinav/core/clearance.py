"""Stage 6b: the corridor check (docs/clearance.md).

For each sector's direction the navigator walks the straight corridor the robot would
drive and measures how far it is free: free of ground nobody has seen, of patches the
robot could not stand on at that heading (roll or pitch beyond the grade limit, Eq. 15),
and of steps under its wheels. A sector whose corridor is too short is blocked, and the
speed along the robot's yaw is held to what stops it within the free distance. It runs
inside :class:`ptinav.core.NavigationCycle`; its per-sector result is in the cycle's
diagnostics (``CycleDiagnostics.clearance``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ptinav import _core
from ptinav.core._checks import native_params


@dataclass(frozen=True)
class ClearanceParams:
    """Parameters of the corridor check (defaults: a P3-DX on 80 mm cells).

    Attributes
    ----------
    enabled : bool
        The corridor check, and the PTI window bounded at the goal (False: the paper's
        method alone). Off by default until the world benchmark shows it at least as
        successful: with it no generated world has yet ended unsafe, but fewer reach
        the goal (docs/clearance.md).
    lookahead_m : float
        L_c: how far each corridor is examined [m] (1.5).
    min_free_m : float
        A sector whose corridor is free for less than this (or less than the distance to
        the goal, when that is shorter) is blocked [m] (0.5).
    safety_margin_m : float
        d_s of VFH+: lateral margin on the path of the robot's centre; the TI patch
        (2L+1 cells square) already envelopes the body [m] (0.08).
    body_half_width_m : float
        r: half the body's width; steps are looked for under the whole body plus d_s [m]
        (0.19, the P3-DX's 0.381 m).
    body_front_m : float
        How far the body reaches ahead of the RGC [m] (0.19, the P3-DX's). Every cell
        under the body (its width plus d_s) must have been seen before the front (plus
        d_s) gets there: unseen is not free.
    pivot_radius_m : float
        How far the body reaches from the RGC when it turns in place [m] (0.33, the
        P3-DX's rear corners); a turn in place needs that circle plus d_s smooth, and
        seen with ``require_seen_under_body``.
    check_pivot : bool
        Check that circle at all (False: on 90 generated worlds it cost more goals than it
        saved, docs/clearance.md).
    require_seen_under_body : bool
        The fourth test: every cell under the body must have been seen before the body
        gets there (False: the tilted scanner never sees the ground within about 3.2 m
        of any pose it has held, so with it the robot can only drive on along ground it
        saw from farther back, and stops before curbs it must follow; docs/clearance.md).
    seen_half_width_m : float
        Half-width of the band that must be seen ahead of the body with
        ``require_seen_under_body`` [m] (0.27: the body plus d_s).
    max_slope_deg : float
        Steepest roll or pitch (at the corridor's heading) of a patch on the path [deg]
        (14, the P3-DX's grade limit; the conventional TI mode uses the yaw-free slope).
    max_roughness_mm2 : float
        Roughest small patch under the body: σ/N of Eq. 16, the residual its plane leaves
        whatever its slope [mm²] (150: a step of about 5 cm; on 5 × 5 patches the crest
        of an 18° ramp reads 92, and the map's flat floors up to about 100 where cells
        alternate by ±1 cm, docs/clearance.md).
    roughness_patch_half_size : int
        The roughness test's own patch, (2l+1)² cells [cells] (2: 5 × 5, 0.4 m). A
        crest's residual grows with the patch, a step's does not, so the small patch tells
        them apart; at most the TI patch's L.
    start_clear_length_m, start_clear_half_width_m : float
        The start's blind zone: the tilted scanner can never see the ground between the
        start pose and its scan line, so this rectangle ahead of the start pose (and
        ``start_clear_half_width_m`` behind it) counts as clear while unseen; starting
        the robot with clear ground there is its precondition [m] (3.5: the first scans
        reach the map about 3.2 m ahead of the start pose; 0.4; with ``check_pivot``
        it should exceed the turn-in-place circle, 0.41 m).
    """

    enabled: bool = False
    lookahead_m: float = 1.5
    min_free_m: float = 0.5
    safety_margin_m: float = 0.08
    body_half_width_m: float = 0.19
    body_front_m: float = 0.19
    pivot_radius_m: float = 0.33
    check_pivot: bool = False
    require_seen_under_body: bool = False
    seen_half_width_m: float = 0.27
    max_slope_deg: float = 14.0
    max_roughness_mm2: float = 150.0
    roughness_patch_half_size: int = 2
    start_clear_length_m: float = 3.5
    start_clear_half_width_m: float = 0.4

    def __post_init__(self) -> None:
        self._native()

    def _native(self) -> _core._ClearanceParams:
        return native_params(self, _core._ClearanceParams, _core.validate_clearance_params)

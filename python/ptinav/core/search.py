"""Stage 8: progress, search and give-up (docs/search.md).

While the robot gains on the goal it steers at it. Once it stalls (a curb with no
opening in view), it follows the obstacle in one direction along a search leg, goes back
to the goal as soon as an opening toward it appears, resumes the leg after a false
opening, turns back for a second leg the other way when a leg ends, and gives up only
when both legs have ended. It runs inside :class:`ptinav.core.NavigationCycle`; the
command says ``gave_up`` when the search is exhausted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ptinav import _core
from ptinav.core._checks import native_params


@dataclass(frozen=True)
class SearchParams:
    """Parameters of the search (docs/search.md).

    Attributes
    ----------
    enabled : bool
        False: the navigator always steers at the goal and never gives up itself (the
        simulator's give-up rules of ``LoopParams`` then apply) (False).
    progress_m : float
        Improvement of the best distance to the goal, or of the distance along a search
        leg, that counts as progress [m] (0.5).
    stall_s : float
        No progress this long starts the search (or resumes its leg), or ends a leg [s]
        (20).
    leg_m : float
        How far a search leg runs beyond where the search began [m] (10).
    open_sector_rad : float
        Three free sectors together within this of the goal's bearing end a leg for now:
        the robot heads for the opening [rad] (30°).
    target_distance_m : float
        How far ahead along the leg the steering's target is put [m] (5).
    """

    enabled: bool = False
    progress_m: float = 0.5
    stall_s: float = 20.0
    leg_m: float = 10.0
    open_sector_rad: float = math.radians(30.0)
    target_distance_m: float = 5.0

    def __post_init__(self) -> None:
        self._native()

    def _native(self) -> _core._SearchParams:
        return native_params(self, _core._SearchParams, _core.validate_search_params)

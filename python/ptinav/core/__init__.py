"""The public Python face of ptinav's C++ navigation core
(docs/conventions.md, "The public Python API of the core").

Every function takes and returns NumPy arrays, lengths in metres and angles in radians.
The compiled module ``ptinav._core`` is private: its types never leave this package.
"""

from ptinav import _core
from ptinav.core.clearance import ClearanceParams
from ptinav.core.navigation_cycle import (
    CycleDiagnostics,
    NavigationCycle,
    NavigationParams,
    ScanLayout,
)
from ptinav.core.polar_histogram import PolarHistogram, PolarHistogramParams, polar_histogram
from ptinav.core.pose_estimator import PoseEstimator, PoseEstimatorParams
from ptinav.core.route import RouteParams
from ptinav.core.scan import (
    LABEL_INVALID,
    LABEL_ISOLATED,
    MixedPixelParams,
    MixedPixelStats,
    ScanPreprocessing,
    SegmenterParams,
    filter_mixed_pixels,
    preprocess_scan,
    segment_scan,
)
from ptinav.core.search import SearchParams
from ptinav.core.sensor_model import MountParams, Pose, height_partials, scan_to_points
from ptinav.core.steering import Steering, SteeringCommand, SteeringParams, find_valleys
from ptinav.core.terrain_map import (
    RegistrationStats,
    SeenCells,
    TerrainMap,
    TerrainMapParams,
    motion_continuity_bound,
)
from ptinav.core.traversability import (
    TraversabilityParams,
    fit_plane,
    roll_pitch_on_plane,
    slope_deg,
    traversability,
)


def _core_info() -> dict:
    """Version of the compiled core and of the Eigen it was built with."""
    return {"version": _core.__version__, "eigen": _core.eigen_version}


__all__ = [
    "CycleDiagnostics",
    "NavigationCycle",
    "NavigationParams",
    "ScanLayout",
    "MountParams",
    "Pose",
    "height_partials",
    "scan_to_points",
    "TraversabilityParams",
    "fit_plane",
    "roll_pitch_on_plane",
    "slope_deg",
    "traversability",
    "PolarHistogram",
    "PolarHistogramParams",
    "polar_histogram",
    "ClearanceParams",
    "RouteParams",
    "SearchParams",
    "Steering",
    "SteeringCommand",
    "SteeringParams",
    "find_valleys",
    "RegistrationStats",
    "SeenCells",
    "TerrainMap",
    "TerrainMapParams",
    "motion_continuity_bound",
    "PoseEstimator",
    "PoseEstimatorParams",
    "LABEL_INVALID",
    "LABEL_ISOLATED",
    "MixedPixelParams",
    "MixedPixelStats",
    "ScanPreprocessing",
    "SegmenterParams",
    "filter_mixed_pixels",
    "preprocess_scan",
    "segment_scan",
]

"""Peak memory of rasterizing the largest world a scenario may ask for
(ptinav.sim.scenario.MAX_NODES nodes), flat or covered by a box and bumps.

    python scripts/world_memory.py           # flat ground
    python scripts/world_memory.py features  # a 90 m box and 90 m of bumps on it
"""

from __future__ import annotations

import math
import resource
import sys
import time

from ptinav.sim.scenario import MAX_NODES, scenario_from_dict
from ptinav.sim.terrain import Terrain, rasterize


def main() -> None:
    res = 0.02
    side = (math.isqrt(MAX_NODES) - 1) * res  # a square world of at most MAX_NODES nodes
    features = []
    if "features" in sys.argv[1:]:
        c, s = side / 2, 0.9 * side
        features = [
            {"kind": "box", "center": [c, c], "size": [s, s], "height": 0.1},
            {"kind": "bumps", "center": [c, c], "size": [s, s], "amplitude": 0.1, "wavelength": 1.0},
        ]
    scn = scenario_from_dict(
        {
            "world": {"size": [side, side], "resolution": res, "seed": 1},
            "start": {"xy": [1.0, 1.0]},
            "goal": {"xy": [5.0, 5.0]},
            "limits": {"time": 10.0},
            "features": features,
        }
    )
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.monotonic()
    heights, refl = rasterize(scn)
    Terrain(heights, refl, res)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(
        f"{heights.size} nodes, {len(features)} features: peak RSS {peak / 1024:.0f} MB "
        f"({(peak - before) / 1024:.0f} MB for the raster, {(peak - before) * 1024 / heights.size:.0f} "
        f"bytes a node), {time.monotonic() - t0:.1f} s"
    )


if __name__ == "__main__":
    main()

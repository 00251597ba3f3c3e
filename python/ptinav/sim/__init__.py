"""The urban-terrain simulator: scenarios, terrain, the LMS 200 beam model and the P3-DX
on 2.5-D terrain (paper §7.1; docs/simulator.md).

Typical use::

    from ptinav.sim import load_scenario, Terrain, Lms200Model, P3dxModel

    scn = load_scenario("fig7")
    world = Terrain.from_scenario(scn)
    robot = P3dxModel.from_scenario(world, scn, seed=1)
    lidar = Lms200Model(world, params=scn.lidar_params(), seed=2)
    scan = lidar.scan(robot.true_pose, robot.t)
    out = robot.step(0.3, 0.0, lidar.params.scan_period_s)   # gyro and encoder samples
"""

from ptinav.sim.lidar import LMS_MAX_RANGE_M, LMS_NO_ECHO_MM, Lms200Model, Lms200Params, LmsScan, lms_bearings
from ptinav.sim.robot import EncoderSamples, GyroSamples, P3dxModel, P3dxParams, StepResult
from ptinav.sim.scenario import (
    Box,
    Bumps,
    Goal,
    Limits,
    Ramp,
    Scenario,
    ScenarioError,
    Start,
    World,
    bundled_scenarios,
    load_scenario,
    scenario_from_dict,
)
from ptinav.sim.terrain import Terrain, generate_urban_scenario, rasterize

__all__ = [
    "Box",
    "Bumps",
    "EncoderSamples",
    "Goal",
    "GyroSamples",
    "LMS_MAX_RANGE_M",
    "LMS_NO_ECHO_MM",
    "Limits",
    "Lms200Model",
    "Lms200Params",
    "LmsScan",
    "P3dxModel",
    "P3dxParams",
    "Ramp",
    "Scenario",
    "ScenarioError",
    "Start",
    "StepResult",
    "Terrain",
    "World",
    "bundled_scenarios",
    "generate_urban_scenario",
    "lms_bearings",
    "load_scenario",
    "rasterize",
    "scenario_from_dict",
]

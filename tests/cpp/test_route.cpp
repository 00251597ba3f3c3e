// Stage 8 — the route (docs/route.md): the planner on terrain maps written cell by cell.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <stdexcept>

#include "ptinav/clearance.hpp"
#include "ptinav/frames.hpp"
#include "ptinav/route.hpp"
#include "ptinav/terrain_map.hpp"
#include "ptinav/traversability.hpp"

using namespace ptinav;

namespace {

constexpr double kCell = 0.08;

RouteParams on() {
  RouteParams p;
  p.enabled = true;
  return p;
}

int small_min(const ClearanceParams& c) {
  TraversabilityParams t;
  t.patch_half_size = c.roughness_patch_half_size;
  return min_seen_cells(t);
}

RoutePlanner planner(const RouteParams& p = on()) {
  const ClearanceParams c;
  return RoutePlanner(p, c, kCell, small_min(c));
}

Pose at(double x, double y, double yaw = 0.0) {
  Pose p;
  p.x = x;
  p.y = y;
  p.yaw = yaw;
  return p;
}

// Writes every cell of [x0, x1) × [y0, y1) with the height z(x, y) of its centre.
void fill(TerrainMap& map, double x0, double x1, double y0, double y1,
          const std::function<double(double, double)>& z) {
  for (double y = y0 + 0.5 * kCell; y < y1; y += kCell)
    for (double x = x0 + 0.5 * kCell; x < x1; x += kCell) map.register_point(x, y, z(x, y), 10.0);
}

TerrainMapParams map_params() {
  TerrainMapParams p;
  p.cell_size_m = kCell;
  return p;
}

// A street (z = 0) for x < 3, a sidewalk 12 cm up beyond; walls of 1 m around
// [-1, 8] × [-4, 4]. With `gap`, a curb ramp (7°, 1 m long) cut into the curb at
// y ∈ [gap_y, gap_y + 1.2).
void street(TerrainMap& map, bool gap, double gap_y = 2.0) {
  fill(map, -1.0, 8.0, -4.0, 4.0, [&](double x, double y) {
    if (x < -0.6 || x > 7.6 || y < -3.6 || y > 3.6) return 1.0;  // the walls
    if (x < 3.0) return 0.0;
    if (gap && y >= gap_y && y < gap_y + 1.2 && x < 4.0) return 0.12 * (x - 3.0);
    return 0.12;
  });
}

}  // namespace

TEST(Route, ValidateNamesTheField) {
  RouteParams p = on();
  p.cell_factor = 0;
  EXPECT_THROW(validate(p), std::invalid_argument);
  p = on();
  p.unknown_cost = 0.5;
  try {
    validate(p);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("RouteParams.unknown_cost"), std::string::npos);
  }
  p = on();
  p.lookahead_m = std::nan("");
  EXPECT_THROW(validate(p), std::invalid_argument);
}

TEST(Route, OnOpenGroundTheTargetLiesOnTheStraightLine) {
  TerrainMap map(map_params());
  fill(map, -1.0, 8.0, -4.0, 4.0, [](double, double) { return 0.0; });
  RoutePlanner r = planner();
  r.reset(6.0, 0.0);
  const RouteState& s = r.update(map, at(0.0, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s.has_route);
  EXPECT_FALSE(s.exhausted);
  EXPECT_NEAR(s.target.y(), 0.0, 0.2);
  EXPECT_NEAR(std::hypot(s.target.x(), s.target.y()), on().lookahead_m, 0.3);
  EXPECT_NEAR(s.cost_m, 6.0, 0.5);
}

TEST(Route, ACurbSendsTheRouteToItsOpening) {
  TerrainMap map(map_params());
  street(map, /*gap=*/true, /*gap_y=*/2.0);
  RoutePlanner r = planner();
  r.reset(6.0, 0.0);  // on the sidewalk, straight ahead beyond the curb
  const RouteState& s = r.update(map, at(1.0, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s.has_route);
  // The way runs through the opening at y ∈ [2, 3.2): the target turns left, toward it.
  EXPECT_GT(s.target.y(), 0.3);
  EXPECT_GT(s.cost_m, 6.0);  // longer than the straight 5 m
  // Mirrored, the opening on the right: the target turns right.
  TerrainMap map2(map_params());
  street(map2, true, -3.2);
  RoutePlanner r2 = planner();
  r2.reset(6.0, 0.0);
  const RouteState& s2 = r2.update(map2, at(1.0, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s2.has_route);
  EXPECT_LT(s2.target.y(), -0.3);
}

TEST(Route, AnOpeningNarrowerThanTheBodyIsNoWay) {
  TerrainMap map(map_params());
  fill(map, -1.0, 8.0, -4.0, 4.0, [](double x, double y) {
    if (x < -0.6 || x > 7.6 || y < -3.6 || y > 3.6) return 1.0;
    if (x < 3.0) return 0.0;
    if (y >= 1.0 && y < 1.3) return 0.0;  // 0.3 m: the P3-DX is 0.381 m wide
    return 0.12;
  });
  RoutePlanner r = planner();
  r.reset(6.0, 0.0);
  EXPECT_FALSE(r.update(map, at(1.0, 0.0), 0.0, ClearZone{}).has_route);
}

TEST(Route, NoWayForGiveUpSecondsExhaustsIt) {
  TerrainMap map(map_params());
  street(map, /*gap=*/false);
  RouteParams p = on();
  p.give_up_s = 5.0;
  RoutePlanner r = planner(p);
  r.reset(6.0, 0.0);
  double t = 0.0;
  for (; t < 4.9; t += 0.1) {
    const RouteState& s = r.update(map, at(1.0, 0.0), t, ClearZone{});
    EXPECT_FALSE(s.has_route);
    EXPECT_FALSE(s.exhausted) << t;
  }
  bool exhausted = false;
  for (; t < 5.5; t += 0.1) exhausted = r.update(map, at(1.0, 0.0), t, ClearZone{}).exhausted;
  EXPECT_TRUE(exhausted);
  // A new goal on the street: a way again, and no longer exhausted.
  r.set_goal(2.0, 2.0);
  const RouteState& s = r.update(map, at(1.0, 0.0), t + 0.1, ClearZone{});
  EXPECT_TRUE(s.has_route);
  EXPECT_FALSE(s.exhausted);
}

TEST(Route, UnseenGroundIsExploredAtItsCost) {
  // Seen street up to x = 3, nothing beyond: the way goes on through the unseen part.
  TerrainMap map(map_params());
  fill(map, -1.0, 3.0, -2.0, 2.0, [](double, double) { return 0.0; });
  RoutePlanner r = planner();
  r.reset(6.0, 0.0);
  const RouteState& s = r.update(map, at(0.0, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s.has_route);
  // 3 m seen at 1 per metre, the rest unseen at unknown_cost per metre.
  EXPECT_NEAR(s.cost_m, 3.0 + on().unknown_cost * 3.0, 0.8);
}

TEST(Route, UnseenGroundNextToTheRobotBecomesAnObstacle) {
  // A strip of unseen ground 0.8 m wide across the whole street, 0.5 m ahead of the
  // robot: the shadow behind a drop-off.
  // A street 1.4 m wide between walls, with a strip of ground 0.6 m long left unseen
  // across it 0.3 m ahead of the robot: the shadow behind a drop-off.
  TerrainMap strip(map_params());
  for (double y = -1.5 + 0.5 * kCell; y < 1.5; y += kCell) {
    for (double x = -1.0 + 0.5 * kCell; x < 8.0; x += kCell) {
      const bool wall = x < -0.6 || x > 7.6 || std::abs(y) > 0.7;
      if (!wall && x > 0.8 && x < 1.4) continue;  // the unseen strip
      strip.register_point(x, y, wall ? 1.0 : 0.0, 10.0);
    }
  }
  RouteParams p = on();
  p.probe_radius_m = 1.5;
  p.probe_time_s = 3.0;
  p.give_up_s = 2.0;
  RoutePlanner r = planner(p);
  r.reset(5.0, 0.0);
  double t = 0.0;
  EXPECT_TRUE(r.update(strip, at(0.5, 0.0), t, ClearZone{}).has_route);  // through the strip
  // The robot waits at the strip's edge: the strip's cells turn into obstacles, and with
  // them the only way.
  for (t = 0.1; t < 12.0; t += 0.1) r.update(strip, at(0.5, 0.0), t, ClearZone{});
  EXPECT_GT(r.state().probed_cells, 0);
  EXPECT_FALSE(r.state().has_route);
  EXPECT_TRUE(r.state().exhausted);
  // The start's blind zone is never probed.
  RoutePlanner z = planner(p);
  z.reset(5.0, 0.0);
  ClearZone zone;
  zone.active = true;
  zone.length_m = 3.0;
  zone.behind_m = 3.0;
  zone.half_width_m = 3.0;
  for (t = 0.0; t < 12.0; t += 0.1) z.update(strip, at(0.5, 0.0), t, zone);
  EXPECT_EQ(z.state().probed_cells, 0);
  EXPECT_TRUE(z.state().has_route);
}

TEST(Route, ARampTooSteepToClimbStraightIsClimbedOnTheDiagonal) {
  // A 17° ramp rising along +x from x = 1 to x = 5 (1.22 m), 6 m wide; a platform beyond.
  const double slope = std::tan(deg2rad(17.0));
  TerrainMap map(map_params());
  fill(map, -1.0, 8.0, -4.0, 4.0, [&](double x, double) {
    if (x < 1.0) return 0.0;
    if (x < 5.0) return (x - 1.0) * slope;
    return 4.0 * slope;
  });
  RoutePlanner r = planner();
  r.reset(7.0, 0.0);
  const RouteState& s = r.update(map, at(2.5, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s.has_route);
  // Straight up the fall line pitches 17° (> 14°): the way leaves it, along moves for
  // which a heading within half the stencil's gap (13.3°) of them holds (about 40–50°).
  const double bearing = std::atan2(s.target.y() - 0.0, s.target.x() - 2.5);
  EXPECT_GT(std::abs(bearing), deg2rad(15.0));
  EXPECT_LT(std::abs(bearing), deg2rad(60.0));
  // The same ramp at 12° is climbed straight.
  const double gentle = std::tan(deg2rad(12.0));
  TerrainMap map2(map_params());
  fill(map2, -1.0, 8.0, -4.0, 4.0, [&](double x, double) {
    if (x < 1.0) return 0.0;
    if (x < 5.0) return (x - 1.0) * gentle;
    return 4.0 * gentle;
  });
  RoutePlanner r2 = planner();
  r2.reset(7.0, 0.0);
  const RouteState& s2 = r2.update(map2, at(2.5, 0.0), 0.0, ClearZone{});
  ASSERT_TRUE(s2.has_route);
  EXPECT_NEAR(s2.target.y(), 0.0, 0.25);
}

namespace {

// The kind of the plan cell holding (x, y) in the planner's last grid (−1 outside it).
int kind_at(const RoutePlanner& r, double x, double y) {
  const RoutePlanner::Grid g = r.grid();
  const int c = static_cast<int>(std::floor(x / r.plan_cell_m())) - g.first_i;
  const int row = static_cast<int>(std::floor(y / r.plan_cell_m())) - g.first_j;
  if (c < 0 || row < 0 || c >= g.cols || row >= g.rows) return -1;
  return g.kind[static_cast<std::size_t>(row) * g.cols + c];
}

// A built-out ramp with open side faces, in a frame turned by `yaw` about (2, 0): it
// rises 8° along its own +u from u = 0 (its foot) to u = 2, 1.2 m wide (|v| < 0.6), and
// stands on a level street.
double built_out_ramp(double x, double y, double yaw) {
  const double dx = x - 2.0, dy = y;
  const double u = std::cos(yaw) * dx + std::sin(yaw) * dy, v = -std::sin(yaw) * dx + std::cos(yaw) * dy;
  if (u < 0.0 || u > 2.0 || std::abs(v) > 0.6) return 0.0;
  return u * std::tan(deg2rad(8.0));
}

}  // namespace

TEST(Route, ARampsSidesAreObstaclesAndItsFootIsNot) {
  for (double yaw_deg : {0.0, 30.0}) {
    const double yaw = deg2rad(yaw_deg);
    TerrainMap map(map_params());
    fill(map, -1.0, 6.0, -4.0, 4.0, [&](double x, double y) { return built_out_ramp(x, y, yaw); });
    RoutePlanner r = planner();
    r.reset(5.5, -3.0);
    r.update(map, at(0.0, 0.0), 0.0, ClearZone{});
    auto world = [&](double u, double v) {  // ramp frame → navigation frame
      return Eigen::Vector2d(2.0 + std::cos(yaw) * u - std::sin(yaw) * v,
                             std::sin(yaw) * u + std::cos(yaw) * v);
    };
    // Beside the ramp's side faces, half-way up: obstacles or closed.
    for (double v : {-0.6, 0.6}) {
      const Eigen::Vector2d p = world(1.0, v);
      EXPECT_GE(kind_at(r, p.x(), p.y()), 2) << "side " << v << " yaw " << yaw_deg;
    }
    // The foot's middle and the ramp's middle: free.
    for (double u : {-0.1, 1.0}) {
      const Eigen::Vector2d p = world(u, 0.0);
      EXPECT_EQ(kind_at(r, p.x(), p.y()), 1) << "u " << u << " yaw " << yaw_deg;
    }
  }
}

TEST(Route, AThreeCentimetreStepIsAnObstacle) {
  // The roughness test (about 5 cm) does not see a 3 cm step; the planes' gap does. The
  // step runs across the whole street between walls: no way past it.
  TerrainMap map(map_params());
  fill(map, -1.0, 8.0, -2.0, 2.0, [](double x, double y) {
    if (x < -0.6 || x > 7.6 || std::abs(y) > 1.6) return 1.0;
    return x < 3.0 ? 0.0 : 0.03;
  });
  RoutePlanner r = planner();
  r.reset(6.0, 0.0);
  EXPECT_FALSE(r.update(map, at(1.0, 0.0), 0.0, ClearZone{}).has_route);
  EXPECT_GE(kind_at(r, 3.1, 0.0), 2);
  // 1.5 cm is driven over.
  TerrainMap low(map_params());
  fill(low, -1.0, 8.0, -2.0, 2.0, [](double x, double y) {
    if (x < -0.6 || x > 7.6 || std::abs(y) > 1.6) return 1.0;
    return x < 3.0 ? 0.0 : 0.015;
  });
  RoutePlanner r2 = planner();
  r2.reset(6.0, 0.0);
  EXPECT_TRUE(r2.update(low, at(1.0, 0.0), 0.0, ClearZone{}).has_route);
}

// Where the way turns round a corner, the target is a point the robot's centre reaches in
// a straight line: aimed 1.2 m along the way instead, the steering would cut the corner
// across the cells closed beside it (a ramp's side face near its foot, in the benchmark).
// A point nearer than lookahead_m is put out to it along its direction, so that the
// steering, which reads the target's distance as the goal's, neither slows down nor stops.
TEST(Route, TheTargetIsAPointReachedInAStraightLine) {
  TerrainMap map(map_params());
  // A wall 1 m high at x ∈ [0.5, 4), y ∈ [0.3, 1.5): the goal lies behind it.
  fill(map, -2.0, 6.0, -3.0, 4.0,
       [](double x, double y) { return (x >= 0.5 && x < 4.0 && y >= 0.3 && y < 1.5) ? 1.0 : 0.0; });
  RoutePlanner r = planner();
  r.reset(2.0, 3.0);
  const Pose robot = at(0.7, -0.4, kPi / 2);  // 0.7 m below the wall, near its left end
  const RouteState& s = r.update(map, robot, 0.0, ClearZone{});
  ASSERT_TRUE(s.has_route);
  const RoutePlanner::Grid g = r.grid();
  const double cell = r.plan_cell_m();
  // Along the target's direction, every plan cell up to where the way is left is open.
  const Eigen::Vector2d from(robot.x, robot.y), u = (s.target - from).normalized();
  EXPECT_NEAR((s.target - from).norm(), on().lookahead_m, 1e-9);
  bool left_start = false;
  for (double d = 0.0; d <= 0.6; d += 0.02) {
    const Eigen::Vector2d q = from + d * u;
    const int c = static_cast<int>(std::floor(q.x() / cell)) - g.first_i;
    const int rr = static_cast<int>(std::floor(q.y() / cell)) - g.first_j;
    ASSERT_TRUE(c >= 0 && rr >= 0 && c < g.cols && rr < g.rows);
    const std::uint8_t k = g.kind[static_cast<std::size_t>(rr) * g.cols + c];
    EXPECT_NE(k, 2) << "an obstacle " << d << " m along the target's direction";
    if (k != 3) left_start = true;
    if (left_start) EXPECT_NE(k, 3) << "a closed cell " << d << " m along the target's direction";
  }
  // The way turns up past the wall's left end 0.6 m from the robot: the target leads left
  // to that corner first.
  EXPECT_LT(u.x(), -0.5);
}

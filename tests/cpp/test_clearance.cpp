// Stage 6b — the corridor check (docs/clearance.md): free distances on flat ground, at a
// step, at unseen ground, inside the start's blind zone, at the goal, and on slopes.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "ptinav/clearance.hpp"
#include "ptinav/frames.hpp"
#include "ptinav/traversability.hpp"

using namespace ptinav;

namespace {

constexpr double kCell = 0.08;
constexpr int kWs = 55, kL = 4, kG = kWs + 2 * kL, kHalf = kG / 2, kSectors = 72;

// x of grid column c relative to the RGC (the grid's centre cell) [m].
double x_of(int c) { return (c - kHalf) * kCell; }
double y_of(int r) { return (r - kHalf) * kCell; }

struct World {
  GridD h = GridD::Zero(kG, kG);
  GridU8 seen = GridU8::Ones(kG, kG);
};

ClearanceParams on() {
  ClearanceParams p;
  p.enabled = true;
  return p;
}

ClearanceResult check(const World& w, double goal_distance = 100.0, ClearZone zone = {},
                      ClearanceParams params = on()) {
  PatchFitter fitter(kL);
  TraversabilityParams tp;
  tp.patch_half_size = kL;
  const int n_min = min_seen_cells(tp);
  fitter.fit(w.h, w.seen, kCell, kL, kL, kWs, kWs, n_min);
  Clearance c(params, kSectors, kWs, kL, kCell);
  ClearanceResult out;
  c.compute(w.h, w.seen, fitter, n_min, false, 0.0, 0.0, goal_distance, zone, out);
  return out;
}

// Sector of the corridor nearest to a heading in degrees.
int sector(double deg) { return static_cast<int>(std::floor(deg / 5.0)); }

}  // namespace

TEST(Clearance, FlatSeenGroundIsFreeEverywhere) {
  World w;
  // Map noise of ±4 mm in a checkerboard: well under the step limit after the block means.
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = ((r + c) % 2 ? 0.004 : -0.004);
  const ClearanceResult out = check(w);
  ASSERT_EQ(out.free_m.size(), static_cast<std::size_t>(kSectors));
  for (int k = 0; k < kSectors; ++k) {
    EXPECT_DOUBLE_EQ(out.free_m[k], ClearanceParams{}.lookahead_m) << "sector " << k;
    EXPECT_EQ(out.blocked[k], 0);
  }
  EXPECT_EQ(out.blocked_sectors, 0);
}

TEST(Clearance, AStepEndsTheCorridorThatCrossesItOnly) {
  World w;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = x_of(c) >= 0.6 ? 0.06 : 0.0;  // 6 cm
  const ClearanceResult out = check(w);
  const int ahead = sector(0.0), behind = sector(180.0), left = sector(90.0);
  EXPECT_EQ(out.reason[ahead], 3);
  EXPECT_GT(out.free_m[ahead], 0.15);
  EXPECT_LT(out.free_m[ahead], 0.6);
  EXPECT_EQ(out.blocked[ahead], 1);  // shorter than min_free_m = 0.5
  EXPECT_DOUBLE_EQ(out.free_m[behind], 1.5);
  EXPECT_DOUBLE_EQ(out.free_m[left], 1.5);  // the edge runs beside this corridor, 0.6 m away
  // A 2 cm step is none.
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = x_of(c) >= 0.6 ? 0.02 : 0.0;
  EXPECT_DOUBLE_EQ(check(w).free_m[ahead], 1.5);
}

TEST(Clearance, UnseenGroundIsNotFreeExceptInTheStartZone) {
  World w;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.seen(r, c) = x_of(c) < 0.1;
  const ClearanceResult out = check(w);
  const int ahead = sector(0.0);
  EXPECT_EQ(out.reason[ahead], 1);
  EXPECT_EQ(out.blocked[ahead], 1);
  EXPECT_LT(out.free_m[ahead], 0.5);
  EXPECT_DOUBLE_EQ(out.free_m[sector(180.0)], 1.5);
  // The same ground inside the start's blind zone (ahead along +x) counts as clear.
  ClearZone zone;
  zone.active = true;
  zone.length_m = 2.6;
  zone.behind_m = 0.4;
  zone.half_width_m = 0.4;
  const ClearanceResult in_zone = check(w, 100.0, zone);
  EXPECT_EQ(in_zone.blocked[ahead], 0);
  EXPECT_DOUBLE_EQ(in_zone.free_m[ahead], 1.5);
  // … but not beside the zone.
  EXPECT_EQ(in_zone.blocked[sector(45.0)], 1);
}

TEST(Clearance, WhatLiesBeyondTheGoalDoesNotBlockTheWayToIt) {
  World w;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = x_of(c) >= 0.6 ? 0.5 : 0.0;  // a wall
  const int ahead = sector(0.0);
  EXPECT_EQ(check(w).blocked[ahead], 1);
  const ClearanceResult near_goal = check(w, 0.2);  // the goal lies 0.2 m ahead, 0.4 m before the wall
  EXPECT_EQ(near_goal.blocked[ahead], 0);
  EXPECT_LE(near_goal.free_m[ahead], 0.2);
}

TEST(Clearance, SlopesCountAtTheCorridorsHeading) {
  World w;
  const double s = std::tan(deg2rad(20.0));
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = s * x_of(c);
  ClearanceResult out = check(w);
  EXPECT_EQ(out.blocked[sector(0.0)], 1);   // pitch 20°
  EXPECT_EQ(out.blocked[sector(90.0)], 1);  // roll 20°
  EXPECT_EQ(out.reason[sector(0.0)], 2);
  // A 16° ramp is climbed 50° off its fall line (pitch 10.4°, roll 12.3°), not straight.
  const double s16 = std::tan(deg2rad(16.0));
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.h(r, c) = s16 * x_of(c) + 0.0 * y_of(r);
  out = check(w);
  EXPECT_EQ(out.blocked[sector(0.0)], 1);
  EXPECT_EQ(out.blocked[sector(50.0)], 0);
  EXPECT_DOUBLE_EQ(out.free_m[sector(50.0)], 1.5);
}

TEST(Clearance, DisabledChecksNothing) {
  World w;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) w.seen(r, c) = 0;
  ClearanceParams p;
  p.enabled = false;
  const ClearanceResult out = check(w, 100.0, {}, p);
  EXPECT_EQ(out.blocked_sectors, 0);
}

TEST(Clearance, ImpossibleParametersAreNamed) {
  ClearanceParams p;
  p.min_free_m = 2.0;  // longer than the lookahead
  try {
    validate(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("min_free_m"), std::string::npos);
  }
  p = on();
  p.lookahead_m = 3.0;  // leaves the 55-cell window
  EXPECT_THROW(Clearance(p, kSectors, kWs, kL, kCell), std::invalid_argument);
  p = {};
  p.max_roughness_mm2 = std::nan("");
  EXPECT_THROW(validate(p), std::invalid_argument);
}

TEST(Clearance, ATurnInPlaceNeedsItsCircleSeenAndSmooth) {
  World w;
  ClearanceParams p = on();
  p.require_seen_under_body = true;
  p.check_pivot = true;
  EXPECT_TRUE(check(w, 100.0, {}, p).pivot_free);
  // Unseen ground 0.3 m behind the RGC: inside the 0.41 m circle.
  World behind;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) behind.seen(r, c) = x_of(c) > -0.3;
  ClearanceResult out = check(behind, 100.0, {}, p);
  EXPECT_FALSE(out.pivot_free);
  EXPECT_EQ(out.pivot_reason, 1);
  ClearanceParams seen_off = p;
  seen_off.require_seen_under_body = false;
  EXPECT_TRUE(
      check(behind, 100.0, {}, seen_off).pivot_free);      // unseen only counts with require_seen_under_body
  EXPECT_TRUE(check(behind, 100.0, {}, on()).pivot_free);  // and the circle only with check_pivot
  // A 10 cm box edge 0.25 m beside the RGC.
  World box;
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) box.h(r, c) = y_of(r) >= 0.25 ? 0.10 : 0.0;
  out = check(box, 100.0, {}, p);
  EXPECT_FALSE(out.pivot_free);
  EXPECT_EQ(out.pivot_reason, 3);
  // … but not 0.8 m away.
  for (int r = 0; r < kG; ++r)
    for (int c = 0; c < kG; ++c) box.h(r, c) = y_of(r) >= 0.8 ? 0.10 : 0.0;
  EXPECT_TRUE(check(box, 100.0, {}, p).pivot_free);
}

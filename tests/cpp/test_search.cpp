// Stage 8 — progress, search and give-up (docs/search.md): the state machine on scripted
// poses.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "ptinav/frames.hpp"
#include "ptinav/search.hpp"

using namespace ptinav;

namespace {

SearchParams on() {
  SearchParams p;
  p.enabled = true;
  return p;
}

Pose at(double x, double y, double yaw = 0.0) {
  Pose p;
  p.x = x;
  p.y = y;
  p.yaw = yaw;
  return p;
}

const std::vector<std::uint8_t> kAllBlocked(72, 1);

// Holds the robot at (x, y, yaw) with every sector blocked until the search is in `mode`;
// returns the time then.
double hold_until(GoalSearch& s, SearchMode mode, double x, double y, double yaw, double t) {
  while (s.mode() != mode && t < 1000.0) {
    s.target(at(x, y, yaw), t);
    s.observe(at(x, y, yaw), t, kAllBlocked);
    t += 0.5;
  }
  return t;
}

}  // namespace

TEST(GoalSearch, SteersAtTheGoalWhileItGains) {
  GoalSearch s(on());
  s.reset(0, 0, 0, 10, 0);
  for (int i = 0; i <= 100; ++i) {
    const double t = i * 0.5, x = 0.1 * i;  // 0.2 m/s toward the goal
    const Eigen::Vector2d tgt = s.target(at(x, 0), t);
    EXPECT_DOUBLE_EQ(tgt.x(), 10.0);
    s.observe(at(x, 0), t, kAllBlocked);
  }
  EXPECT_EQ(s.mode(), SearchMode::kToGoal);
}

TEST(GoalSearch, AStallStartsALegOnTheSideTheRobotWasHeading) {
  GoalSearch s(on());
  s.reset(0, 0, 0, 0, 10);  // goal straight ahead along +y
  // Stuck at a curb, heading right (−x side of the goal's bearing).
  for (double t = 0; t <= 21.0; t += 0.5) {
    s.target(at(0, 2, deg2rad(10.0)), t);  // yaw 10° from +x: right of the bearing (90°)
    s.observe(at(0, 2, deg2rad(10.0)), t, kAllBlocked);
  }
  EXPECT_EQ(s.mode(), SearchMode::kSearching);
  EXPECT_EQ(s.side(), -1);
  const Eigen::Vector2d tgt = s.target(at(0, 2), 21.5);
  EXPECT_NEAR(tgt.x(), 5.0, 1e-9);  // along the curb to the right, 5 m ahead
  EXPECT_NEAR(tgt.y(), 2.0, 1e-9);
}

TEST(GoalSearch, BothLegsThenGiveUp) {
  SearchParams p = on();
  p.leg_m = 4.0;
  GoalSearch s(p);
  s.reset(0, 0, 0, 0, 10);
  double t = 0;
  auto step = [&](double x, double y, double yaw) {
    s.target(at(x, y, yaw), t);
    s.observe(at(x, y, yaw), t, kAllBlocked);
    t += 0.5;
  };
  while (s.mode() == SearchMode::kToGoal) step(0, 2, 0.0);  // stalled, heading +x (right)
  ASSERT_EQ(s.side(), -1);
  double x = 0;
  while (s.legs_done() == 0) step(x += 0.1, 2, 0.0);  // leg 1 to the right, 4 m
  EXPECT_NEAR(x, 4.0, 0.2);
  EXPECT_EQ(s.side(), 1);
  EXPECT_EQ(s.mode(), SearchMode::kSearching);
  while (s.mode() == SearchMode::kSearching) step(x -= 0.1, 2, kPi);  // back, past the start, 4 m beyond
  EXPECT_NEAR(x, -4.0, 0.2);
  EXPECT_TRUE(s.exhausted());
}

TEST(GoalSearch, AWallEndsALegEarly) {
  GoalSearch s(on());
  s.reset(0, 0, 0, 0, 10);
  double t = hold_until(s, SearchMode::kSearching, 0, 2, 0.0, 0.0);
  // No gain along the leg for stall_s: the leg ends, the other one begins.
  const double t0 = t;
  while (s.legs_done() == 0 && t < t0 + 30.0) {
    s.target(at(0.3, 2, 0.0), t);
    s.observe(at(0.3, 2, 0.0), t, kAllBlocked);
    t += 0.5;
  }
  EXPECT_EQ(s.legs_done(), 1);
  EXPECT_NEAR(t - t0, 20.5, 1.0);
}

TEST(GoalSearch, AnOpeningTowardTheGoalEndsTheLegForNowAndAStallResumesIt) {
  GoalSearch s(on());
  s.reset(0, 0, 0, 0, 10);
  const double t = hold_until(s, SearchMode::kSearching, 0, 2, 0.0, 0.0);
  std::vector<std::uint8_t> open = kAllBlocked;
  for (int k = 16; k <= 20; ++k) open[k] = 0;  // sectors around 90°: the goal's bearing
  s.target(at(1, 2, 0.0), t);
  s.observe(at(1, 2, 0.0), t + 1.0, open);  // too soon after the leg began: ignored
  EXPECT_EQ(s.mode(), SearchMode::kSearching);
  s.target(at(2, 2, 0.0), t + 6.0);
  s.observe(at(2, 2, 0.0), t + 6.0, open);
  EXPECT_EQ(s.mode(), SearchMode::kToGoal);
  EXPECT_EQ(s.target(at(2, 2), t + 6.5).x(), 0.0);  // at the goal again
  // A false opening: another stall resumes the same leg, same side, same origin.
  hold_until(s, SearchMode::kSearching, 2, 2.2, 0.0, t + 7.0);
  EXPECT_EQ(s.side(), -1);
  EXPECT_EQ(s.legs_done(), 0);
}

TEST(GoalSearch, OffMeansAlwaysTheGoal) {
  GoalSearch s;  // disabled
  s.reset(0, 0, 0, 5, 5);
  for (double t = 0; t < 100; t += 1.0) EXPECT_EQ(s.target(at(0, 0), t), Eigen::Vector2d(5, 5));
  EXPECT_FALSE(s.exhausted());
}

TEST(GoalSearch, ImpossibleParametersAreNamed) {
  SearchParams p;
  p.stall_s = -1.0;
  try {
    validate(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("stall_s"), std::string::npos);
  }
  p = {};
  p.leg_m = std::nan("");
  EXPECT_THROW(validate(p), std::invalid_argument);
}

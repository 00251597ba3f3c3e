// Micro-benchmarks of the navigation cycle (paper §7.2) and its stages, in C++ without
// Python, on synthetic input (docs/development.md, "Benchmarks"). Nothing here asserts a
// time: the figures are for reading and comparing.
//
// The world: level ground 0.1 m below the body origin with a 0.12 m curb 3 m ahead of
// the start, seen by the default scanner mount. The robot drives straight at it along +x.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/mixed_pixel_filter.hpp"
#include "ptinav/navigation_cycle.hpp"
#include "ptinav/polar_histogram.hpp"
#include "ptinav/scan_segmenter.hpp"
#include "ptinav/sensor_model.hpp"
#include "ptinav/terrain_map.hpp"
#include "ptinav/traversability.hpp"

namespace {

using namespace ptinav;

constexpr double kGroundZ = -0.1;         // ground below the body origin [m]
constexpr double kCurbX = 3.0;            // the curb's face [m]
constexpr double kCurbHeight = 0.12;      // [m]
constexpr double kMaxRange = 8.0;         // returns beyond count as no echo [m]
constexpr double kOdometryPeriod = 0.01;  // gyro and encoders at 100 Hz [s]
constexpr double kSpeed = 0.3;            // [m/s]

/// Range of the beam at `bearing` from `pose` in the curb world, 0 for no echo.
double cast(const Pose& pose, const MountParams& mount, double bearing) {
  const Eigen::Isometry3d t = transform_nb(pose) * transform_br(mount);
  const Eigen::Vector3d o = t.translation();
  const Eigen::Vector3d u = t.linear() * Eigen::Vector3d(std::cos(bearing), std::sin(bearing), 0.0);
  if (u.z() >= 0.0) return 0.0;
  const double top = kGroundZ + kCurbHeight;
  double r = (kGroundZ - o.z()) / u.z();
  if (o.x() + r * u.x() >= kCurbX) {  // past the curb's face: its face or its top
    const double face = u.x() > 0.0 ? (kCurbX - o.x()) / u.x() : -1.0;
    r = (face > 0.0 && o.z() + face * u.z() <= top) ? face : (top - o.z()) / u.z();
  }
  return r < kMaxRange ? r : 0.0;
}

/// One scan of the used field of view (the cycle's layout) from `pose`.
struct Scan {
  Eigen::VectorXd ranges, bearings, reflectivity;
  ScanMask valid;
};

Scan scan_from(const NavigationParams& p, const Pose& pose) {
  const ScanLayout& s = p.scan;
  const int n = s.last_used_beam - s.first_used_beam + 1;
  Scan out{Eigen::VectorXd(n), Eigen::VectorXd(n), Eigen::VectorXd::Constant(n, 120.0), ScanMask(n)};
  for (int k = 0; k < n; ++k) {
    out.bearings[k] = s.first_bearing_rad + (s.first_used_beam + k) * s.angular_step_rad;
    out.ranges[k] = cast(pose, p.mount, out.bearings[k]);
    out.valid[k] = out.ranges[k] > 0.0;
  }
  return out;
}

/// The map after driving 1 m toward the curb (the curb then lies 2 m ahead), and the
/// grid the cycle would extract around the robot: S* plus the patches' margin.
struct Window {
  GridD elevation;
  GridU8 seen;
  double cell_size_m;
};

Window window_after_approach(const NavigationParams& p) {
  TerrainMap map(p.map);
  Pose previous;
  const double step = kSpeed * p.scan.scan_period_s;
  for (int n = 0; n * step <= 1.0; ++n) {
    const Pose pose{n * step, 0.0, 0.0, 0.0, 0.0, 0.0};
    const Scan s = scan_from(p, pose);
    map.register_scan(pose, n == 0 ? pose : previous, p.mount, s.ranges, s.bearings, s.valid);
    previous = pose;
  }
  const int g = p.histogram.window_size + 2 * p.traversability.patch_half_size;
  ElevationGrid elevation(g, g);
  SeenGrid seen(g, g);
  const CellIndex rgc = map.cell_of(1.0, 0.0);
  map.extract_window(rgc.i, rgc.j, g, elevation, seen);
  return {elevation, seen.cast<std::uint8_t>(), p.map.cell_size_m};
}

// --- scan preprocessing (Eqs. 1–10, §4.1): one scan -------------------------------------
void BM_ScanPreprocessing(benchmark::State& state) {
  const NavigationParams p;
  const Scan s = scan_from(p, Pose{});
  Eigen::VectorXi labels(s.ranges.size());
  ScanMask keep(s.ranges.size());
  for (auto _ : state) {
    segment_scan(s.ranges, s.valid, p.segmenter, labels);
    benchmark::DoNotOptimize(filter_mixed_pixels(s.reflectivity, labels, p.mixed_pixel, keep));
  }
  state.SetItemsProcessed(state.iterations() * s.ranges.size());  // returns
}
BENCHMARK(BM_ScanPreprocessing);

// --- map update (Eqs. 11–14 and the certainty filter): one scan --------------------------
void BM_MapUpdate(benchmark::State& state) {
  const NavigationParams p;
  TerrainMap map(p.map);
  const Pose pose{};
  const Scan s = scan_from(p, pose);
  for (auto _ : state) {
    benchmark::DoNotOptimize(map.register_scan(pose, pose, p.mount, s.ranges, s.bearings, s.valid));
  }
  state.SetItemsProcessed(state.iterations() * s.ranges.size());  // returns
}
BENCHMARK(BM_MapUpdate);

// --- window extraction: S* plus the patches' margin from the map -------------------------
void BM_WindowExtraction(benchmark::State& state) {
  const NavigationParams p;
  TerrainMap map(p.map);
  const Pose pose{};
  const Scan s = scan_from(p, pose);
  map.register_scan(pose, pose, p.mount, s.ranges, s.bearings, s.valid);
  const int g = p.histogram.window_size + 2 * p.traversability.patch_half_size;
  ElevationGrid elevation(g, g);
  SeenGrid seen(g, g);
  for (auto _ : state) {
    map.extract_window(0, 0, g, elevation, seen);
    benchmark::DoNotOptimize(elevation.data());
  }
  state.SetItemsProcessed(state.iterations() * g * g);  // cells
}
BENCHMARK(BM_WindowExtraction);

// --- traversability (Eqs. 15–16): every cell of the grid at one heading ------------------
void BM_Traversability(benchmark::State& state) {
  const NavigationParams p;
  const Window w = window_after_approach(p);
  GridD ti(w.elevation.rows(), w.elevation.cols());
  for (auto _ : state) {
    traversability(w.elevation, w.seen, w.cell_size_m, 0.0, p.traversability, ti);
    benchmark::DoNotOptimize(ti.data());
  }
  state.SetItemsProcessed(state.iterations() * ti.size());  // cells
}
BENCHMARK(BM_Traversability);

// --- PTI histogram (Eqs. 15–20): the patch fits, each cell's TI at its sector's heading,
// and the sector sums, as the cycle runs them ----------------------------------------------
void BM_PolarHistogram(benchmark::State& state) {
  const NavigationParams p;
  const Window w = window_after_approach(p);
  PolarHistogram histogram(p.histogram, p.traversability);
  Eigen::VectorXd h(p.histogram.sectors);
  for (auto _ : state) {
    histogram.compute(w.elevation, w.seen, w.cell_size_m, h);
    benchmark::DoNotOptimize(h.data());
  }
}
BENCHMARK(BM_PolarHistogram);

// --- PTI histogram, the sector sums alone (Eqs. 18–20) on given TIs -----------------------
void BM_PolarHistogramSums(benchmark::State& state) {
  const NavigationParams p;
  const Window w = window_after_approach(p);
  PolarHistogram histogram(p.histogram, p.traversability);
  Eigen::VectorXd h(p.histogram.sectors);
  histogram.compute(w.elevation, w.seen, w.cell_size_m, h);
  const GridD ti = histogram.window_ti();
  for (auto _ : state) {
    histogram.accumulate(ti, w.cell_size_m, h);
    benchmark::DoNotOptimize(h.data());
  }
}
BENCHMARK(BM_PolarHistogramSums);

// --- the whole cycle: K scans in, one command out ----------------------------------------
// Each iteration is one cycle of a drive toward the curb; the drive starts over every 60
// cycles (1.7 m). Making the scans and the odometry, and the restart, are not timed. The
// counters are the cycle's own stage timings (CycleDiagnostics), per cycle.
void BM_NavigationCycle(benchmark::State& state) {
  const NavigationParams p;
  NavigationCycle cycle(p);
  const int k = p.scans_per_cycle, beams = p.scan.beams;
  Eigen::VectorXd times(k);
  ScanBlockD ranges(k, beams), reflectivity = ScanBlockD::Constant(k, beams, 120.0);
  ScanBlockMask valid(k, beams);
  double t = 0.0, odo_t = 0.0;
  int cycles_in_drive = 0;
  double preprocess = 0.0, registration = 0.0, window = 0.0, histogram = 0.0, steering = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    if (cycles_in_drive == 0) {
      t = odo_t = 0.0;
      cycle.reset(Pose{}, 0.0, 8.0, 0.0);
    }
    cycles_in_drive = (cycles_in_drive + 1) % 60;
    for (int s = 0; s < k; ++s) {
      t += p.scan.scan_period_s;
      while (odo_t + kOdometryPeriod <= t + 1e-12) {
        odo_t += kOdometryPeriod;
        cycle.add_gyro(odo_t, Eigen::Vector3d::Zero());
        cycle.add_encoders(odo_t, kSpeed * kOdometryPeriod, kSpeed * kOdometryPeriod);
      }
      times[s] = t;
      const Pose pose{kSpeed * t, 0.0, 0.0, 0.0, 0.0, 0.0};
      for (int b = 0; b < beams; ++b) {
        ranges(s, b) = cast(pose, p.mount, p.scan.first_bearing_rad + b * p.scan.angular_step_rad);
        valid(s, b) = ranges(s, b) > 0.0;
      }
    }
    // The pose estimator must cover the last scan: one odometry sample past it.
    odo_t += kOdometryPeriod;
    cycle.add_gyro(odo_t, Eigen::Vector3d::Zero());
    cycle.add_encoders(odo_t, kSpeed * kOdometryPeriod, kSpeed * kOdometryPeriod);
    state.ResumeTiming();
    const CycleResult r = cycle.run(times, ranges, reflectivity, valid);
    benchmark::DoNotOptimize(r.command);
    preprocess += r.diagnostics.preprocess_s;
    registration += r.diagnostics.register_s;
    window += r.diagnostics.window_s;
    histogram += r.diagnostics.histogram_s;
    steering += r.diagnostics.steering_s;
  }
  const auto per_cycle_us = [&](double total_s) {
    return benchmark::Counter(total_s * 1e6, benchmark::Counter::kAvgIterations);
  };
  state.counters["preprocess_us"] = per_cycle_us(preprocess);
  state.counters["register_us"] = per_cycle_us(registration);
  state.counters["window_us"] = per_cycle_us(window);
  state.counters["histogram_us"] = per_cycle_us(histogram);
  state.counters["steering_us"] = per_cycle_us(steering);
}
BENCHMARK(BM_NavigationCycle)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();

#pragma once
/// @file clearance.hpp
/// Stage 6b — the corridor check: how far the robot can drive straight in each sector's
/// direction before its body would meet a step, a slope it cannot hold, or ground nobody
/// has seen (docs/clearance.md).
///
/// The PTI (Eqs. 17–20) sums a whole sector into one number, weighted by distance: a
/// ramp's side face, a box corner or a shadow behind a drop-off that covers a few cells
/// of a sector barely moves its sum. The corridor check looks at exactly the cells the
/// robot would cross. For the heading ρ of sector k's centre it walks the straight path
/// of the robot geometric centre (RGC) out to `lookahead_m`, and a cell at distance s
/// along it ends the free distance d_k when
///   - it lies within `safety_margin_m` of the path (VFH+'s d_s; the TI patch, 2L+1 cells
///     square, already envelopes the body, its r) and its patch is unknown (fewer than
///     N_min seen cells: unseen is not free) or the robot standing on it with yaw ρ would
///     roll or pitch more than `max_slope_deg` (Eq. 15, exact form);
///   - or it lies within `body_half_width_m + safety_margin_m` of the path (patch centres
///     anywhere under the body and d_s beyond it; docs/clearance.md) and a small
///     patch around it (`roughness_patch_half_size`,
///     5 × 5 cells) is rough beyond `max_roughness_mm2` (σ/N of Eq. 16: the residual the
///     plane leaves, whatever the slope): a step of about 5 cm. The small patch tells a
///     step from a ramp's crest, which the TI patch does not: a crest's residual grows
///     with the patch's size, a step's does not (docs/clearance.md). Lower steps are
///     kept off by the same test, inflated: a ramp's side face grows from nothing at its
///     foot, and the band keeps the body r + d_s from where the face reaches the limit.
///   - or the body would reach it unseen: every cell within `body_half_width_m +
///     safety_margin_m` of the path must have been seen before the body's front
///     (`body_front_m` ahead of the RGC, plus d_s) gets there. The TI patch alone would
///     let the RGC come within a few cells of the last seen ground (a patch counts with
///     60 % of its cells seen), and the body would hang over a drop it never saw.
/// The corridor ends early at the goal: what lies beyond the goal does not block the way
/// to it. Cells the robot's start precondition declares clear — the blind zone ahead of
/// the start pose, which the tilted scanner can never see from there — count as clear
/// while they stay unseen.
///
/// A turn in place sweeps the body's rear corners through a circle of `pivot_radius_m`
/// around the RGC: it is allowed only when every cell within that radius plus d_s is seen
/// (with require_seen_under_body; or in the start zone) and no small patch centred within
/// it less the patch's reach is rough (`pivot_free`).
///
/// A sector whose free distance is shorter than `min_free_m` (or than the distance to
/// the goal, if that is shorter) is blocked; the steering also limits the speed so that
/// the robot can stop within the free distance of its own heading.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/frames.hpp"
#include "ptinav/traversability.hpp"

namespace ptinav {

/// Parameters of the corridor check (defaults: a P3-DX on 80 mm cells, docs/clearance.md).
struct ClearanceParams {
  /// The corridor check and the goal-bounded PTI window (docs/clearance.md). Off by
  /// default until the world benchmark shows it at least as successful as the paper's
  /// method alone: on, no generated world has yet ended unsafe, but fewer reach the goal
  bool enabled = false;
  double lookahead_m = 1.5;         ///< L_c: how far each corridor is examined [m]
  double min_free_m = 0.5;          ///< a sector with a shorter free corridor is blocked [m]
  double safety_margin_m = 0.08;    ///< d_s: lateral margin beyond the TI patch and the body [m]
  double body_half_width_m = 0.19;  ///< r: half the body's width (P3-DX 0.381 m) [m]
  double body_front_m = 0.19;       ///< how far the body reaches ahead of the RGC (P3-DX) [m]
  double pivot_radius_m =
      0.33;  ///< the body's reach from the RGC when it turns in place (P3-DX rear corners) [m]
  /// Check the turn-in-place circle (off by default: on 90 generated worlds it cost more
  /// goals than it saved, docs/clearance.md)
  bool check_pivot = false;
  /// Every cell under the body must have been seen before the body gets there (the
  /// fourth test). Off by default: the tilted scanner never sees ground within 3.2 m of
  /// any pose it has held, so the robot could only ever drive straight on
  /// (docs/clearance.md has the evidence)
  bool require_seen_under_body = false;
  /// Half-width of the band that must be seen ahead of the body (require_seen_under_body) [m]
  double seen_half_width_m = 0.27;
  double max_slope_deg = 14.0;       ///< steepest roll or pitch on a corridor patch (P3-DX grade limit) [deg]
  double max_roughness_mm2 = 150.0;  ///< roughest small patch under the body, σ/N [mm²]
  int roughness_patch_half_size =
      2;  ///< the roughness test's own patch: (2l+1)² cells (5 × 5, 0.4 m) [cells]
  double start_clear_length_m = 3.5;  ///< the start's blind zone: this far ahead of the start pose (the map
                                      ///< begins about 3.2 m ahead of it) [m]
  double start_clear_half_width_m = 0.4;  ///< … and this far to either side and behind [m]
};

/// Checks a parameter set; throws std::invalid_argument naming the bad field.
void validate(const ClearanceParams& params);

/// A rectangle of the navigation frame assumed clear while unseen (the start's blind zone).
struct ClearZone {
  bool active = false;
  double x_m = 0.0, y_m = 0.0;  ///< start position [m]
  double yaw_rad = 0.0;         ///< start heading [rad]
  double length_m = 0.0;        ///< extent ahead of the start [m]
  double behind_m = 0.0;        ///< extent behind the start [m]
  double half_width_m = 0.0;    ///< extent to either side [m]
  bool contains(double x, double y) const;
};

/// What the corridor check found, per sector.
struct ClearanceResult {
  std::vector<double> free_m;         ///< d_k: free straight distance [m], ≤ lookahead_m
  std::vector<std::uint8_t> blocked;  ///< 1: d_k shorter than required
  std::vector<std::uint8_t> reason;   ///< what ended d_k: 0 nothing, 1 unknown, 2 slope, 3 roughness (a step)
  int blocked_sectors = 0;
  bool pivot_free = true;         ///< a turn in place sweeps only seen, smooth ground
  std::uint8_t pivot_reason = 0;  ///< what forbids it: 1 unseen, 3 roughness
};

/// The corridor check with its per-sector cell tables (built once per window geometry).
class Clearance {
 public:
  Clearance(const ClearanceParams& params, int sectors, int window_size, int patch_half_size,
            double cell_size_m);

  /// One check.
  /// @param elevation   the grid around the window (G = window_size + 2L square) [m]
  /// @param seen        nonzero where seen, same shape
  /// @param fitter      the patch fits of the window (PolarHistogram::fitter())
  /// @param min_count   N_min
  /// @param conventional  true: the yaw-free slope acos(n_z) instead of max(|φ|, |θ|)
  /// @param rgc_x_m, rgc_y_m  centre of the RGC cell in the navigation frame [m]
  /// @param goal_distance_m   distance from the RGC to the goal [m]
  /// @param zone        cells assumed clear while unseen
  /// @param out         result (resized to `sectors`)
  void compute(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
               const PatchFitter& fitter, int min_count, bool conventional, double rgc_x_m, double rgc_y_m,
               double goal_distance_m, const ClearZone& zone, ClearanceResult& out);

  const ClearanceParams& params() const { return params_; }
  /// Heading of sector k's corridor: its centre, (k + ½)·ξ [rad].
  double corridor_heading_rad(int k) const;

 private:
  struct Cell {
    int r, c;   // window cell (row, column)
    double s;   // distance along the corridor [m]
    bool core;  // within safety_margin_m of the path (TI and unknown test)
    bool body;  // within body_half_width_m + safety_margin_m (roughness test)
  };
  struct Reach {
    int r, c;  // window cell (row, column) the body reaches
    double s;  // distance of the RGC along the corridor when the body's front gets there [m]
  };
  ClearanceParams params_;
  int sectors_, ws_, half_patch_;
  double cell_;
  std::vector<std::vector<Cell>> cells_;         // per sector, by increasing s
  std::vector<std::vector<Reach>> reach_;        // per sector, by increasing s: cells that must be seen
  PatchFitter small_;                            // the roughness test's patches
  std::vector<Reach> pivot_seen_, pivot_rough_;  // the turn-in-place circle: cells that must be seen / smooth
};

}  // namespace ptinav

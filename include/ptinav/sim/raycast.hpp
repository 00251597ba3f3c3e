#pragma once
/// @file raycast.hpp
/// The simulator's hot loop: casting the SICK LMS 200's beams into a 2.5-D height field
/// (docs/simulator.md, "LMS 200 beam model").
///
/// The terrain is a raster of height nodes; node (r, c) lies at x = c·res, y = r·res, and
/// the surface between four nodes is their bilinear interpolation (planes are reproduced
/// exactly; a step becomes a one-raster-wide steep face). A ray walks the raster cell by
/// cell and meets each bilinear patch exactly (a quadratic in the range). Two levels of
/// skip blocks (B × B cells, and B × B of those) hold their highest node, so that the walk
/// skips every block the ray passes above; each cell's highest node is kept as well, and
/// the cells a descending ray crosses before it comes down to a block's top are passed
/// without a visit (docs/simulator.md, "Ray casting (C++)").
///
/// A beam has a footprint: a few sub-rays spread over its spot (exit diameter plus
/// divergence). Their echoes are combined into one return the way a pulsed time-of-flight
/// receiver sees them: an energy-weighted range, and, when the spot straddles a depth
/// edge, a "mixed pixel" whose range lies between the two surfaces and whose reflectivity
/// is boosted (paper §4.1, Fig. 3).
///
/// This code belongs to the simulator: it may use the core's geometry, the core never
/// includes it.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ptinav/frames.hpp"
#include "ptinav/sensor_model.hpp"

namespace ptinav::sim {

/// A terrain height field with a material reflectivity raster on the same nodes.
class HeightField {
 public:
  /// @param rows          number of node rows (along +y), ≥ 2
  /// @param cols          number of node columns (along +x), ≥ 2
  /// @param resolution_m  node spacing [m], > 0
  /// @param heights_m     rows·cols heights [m], row-major (index r·cols + c), finite
  /// @param reflectivity  rows·cols material reflectivities in [0, 1] of the device's full
  ///                      scale, row-major
  /// @param block_cells   side of a skip block [cells], ≥ 1
  /// @throws std::invalid_argument naming the argument that is wrong
  HeightField(int rows, int cols, double resolution_m, std::vector<float> heights_m,
              std::vector<float> reflectivity, int block_cells = 8);

  int rows() const { return rows_; }                        ///< node rows
  int cols() const { return cols_; }                        ///< node columns
  double resolution_m() const { return res_; }              ///< node spacing [m]
  double extent_x_m() const { return (cols_ - 1) * res_; }  ///< x of the last column [m]
  double extent_y_m() const { return (rows_ - 1) * res_; }  ///< y of the last row [m]
  double min_height_m() const { return min_h_; }            ///< lowest node [m]
  double max_height_m() const { return max_h_; }            ///< highest node [m]
  int block_cells() const { return block_; }                ///< side of a skip block [cells]

  /// Height of node (r, c) [m]; no bounds check.
  double node_height(int r, int c) const { return nodes_[2 * (static_cast<size_t>(r) * cols_ + c)]; }

  /// Bilinear height at (x, y) [m]; NaN outside the field.
  double height(double x, double y) const;

  /// Upward unit normal of the bilinear surface at (x, y); +z outside the field.
  Eigen::Vector3d normal(double x, double y) const;

  /// Material reflectivity of the node nearest to (x, y), in [0, 1]; 0 outside.
  double reflectivity(double x, double y) const;

  /// normal(x, y) and reflectivity(x, y) at once (the same values; x/res and y/res
  /// computed once).
  void surface(double x, double y, Eigen::Vector3d& normal, double& reflectivity) const;

  /// Highest of the four nodes of cell (r, c) (nodes r…r+1, c…c+1) [m]; no bounds check.
  double cell_max(int r, int c) const { return cell_max_[static_cast<size_t>(r) * (cols_ - 1) + c]; }

  /// Highest node of skip block (br, bc) [m], blocks of block_cells() × block_cells() cells.
  double block_max(int br, int bc) const { return block_max_[static_cast<size_t>(br) * block_cols_ + bc]; }
  int block_rows() const { return block_rows_; }  ///< number of skip-block rows
  int block_cols() const { return block_cols_; }  ///< number of skip-block columns

  /// Highest node of super-block (sr, sc) [m], each block_cells() × block_cells() blocks.
  double super_max(int sr, int sc) const { return super_max_[static_cast<size_t>(sr) * super_cols_ + sc]; }
  int super_rows() const { return super_rows_; }  ///< number of super-block rows
  int super_cols() const { return super_cols_; }  ///< number of super-block columns

  /// Bilinear height with (x, y) clamped into the field [m].
  double height_clamped(double x, double y) const;

  /// Side [m] of the squares of walk level 0 (cells), 1 (blocks) or 2 (super-blocks),
  /// and its reciprocal.
  double level_size(int level) const { return level_size_[level]; }
  double level_inv(int level) const { return level_inv_[level]; }

 private:
  int rows_, cols_;
  double res_;
  // Node (r, c)'s height at 2·(r·cols + c), its material right after it.
  std::vector<float> nodes_;
  int block_, block_rows_, block_cols_, super_rows_, super_cols_;
  std::vector<float> cell_max_, block_max_, super_max_;
  double level_size_[3], level_inv_[3];
  double min_h_, max_h_;
};

/// The first intersection of a ray with the terrain.
struct RayHit {
  bool hit = false;                                   ///< whether the ray met the surface
  double range_m = 0.0;                               ///< distance from the origin [m]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< hit point in the world frame [m]
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< upward surface normal there
  double reflectivity = 0.0;                          ///< material there, [0, 1]
};

/// Casts one ray into the height field.
///
/// The ray is clipped to the field's x–y rectangle and to the slab of heights it can hit,
/// walks the skip blocks it crosses (Amanatides–Woo), and inside every block it could
/// touch walks the cells; in a cell the bilinear surface along the ray is a quadratic in
/// the range, whose first root is the exact hit. Outside the field there is nothing to
/// hit. A ray whose origin lies below the surface hits where it enters the field's slab.
///
/// @param field        the terrain
/// @param origin       ray origin in the world frame [m]
/// @param direction    ray direction (normalised here; must be finite and non-zero)
/// @param max_range_m  farthest range searched [m]
/// @return the hit, or `hit == false`
RayHit cast_ray(const HeightField& field, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                double max_range_m);

/// Parameters of the beam (footprint and echo) model; see docs/simulator.md.
struct BeamParams {
  double cast_range_m = 8.3;                   ///< farthest range searched by a sub-ray [m]
  double divergence_rad = 0.25 * kPi / 180.0;  ///< full beam divergence angle [rad]
  double exit_diameter_m = 0.010;              ///< beam diameter at the front screen [m]
  int footprint_rays = 5;                      ///< sub-rays per beam: 1 (no footprint), 5 or 9
  double incidence_exponent = 0.3;             ///< γ in remission = material·cos(incidence)^γ
  double min_remission = 0.02;                 ///< weaker echoes than this (0…1) are "no echo"
  double mixed_gap_min_m = 0.05;               ///< depth gap above which a spot is a mixed pixel [m]
  double mixed_gap_saturation_m = 0.50;        ///< gap at which the reflectivity boost is full [m]
  double mixed_boost = 1.0;                    ///< strength of the mixed-pixel boost, [0, 1]
  double mixed_full_share = 0.10;              ///< weaker echo's energy share for the full boost, (0, 0.5]
};

/// Throws std::invalid_argument naming the first field of `p` that is out of range.
void validate(const BeamParams& p);

/// The echo of one beam.
struct BeamReturn {
  bool echo = false;       ///< an echo strong enough to be measured
  double range_m = 0.0;    ///< energy-weighted range of the spot [m] (noise-free)
  double remission = 0.0;  ///< reflectivity reading in [0, 1] of the device's full scale
  bool mixed = false;      ///< the spot straddles a depth edge (ground truth)
  double gap_m = 0.0;      ///< depth gap between the spot's two surfaces [m] (0 if not mixed)
};

/// Casts one beam with its footprint and combines the sub-ray echoes.
///
/// @param field      the terrain
/// @param origin     beam origin (the receiver) in the world frame [m]
/// @param direction  beam axis (normalised here)
/// @param spot_u     unit vector ⟂ direction, in the scan plane
/// @param spot_v     unit vector ⟂ direction and spot_u (the scan-plane normal)
/// @param params     footprint and echo parameters
BeamReturn cast_beam(const HeightField& field, const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& direction, const Eigen::Vector3d& spot_u,
                     const Eigen::Vector3d& spot_v, const BeamParams& params);

/// Noise-free echoes of a whole scan.
struct ScanReturns {
  std::vector<double> range_m;      ///< per beam [m]
  std::vector<double> remission;    ///< per beam, [0, 1]
  std::vector<double> gap_m;        ///< per beam [m]
  std::vector<std::uint8_t> echo;   ///< per beam, 1 = echo
  std::vector<std::uint8_t> mixed;  ///< per beam, 1 = mixed pixel
};

/// Casts every beam of a scan from the exact sensor pose (paper Eq. 11 geometry).
///
/// Beam i is fired with the robot at a pose interpolated linearly between `first` (beam 0)
/// and `last` (the final beam), yaw along the shorter arc, so that a scan taken while the
/// robot moves is skewed like the real one. Its origin and axis are those of the receiver
/// frame r: T_nb(pose_i)·T_br(mount) applied to the point 0 and the direction
/// (cos β, sin β, 0).
///
/// @param field         the terrain (world frame)
/// @param first         robot pose at the first beam (world frame)
/// @param last          robot pose at the last beam (world frame)
/// @param mount         LRF mounting geometry
/// @param bearings_rad  bearings β_i [rad]
/// @param params        footprint and echo parameters
ScanReturns cast_scan(const HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
                      const std::vector<double>& bearings_rad, const BeamParams& params);

/// The bearings of a scan with their cosines and sines, computed once for many scans.
struct ScanBearings {
  explicit ScanBearings(std::vector<double> bearings_rad);
  std::vector<double> rad, cos, sin;
};

/// cast_scan() with the bearings' cosines and sines computed beforehand (same results).
ScanReturns cast_scan(const HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
                      const ScanBearings& bearings, const BeamParams& params);

}  // namespace ptinav::sim

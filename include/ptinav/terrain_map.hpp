#pragma once
/// @file terrain_map.hpp
/// Stage 4 — the extended terrain map (paper §4.2, Eqs. 12–14; docs/terrain-map.md).
///
/// Two 2.5-D layers over the navigation frame n: elevation h [m] and certainty c (one
/// byte, 0 = never seen). Returns are registered one scan at a time: every kept return is
/// transformed by Eq. 11, bounded by the motion-continuity bound Δz_max (Eq. 12), and
/// updates its cell by Eq. 13 (certainty) and Eq. 14 (elevation). A certainty-assisted
/// filter (paper ref. [10]) then sets isolated low-certainty cells back to unseen.
///
/// Storage is a hash map of square tiles allocated on first touch, so memory grows with
/// the area seen, not with the bounding box of the run. See docs/terrain-map.md.

#include <cstdint>
#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "ptinav/frames.hpp"
#include "ptinav/sensor_model.hpp"

namespace ptinav {

/// Parameters of the extended terrain map and its certainty-assisted filter (docs/terrain-map.md).
struct TerrainMapParams {
  double cell_size_m = 0.08;     ///< side of a square cell [m] (paper: 80 × 80 mm)
  int certainty_increment = 3;   ///< a of Eq. 13 [count per consistent hit], 1 … 255
  double range_error_m = 0.032;  ///< δl of Eq. 12: maximum LMS 200 range error [m]
  int tile_size_cells = 64;      ///< side of a storage tile [cells]: a power of two ≤ 4096

  // Certainty-assisted filter (paper ref. [10]); the rule is in docs/terrain-map.md.
  bool filter_enabled = true;        ///< run the filter after every registered scan
  int filter_min_neighbours = 6;     ///< seen cells needed among the 8 neighbours, 1 … 8
  int filter_certainty_margin = 12;  ///< c + margin ≤ median neighbour certainty [count]
  double filter_height_m = 0.05;     ///< the cell stands above (below) every seen
                                     ///< neighbour by more than this [m]
};

/// Per-scan counts returned by TerrainMap::register_scan.
struct RegistrationStats {
  int returns_total = 0;       ///< returns in the scan
  int returns_masked = 0;      ///< dropped by keep_mask (segmenter/mixed-pixel filter)
  int returns_invalid = 0;     ///< non-finite or non-positive range, non-finite bearing,
                               ///< or a point too far away for the cell index range
  int returns_registered = 0;  ///< returns that updated a cell by Eqs. 13–14
  int consistent_hits = 0;     ///< registered returns whose Eq. 13 condition held
  int inconsistent_hits = 0;   ///< registered returns that violated Δz_max (c unchanged)
  int elevation_raises = 0;    ///< returns that raised h by Eq. 14 on a seen cell
  int new_cells = 0;           ///< cells seen for the first time (c was 0)
  int cells_changed = 0;       ///< distinct cells whose h or c changed, filter included
  int cells_removed = 0;       ///< cells set back to unseen by the certainty filter
  int tiles_allocated = 0;     ///< storage tiles created by this scan
};

/// Cell indices (i, j): cell (i, j) covers x ∈ [i·cs, (i+1)·cs), y ∈ [j·cs, (j+1)·cs).
struct CellIndex {
  int i = 0;  ///< index along the navigation x axis
  int j = 0;  ///< index along the navigation y axis
  bool operator==(const CellIndex& o) const { return i == o.i && j == o.j; }
  bool operator!=(const CellIndex& o) const { return !(*this == o); }
};

/// Every seen cell of the map, in parallel arrays (for plots and exports).
struct SeenCells {
  std::vector<int> i;                   ///< x index of each seen cell
  std::vector<int> j;                   ///< y index of each seen cell
  std::vector<double> elevation_m;      ///< h [m]
  std::vector<std::uint8_t> certainty;  ///< c, 1 … 255
};

/// Row-major grid of elevations [m]: element (r, c) is cell (i0 + c, j0 + r).
using ElevationGrid = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major grid of seen flags, laid out as ElevationGrid.
using SeenGrid = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Row-major grid of certainties, laid out as ElevationGrid.
using CertaintyGrid = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Per-return keep flags (true = register the return).
using KeepMask = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// The motion-continuity bound Δz_max of one return (Eq. 12 in the form of docs/terrain-map.md).
///
/// Δz_max = |Δs_lat·tan φ| + |Δs_fwd·tan(θ + α)| + |Δz_b| + |∂z/∂ψ·Δψ| + |∂z/∂θ·Δθ|
///          + |∂z/∂φ·Δφ| + |∂z/∂l|·δl,
/// with (Δs_fwd, Δs_lat) the displacement previous_pose → pose projected on the body x and
/// y axes of `pose`, Δz_b the change of z, the Δ-angles the smallest signed angle changes,
/// φ, θ and the partial derivatives of Eq. 11 evaluated at `pose` for this return.
///
/// @param pose           robot pose of the scan being registered
/// @param previous_pose  robot pose of the previous scan (t of Eq. 12; t+1 is `pose`)
/// @param mount          LRF mounting geometry (α = mount.tilt_rad)
/// @param range_m        range of the return [m]
/// @param bearing_rad    bearing of the return [rad]
/// @param range_error_m  δl [m]
/// @return Δz_max [m], ≥ 0
double motion_continuity_bound(const Pose& pose, const Pose& previous_pose, const MountParams& mount,
                               double range_m, double bearing_rad, double range_error_m);

/// Extended terrain map: elevation and certainty grids with on-demand tiles (docs/terrain-map.md).
class TerrainMap {
 public:
  /// Creates an empty map; throws std::invalid_argument for impossible parameters.
  explicit TerrainMap(const TerrainMapParams& params = TerrainMapParams());
  ~TerrainMap();
  TerrainMap(TerrainMap&&) noexcept;
  TerrainMap& operator=(TerrainMap&&) noexcept;
  TerrainMap(const TerrainMap&) = delete;
  TerrainMap& operator=(const TerrainMap&) = delete;

  /// The parameters the map was built with.
  const TerrainMapParams& params() const { return params_; }

  /// Registers one scan (Eqs. 11–14), then runs the certainty-assisted filter.
  ///
  /// Returns are registered in scan order; each is compared with its cell's current h
  /// and c, so a second return of the same scan in a cell sees the first one's update.
  /// Δz_max comes from the pose change previous_pose → pose (the paper's t → t+1).
  /// Invalid returns (non-finite, range ≤ 0, beyond the index range) are skipped and
  /// counted.
  ///
  /// @param pose           robot pose while the scan was taken
  /// @param previous_pose  robot pose of the previous registered scan (== pose for the
  ///                       first scan: then only the range term bounds Δz_max)
  /// @param mount          LRF mounting geometry
  /// @param ranges_m       n ranges [m]
  /// @param bearings_rad   n bearings [rad]
  /// @param keep_mask      n flags; false drops the return (segmenter / mixed-pixel filter)
  /// @return counts of what the scan did
  /// @throws std::invalid_argument on length mismatch or a non-finite pose
  RegistrationStats register_scan(const Pose& pose, const Pose& previous_pose, const MountParams& mount,
                                  const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                  const Eigen::Ref<const Eigen::VectorXd>& bearings_rad,
                                  const Eigen::Ref<const KeepMask>& keep_mask);

  /// register_scan with every return kept.
  RegistrationStats register_scan(const Pose& pose, const Pose& previous_pose, const MountParams& mount,
                                  const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                  const Eigen::Ref<const Eigen::VectorXd>& bearings_rad);

  /// Registers one point p_n of the navigation frame with a given Δz_max (Eqs. 13–14).
  /// The building block of register_scan; no filter runs. Non-finite input is ignored.
  /// @return true if the point was inside the index range and registered
  bool register_point(double x_m, double y_m, double z_m, double dz_max_m);

  /// Defers the certainty-assisted filter: register_scan then only collects the cells it
  /// touched, and filter_pending() judges them all at once. The navigation cycle filters
  /// once per cycle (7 scans) this way: consecutive scans touch mostly the same cells.
  /// Off by default; switching it off drops the pending cells.
  void set_filter_deferred(bool deferred);
  /// Runs the filter on every cell touched since the previous call (deferred mode).
  /// @return the number of cells set back to unseen
  int filter_pending();
  /// Runs the certainty-assisted filter on the given cells and their 8-neighbours.
  /// @return the number of cells set back to unseen
  int filter_cells(const std::vector<CellIndex>& cells);

  /// Cell containing (x, y) in n [m] (floor division, negative indices allowed).
  /// @throws std::out_of_range for non-finite or too distant coordinates
  CellIndex cell_of(double x_m, double y_m) const;
  /// Centre (x, y) of cell (i, j) in n [m].
  Eigen::Vector2d cell_center(int i, int j) const;
  /// Elevation h of cell (i, j) [m]; 0 for an unseen cell.
  double elevation_at(int i, int j) const;
  /// Certainty c of cell (i, j); 0 = unseen.
  std::uint8_t certainty_at(int i, int j) const;
  /// True if cell (i, j) has been seen (c > 0).
  bool seen(int i, int j) const { return certainty_at(i, j) != 0; }

  /// Copies the square window of `size_cells` (odd) cells centred on (center_i, center_j).
  ///
  /// Element [r, c] is cell (center_i − half + c, center_j − half + r), half =
  /// size_cells / 2: rows go with +y, columns with +x (docs/conventions.md). Unseen cells get
  /// elevation 0 and seen = false.
  /// @throws std::invalid_argument for an even or non-positive size or wrong out shapes
  void extract_window(int center_i, int center_j, int size_cells, Eigen::Ref<ElevationGrid> elevation,
                      Eigen::Ref<SeenGrid> seen) const;
  /// extract_window that also copies the certainty layer.
  void extract_window(int center_i, int center_j, int size_cells, Eigen::Ref<ElevationGrid> elevation,
                      Eigen::Ref<SeenGrid> seen, Eigen::Ref<CertaintyGrid> certainty) const;

  /// All seen cells, tile by tile.
  SeenCells seen_cells() const;
  /// Number of seen cells.
  std::size_t seen_cell_count() const;
  /// The smallest box of cells lo … hi (inclusive) that holds every seen cell.
  /// @return false when nothing has been seen
  bool seen_bounds(CellIndex* lo, CellIndex* hi) const;

  /// Distinct cells whose h or c changed in the last register_scan (filter removals
  /// included), sorted by (i, j).
  const std::vector<CellIndex>& last_changed_cells() const { return last_changed_; }
  /// Number of register_scan calls so far (the map's revision counter).
  std::uint64_t revision() const { return revision_; }
  /// Revision at which the tile holding cell (i, j) last changed; 0 if never allocated.
  std::uint64_t tile_revision(int i, int j) const;

  /// Storage tiles allocated.
  std::size_t tile_count() const;
  /// Bytes held by the map: tile payloads, tile headers and the hash table.
  std::size_t memory_bytes() const;
  /// Removes every cell and tile.
  void clear();

 private:
  struct Tile;
  struct Lookup;

  std::uint64_t key_of(int i, int j) const;  // hash key of the tile holding cell (i, j)
  std::size_t index_of(int i, int j) const;  // offset of cell (i, j) inside its tile
  Tile* tile_for_write(int i, int j, Lookup& cache, int* allocated);
  const Tile* tile_for_read(int i, int j, Lookup& cache) const;
  bool update_cell(int i, int j, double z, double dz_max, Lookup& cache, RegistrationStats* stats);
  bool filter_rejects(int i, int j, Lookup& cache) const;
  void extract_impl(int center_i, int center_j, int size_cells, Eigen::Ref<ElevationGrid> elevation,
                    Eigen::Ref<SeenGrid> seen, CertaintyGrid* certainty) const;

  TerrainMapParams params_;
  int shift_ = 0;  // log2(tile_size_cells)
  int mask_ = 0;   // tile_size_cells − 1
  std::unordered_map<std::uint64_t, std::unique_ptr<Tile>> tiles_;
  std::vector<CellIndex> last_changed_;
  std::vector<CellIndex> touched_;          // scratch: cells hit by the current scan
  std::vector<CellIndex> changed_;          // scratch: cells changed by the current scan
  std::vector<CellIndex> filter_scratch_;   // scratch: candidates of filter_cells
  std::vector<std::uint8_t> filter_marks_;  // scratch: neighbourhood bitmap of filter_cells
  std::vector<CellIndex> pending_filter_;   // touched cells awaiting a deferred filter
  bool filter_deferred_ = false;
  std::vector<double> bearing_cache_, bearing_cos_, bearing_sin_;  // bearings of the last scan
  std::uint64_t revision_ = 0;
};

}  // namespace ptinav

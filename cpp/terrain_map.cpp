#include "ptinav/terrain_map.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ptinav {

namespace {

// Cell indices are kept within ±2^30 so that i ± 1, tile arithmetic and window corners
// never overflow an int (2^30 cells of 8 cm are 86 000 km).
constexpr double kMaxIndex = 1073741824.0;

// Tile sides are powers of two: the tile of a cell is an arithmetic shift (floor division
// for negative indices too) and the offset inside the tile a mask.
int tile_of(int i, int shift) { return static_cast<int>(static_cast<std::int64_t>(i) >> shift); }
std::size_t offset_in_tile(int i, int mask) {
  return static_cast<std::size_t>(static_cast<unsigned>(i) & static_cast<unsigned>(mask));
}

std::uint64_t tile_key(int ti, int tj) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(ti)) << 32) |
         static_cast<std::uint64_t>(static_cast<std::uint32_t>(tj));
}

bool finite_pose(const Pose& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(p.roll) &&
         std::isfinite(p.pitch) && std::isfinite(p.yaw);
}

// Everything of Eqs. 11–12 that is constant over one scan, so that the per-return work is
// a few multiply-adds. The partials are those of height_partials() (sensor_model.hpp),
// with T_br computed once per scan instead of once per return.
class ScanGeometry {
 public:
  ScanGeometry(const Pose& pose, const Pose& previous, const MountParams& mount, double range_error_m)
      : range_error_m_(range_error_m) {
    r_nb_ = rotation_nb(pose);
    pos_ << pose.x, pose.y, pose.z;
    const Eigen::Isometry3d t_br = transform_br(mount);
    r_br_ = t_br.linear();
    t_br_ = t_br.translation();
    sr_ = std::sin(pose.roll);
    cr_ = std::cos(pose.roll);
    sp_ = std::sin(pose.pitch);
    cp_ = std::cos(pose.pitch);
    // Third row of Ry(θ)Rx(φ): z_n = z + row_z · p_b.
    row_z_ << -sp_, cp_ * sr_, cp_ * cr_;

    // Eq. 12 terms that do not depend on the return: the displacement t → t+1 along the
    // robot's own forward (body x) and lateral (body y) axes, and its change of height.
    const Eigen::Vector3d d(pose.x - previous.x, pose.y - previous.y, pose.z - previous.z);
    const double ds_fwd = r_nb_.col(0).dot(d);
    const double ds_lat = r_nb_.col(1).dot(d);
    base_m_ = std::abs(ds_lat * std::tan(pose.roll)) +
              std::abs(ds_fwd * std::tan(pose.pitch + mount.tilt_rad)) + std::abs(pose.z - previous.z);
    d_roll_ = angle_diff(pose.roll, previous.roll);
    d_pitch_ = angle_diff(pose.pitch, previous.pitch);
  }

  /// Point of the return in n (Eq. 11) and its Δz_max (Eq. 12); cb, sb: cos and sin of
  /// the bearing.
  void project(double range_m, double cb, double sb, Eigen::Vector3d* p_n, double* dz_max_m) const {
    const Eigen::Vector3d dir_b = r_br_.col(0) * cb + r_br_.col(1) * sb;  // ∂p_b/∂l
    const Eigen::Vector3d p_b = t_br_ + range_m * dir_b;
    *p_n = r_nb_ * p_b + pos_;
    const double dz_dl = row_z_.dot(dir_b);
    const double dz_droll = cp_ * cr_ * p_b.y() - cp_ * sr_ * p_b.z();
    const double dz_dpitch = -cp_ * p_b.x() - sp_ * sr_ * p_b.y() - sp_ * cr_ * p_b.z();
    // ∂z_n/∂ψ is exactly 0 (Rz leaves z unchanged), so the |∂z/∂ψ·Δψ| term vanishes.
    *dz_max_m = base_m_ + std::abs(dz_droll * d_roll_) + std::abs(dz_dpitch * d_pitch_) +
                std::abs(dz_dl) * range_error_m_;
  }

 private:
  Eigen::Matrix3d r_nb_;
  Eigen::Vector3d pos_;
  Eigen::Matrix3d r_br_;
  Eigen::Vector3d t_br_;
  Eigen::Vector3d row_z_;
  double sr_ = 0, cr_ = 1, sp_ = 0, cp_ = 1;
  double base_m_ = 0, d_roll_ = 0, d_pitch_ = 0;
  double range_error_m_ = 0;
};

void check_params(const TerrainMapParams& p) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("TerrainMapParams." + what); };
  if (!(std::isfinite(p.cell_size_m) && p.cell_size_m > 0.0)) fail("cell_size_m must be > 0");
  if (p.certainty_increment < 1 || p.certainty_increment > 255) {
    fail("certainty_increment must be in 1 … 255");
  }
  if (!(std::isfinite(p.range_error_m) && p.range_error_m >= 0.0)) {
    fail("range_error_m must be >= 0");
  }
  if (p.tile_size_cells < 1 || p.tile_size_cells > 4096 ||
      (p.tile_size_cells & (p.tile_size_cells - 1)) != 0) {
    fail("tile_size_cells must be a power of two in 1 … 4096");
  }
  if (p.filter_min_neighbours < 1 || p.filter_min_neighbours > 8) {
    fail("filter_min_neighbours must be in 1 … 8");
  }
  if (p.filter_certainty_margin < 0 || p.filter_certainty_margin > 255) {
    fail("filter_certainty_margin must be in 0 … 255");
  }
  if (!(std::isfinite(p.filter_height_m) && p.filter_height_m >= 0.0)) {
    fail("filter_height_m must be >= 0");
  }
}

}  // namespace

double motion_continuity_bound(const Pose& pose, const Pose& previous_pose, const MountParams& mount,
                               double range_m, double bearing_rad, double range_error_m) {
  const ScanGeometry g(pose, previous_pose, mount, range_error_m);
  Eigen::Vector3d p;
  double dz = 0.0;
  g.project(range_m, std::cos(bearing_rad), std::sin(bearing_rad), &p, &dz);
  return dz;
}

// One square tile of tile_size_cells²; cell (li, lj) of the tile is element lj·N + li,
// so a tile row runs along +x, as in the windows.
struct TerrainMap::Tile {
  explicit Tile(int n) : h(static_cast<std::size_t>(n) * n, 0.0f), c(h.size(), 0) {}
  std::vector<float> h;         // elevation [m]
  std::vector<std::uint8_t> c;  // certainty, 0 = unseen
  std::uint64_t revision = 0;   // TerrainMap::revision() at the last change
  int seen = 0;                 // cells with c > 0
};

// One-entry tile cache: consecutive returns and neighbour look-ups mostly stay in a tile.
struct TerrainMap::Lookup {
  std::uint64_t key = 0;
  Tile* tile = nullptr;
  bool valid = false;
};

TerrainMap::TerrainMap(const TerrainMapParams& params) : params_(params) {
  check_params(params_);
  while ((1 << shift_) < params_.tile_size_cells) ++shift_;
  mask_ = params_.tile_size_cells - 1;
}

std::uint64_t TerrainMap::key_of(int i, int j) const {
  return tile_key(tile_of(i, shift_), tile_of(j, shift_));
}

std::size_t TerrainMap::index_of(int i, int j) const {
  return (offset_in_tile(j, mask_) << shift_) + offset_in_tile(i, mask_);
}
TerrainMap::~TerrainMap() = default;
TerrainMap::TerrainMap(TerrainMap&&) noexcept = default;
TerrainMap& TerrainMap::operator=(TerrainMap&&) noexcept = default;

TerrainMap::Tile* TerrainMap::tile_for_write(int i, int j, Lookup& cache, int* allocated) {
  const std::uint64_t key = key_of(i, j);
  if (cache.valid && cache.key == key && cache.tile != nullptr) return cache.tile;
  auto it = tiles_.find(key);
  if (it == tiles_.end()) {
    it = tiles_.emplace(key, std::make_unique<Tile>(params_.tile_size_cells)).first;
    if (allocated != nullptr) ++*allocated;
  }
  cache = Lookup{key, it->second.get(), true};
  return cache.tile;
}

const TerrainMap::Tile* TerrainMap::tile_for_read(int i, int j, Lookup& cache) const {
  const std::uint64_t key = key_of(i, j);
  if (cache.valid && cache.key == key) return cache.tile;
  const auto it = tiles_.find(key);
  cache = Lookup{key, it == tiles_.end() ? nullptr : it->second.get(), true};
  return cache.tile;
}

bool TerrainMap::update_cell(int i, int j, double z, double dz_max, Lookup& cache, RegistrationStats* stats) {
  int allocated = 0;
  Tile* t = tile_for_write(i, j, cache, &allocated);
  const std::size_t k = index_of(i, j);
  const int c_old = t->c[k];
  const float h_old = t->h[k];
  // The layer stores float: compare in that precision, so a repeat of the same z is
  // consistent even with Δz_max = 0.
  const float zf = static_cast<float>(z);
  int c_new = c_old;
  float h_new = h_old;
  bool consistent = false;
  if (c_old == 0) {
    // Eq. 13 / Eq. 14 for an unseen cell: it takes the first z and certainty a.
    consistent = true;
    c_new = std::min(255, params_.certainty_increment);
    h_new = zf;
    ++t->seen;
  } else {
    // Eq. 13: the motion-continuity constraint against the value before the update.
    consistent = std::abs(static_cast<double>(zf) - static_cast<double>(h_old)) <= dz_max;
    if (consistent) c_new = std::min(255, c_old + params_.certainty_increment);
    // Eq. 14: the cell keeps the highest z seen, whatever Eq. 13 decided.
    if (zf > h_old) h_new = zf;
  }
  const bool changed = c_new != c_old || h_new != h_old;
  t->c[k] = static_cast<std::uint8_t>(c_new);
  t->h[k] = h_new;
  if (changed) t->revision = revision_;
  if (stats != nullptr) {
    stats->tiles_allocated += allocated;
    ++stats->returns_registered;
    if (consistent) ++stats->consistent_hits;
    else ++stats->inconsistent_hits;
    if (c_old == 0) ++stats->new_cells;
    else if (h_new > h_old) ++stats->elevation_raises;
  }
  return changed;
}

bool TerrainMap::register_point(double x_m, double y_m, double z_m, double dz_max_m) {
  if (!std::isfinite(x_m) || !std::isfinite(y_m) || !std::isfinite(z_m) || std::isnan(dz_max_m)) {
    return false;
  }
  const double fi = std::floor(x_m / params_.cell_size_m);
  const double fj = std::floor(y_m / params_.cell_size_m);
  if (!(std::abs(fi) <= kMaxIndex && std::abs(fj) <= kMaxIndex)) return false;
  Lookup cache;
  update_cell(static_cast<int>(fi), static_cast<int>(fj), z_m, dz_max_m, cache, nullptr);
  return true;
}

RegistrationStats TerrainMap::register_scan(const Pose& pose, const Pose& previous_pose,
                                            const MountParams& mount,
                                            const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                            const Eigen::Ref<const Eigen::VectorXd>& bearings_rad,
                                            const Eigen::Ref<const KeepMask>& keep_mask) {
  if (ranges_m.size() != bearings_rad.size() || ranges_m.size() != keep_mask.size()) {
    throw std::invalid_argument("TerrainMap::register_scan: ranges, bearings and keep_mask differ in length");
  }
  if (!finite_pose(pose) || !finite_pose(previous_pose)) {
    throw std::invalid_argument("TerrainMap::register_scan: pose or previous_pose is not finite");
  }
  ++revision_;
  RegistrationStats stats;
  stats.returns_total = static_cast<int>(ranges_m.size());
  touched_.clear();
  changed_.clear();

  const ScanGeometry geometry(pose, previous_pose, mount, params_.range_error_m);
  // A scanner's bearings are the same every scan: their cos and sin are kept.
  if (bearing_cache_.size() != static_cast<std::size_t>(bearings_rad.size()) ||
      !std::equal(bearing_cache_.begin(), bearing_cache_.end(), bearings_rad.data())) {
    bearing_cache_.assign(bearings_rad.data(), bearings_rad.data() + bearings_rad.size());
    bearing_cos_.resize(bearing_cache_.size());
    bearing_sin_.resize(bearing_cache_.size());
    for (std::size_t k = 0; k < bearing_cache_.size(); ++k) {
      bearing_cos_[k] = std::cos(bearing_cache_[k]);
      bearing_sin_[k] = std::sin(bearing_cache_[k]);
    }
  }
  const double inv_cs = 1.0 / params_.cell_size_m;
  Lookup cache;
  for (Eigen::Index k = 0; k < ranges_m.size(); ++k) {
    if (!keep_mask[k]) {
      ++stats.returns_masked;
      continue;
    }
    const double l = ranges_m[k], beta = bearings_rad[k];
    if (!(std::isfinite(l) && l > 0.0 && std::isfinite(beta))) {
      ++stats.returns_invalid;
      continue;
    }
    Eigen::Vector3d p;
    double dz_max = 0.0;
    geometry.project(l, bearing_cos_[k], bearing_sin_[k], &p, &dz_max);
    const double fi = std::floor(p.x() * inv_cs), fj = std::floor(p.y() * inv_cs);
    if (!(std::abs(fi) <= kMaxIndex && std::abs(fj) <= kMaxIndex && std::isfinite(p.z()) &&
          std::isfinite(dz_max))) {
      ++stats.returns_invalid;
      continue;
    }
    const CellIndex cell{static_cast<int>(fi), static_cast<int>(fj)};
    const bool changed = update_cell(cell.i, cell.j, p.z(), dz_max, cache, &stats);
    // Neighbouring returns mostly share a cell: drop the obvious repeats here, the rest
    // after sorting.
    if (touched_.empty() || touched_.back() != cell) touched_.push_back(cell);
    if (changed && (changed_.empty() || changed_.back() != cell)) changed_.push_back(cell);
  }

  auto by_ij = [](const CellIndex& a, const CellIndex& b) { return a.i != b.i ? a.i < b.i : a.j < b.j; };
  if (params_.filter_enabled && filter_deferred_) {
    // filter_pending() drops the repeats itself.
    pending_filter_.insert(pending_filter_.end(), touched_.begin(), touched_.end());
  } else if (params_.filter_enabled) {
    std::sort(touched_.begin(), touched_.end(), by_ij);
    touched_.erase(std::unique(touched_.begin(), touched_.end()), touched_.end());
    stats.cells_removed = filter_cells(touched_);
  }

  std::sort(changed_.begin(), changed_.end(), by_ij);
  changed_.erase(std::unique(changed_.begin(), changed_.end()), changed_.end());
  last_changed_.assign(changed_.begin(), changed_.end());
  stats.cells_changed = static_cast<int>(last_changed_.size());
  return stats;
}

RegistrationStats TerrainMap::register_scan(const Pose& pose, const Pose& previous_pose,
                                            const MountParams& mount,
                                            const Eigen::Ref<const Eigen::VectorXd>& ranges_m,
                                            const Eigen::Ref<const Eigen::VectorXd>& bearings_rad) {
  const KeepMask all = KeepMask::Constant(ranges_m.size(), true);
  return register_scan(pose, previous_pose, mount, ranges_m, bearings_rad, all);
}

// The certainty-assisted filter (paper §4.2 and ref. [10]; thresholds in
// docs/terrain-map.md). A seen cell is noise when
//   (1) at least filter_min_neighbours of its 8 neighbours are seen,
//   (2) it stands out from every seen neighbour: h − h_n > dz for all of them (a spike),
//       or h_n − h > dz for all of them (a pit), and
//   (3) its certainty is low compared with them: c + margin ≤ lower median of their c.
// Real structure at least two cells wide always has a neighbour at its own height, so
// (2) never holds on a curb edge, a ramp or a box; a cell at the frontier of the seen area
// fails (1).
bool TerrainMap::filter_rejects(int i, int j, Lookup& cache) const {
  const int n = params_.tile_size_cells;
  const int li = static_cast<int>(offset_in_tile(i, mask_));
  const int lj = static_cast<int>(offset_in_tile(j, mask_));
  const Tile* centre = tile_for_read(i, j, cache);
  if (centre == nullptr) return false;
  const std::size_t k0 = index_of(i, j);
  const int c0 = centre->c[k0];
  if (c0 == 0) return false;
  const float h0 = centre->h[k0];
  // The 3 × 3 block mostly lies inside one tile: then the neighbours are plain offsets.
  const bool interior = li >= 1 && li <= n - 2 && lj >= 1 && lj <= n - 2;
  auto read = [&](int di, int dj, float* h) -> int {
    if (interior) {
      const std::size_t k = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(k0) + dj * n + di);
      *h = centre->h[k];
      return centre->c[k];
    }
    const Tile* t = tile_for_read(i + di, j + dj, cache);
    if (t == nullptr) return 0;
    const std::size_t k = index_of(i + di, j + dj);
    *h = t->h[k];
    return t->c[k];
  };
  const double dz = params_.filter_height_m;
  bool spike = true, pit = true;
  int certainties[8];
  int seen = 0;
  for (int dj = -1; dj <= 1; ++dj) {
    for (int di = -1; di <= 1; ++di) {
      if (di == 0 && dj == 0) continue;
      float hn = 0.0f;
      const int cn = read(di, dj, &hn);
      if (cn == 0) continue;
      spike = spike && (static_cast<double>(h0) - hn > dz);
      pit = pit && (static_cast<double>(hn) - h0 > dz);
      if (!spike && !pit) return false;
      certainties[seen++] = cn;
    }
  }
  if (seen < params_.filter_min_neighbours) return false;
  int* mid = certainties + (seen - 1) / 2;
  std::nth_element(certainties, mid, certainties + seen);
  return c0 + params_.filter_certainty_margin <= *mid;
}

void TerrainMap::set_filter_deferred(bool deferred) {
  filter_deferred_ = deferred;
  if (!deferred) pending_filter_.clear();
}

int TerrainMap::filter_pending() {
  if (pending_filter_.empty()) return 0;
  const int removed = filter_cells(pending_filter_);
  pending_filter_.clear();
  return removed;
}

int TerrainMap::filter_cells(const std::vector<CellIndex>& cells) {
  // The cells and their 8-neighbours, each judged once (neighbouring cells share most of
  // their neighbourhoods). Decide on the map as it stands, then remove: the outcome does
  // not depend on the order of the cells.
  std::vector<CellIndex>& candidates = filter_scratch_;
  candidates.clear();
  if (cells.empty()) return 0;
  long long i0 = cells.front().i, i1 = i0, j0 = cells.front().j, j1 = j0;
  for (const CellIndex& c : cells) {
    i0 = std::min<long long>(i0, c.i);
    i1 = std::max<long long>(i1, c.i);
    j0 = std::min<long long>(j0, c.j);
    j1 = std::max<long long>(j1, c.j);
  }
  const long long w = i1 - i0 + 3, h = j1 - j0 + 3;  // bounding box grown by one cell
  auto in_range = [](long long ci, long long cj) {
    return std::abs(static_cast<double>(ci)) <= kMaxIndex && std::abs(static_cast<double>(cj)) <= kMaxIndex;
  };
  if (w * h <= 64 * static_cast<long long>(cells.size()) + 4096) {
    // Compact set (a scan line, a cycle's scans): mark the neighbourhoods in a bitmap of
    // the bounding box, then visit it row by row, which also keeps tile look-ups local.
    std::vector<std::uint8_t>& mark = filter_marks_;
    mark.assign(static_cast<std::size_t>(w * h), 0);
    for (const CellIndex& c : cells) {
      const long long ci = c.i - i0 + 1, cj = c.j - j0 + 1;
      for (long long dj = -1; dj <= 1; ++dj) {
        std::uint8_t* row = mark.data() + (cj + dj) * w + ci;
        row[-1] = row[0] = row[1] = 1;
      }
    }
    for (long long r = 0; r < h; ++r) {
      for (long long c = 0; c < w; ++c) {
        const long long ci = i0 - 1 + c, cj = j0 - 1 + r;
        if (mark[static_cast<std::size_t>(r * w + c)] && in_range(ci, cj)) {
          candidates.push_back(CellIndex{static_cast<int>(ci), static_cast<int>(cj)});
        }
      }
    }
  } else {
    // Scattered cells: collect the neighbourhoods and drop repeats by sorting.
    candidates.reserve(cells.size() * 9);
    for (const CellIndex& cell : cells) {
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const long long ci = static_cast<long long>(cell.i) + di;
          const long long cj = static_cast<long long>(cell.j) + dj;
          if (in_range(ci, cj)) {
            candidates.push_back(CellIndex{static_cast<int>(ci), static_cast<int>(cj)});
          }
        }
      }
    }
    std::sort(candidates.begin(), candidates.end(),
              [](const CellIndex& a, const CellIndex& b) { return a.j != b.j ? a.j < b.j : a.i < b.i; });
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  }
  std::vector<CellIndex> removals;
  Lookup cache;
  for (const CellIndex& cell : candidates) {
    if (filter_rejects(cell.i, cell.j, cache)) removals.push_back(cell);
  }
  std::sort(removals.begin(), removals.end(),
            [](const CellIndex& a, const CellIndex& b) { return a.i != b.i ? a.i < b.i : a.j < b.j; });
  removals.erase(std::unique(removals.begin(), removals.end()), removals.end());
  Lookup wcache;
  for (const CellIndex& cell : removals) {
    Tile* t = tile_for_write(cell.i, cell.j, wcache, nullptr);
    const std::size_t k = index_of(cell.i, cell.j);
    t->c[k] = 0;
    t->h[k] = 0.0f;
    --t->seen;
    t->revision = revision_;
    changed_.push_back(cell);
  }
  return static_cast<int>(removals.size());
}

CellIndex TerrainMap::cell_of(double x_m, double y_m) const {
  const double fi = std::floor(x_m / params_.cell_size_m);
  const double fj = std::floor(y_m / params_.cell_size_m);
  if (!(std::abs(fi) <= kMaxIndex && std::abs(fj) <= kMaxIndex)) {
    throw std::out_of_range("TerrainMap::cell_of: coordinates not finite or too far away");
  }
  return CellIndex{static_cast<int>(fi), static_cast<int>(fj)};
}

Eigen::Vector2d TerrainMap::cell_center(int i, int j) const {
  return Eigen::Vector2d((i + 0.5) * params_.cell_size_m, (j + 0.5) * params_.cell_size_m);
}

double TerrainMap::elevation_at(int i, int j) const {
  Lookup cache;
  const Tile* t = tile_for_read(i, j, cache);
  if (t == nullptr) return 0.0;
  const std::size_t k = index_of(i, j);
  return t->c[k] == 0 ? 0.0 : static_cast<double>(t->h[k]);
}

std::uint8_t TerrainMap::certainty_at(int i, int j) const {
  Lookup cache;
  const Tile* t = tile_for_read(i, j, cache);
  if (t == nullptr) return 0;
  const std::size_t k = index_of(i, j);
  return t->c[k];
}

void TerrainMap::extract_window(int center_i, int center_j, int size_cells,
                                Eigen::Ref<ElevationGrid> elevation, Eigen::Ref<SeenGrid> seen) const {
  extract_impl(center_i, center_j, size_cells, elevation, seen, nullptr);
}

void TerrainMap::extract_window(int center_i, int center_j, int size_cells,
                                Eigen::Ref<ElevationGrid> elevation, Eigen::Ref<SeenGrid> seen,
                                Eigen::Ref<CertaintyGrid> certainty) const {
  if (certainty.rows() != size_cells || certainty.cols() != size_cells) {
    throw std::invalid_argument("TerrainMap::extract_window: certainty must be size × size");
  }
  CertaintyGrid tmp(size_cells, size_cells);
  extract_impl(center_i, center_j, size_cells, elevation, seen, &tmp);
  certainty = tmp;
}

void TerrainMap::extract_impl(int center_i, int center_j, int size_cells, Eigen::Ref<ElevationGrid> elevation,
                              Eigen::Ref<SeenGrid> seen, CertaintyGrid* certainty) const {
  if (size_cells <= 0 || size_cells % 2 == 0 || size_cells > 65535) {
    throw std::invalid_argument("TerrainMap::extract_window: size_cells must be odd, 1 … 65535");
  }
  if (elevation.rows() != size_cells || elevation.cols() != size_cells || seen.rows() != size_cells ||
      seen.cols() != size_cells) {
    throw std::invalid_argument("TerrainMap::extract_window: outputs must be size × size");
  }
  if (std::abs(static_cast<double>(center_i)) > kMaxIndex ||
      std::abs(static_cast<double>(center_j)) > kMaxIndex) {
    throw std::invalid_argument("TerrainMap::extract_window: centre beyond the index range");
  }
  elevation.setZero();
  seen.setConstant(false);
  if (certainty != nullptr) certainty->setZero();
  const int half = size_cells / 2;
  const int i0 = center_i - half, j0 = center_j - half;
  const int i1 = i0 + size_cells, j1 = j0 + size_cells;  // exclusive
  const int n = params_.tile_size_cells;
  // Tile by tile: one hash look-up per tile, then contiguous rows.
  for (int tj = tile_of(j0, shift_); tj <= tile_of(j1 - 1, shift_); ++tj) {
    for (int ti = tile_of(i0, shift_); ti <= tile_of(i1 - 1, shift_); ++ti) {
      const auto it = tiles_.find(tile_key(ti, tj));
      if (it == tiles_.end() || it->second->seen == 0) continue;
      const Tile& t = *it->second;
      const int ja = std::max(j0, tj * n), jb = std::min(j1, (tj + 1) * n);
      const int ia = std::max(i0, ti * n), ib = std::min(i1, (ti + 1) * n);
      for (int j = ja; j < jb; ++j) {
        const std::size_t row = static_cast<std::size_t>(j - tj * n) * n;
        for (int i = ia; i < ib; ++i) {
          const std::size_t k = row + static_cast<std::size_t>(i - ti * n);
          const std::uint8_t c = t.c[k];
          if (c == 0) continue;
          elevation(j - j0, i - i0) = t.h[k];
          seen(j - j0, i - i0) = true;
          if (certainty != nullptr) (*certainty)(j - j0, i - i0) = c;
        }
      }
    }
  }
}

SeenCells TerrainMap::seen_cells() const {
  std::vector<std::uint64_t> keys;
  keys.reserve(tiles_.size());
  for (const auto& kv : tiles_) keys.push_back(kv.first);
  // Tiles in a fixed order (by tile x index, then y), so exports are reproducible.
  std::sort(keys.begin(), keys.end(), [](std::uint64_t a, std::uint64_t b) {
    const auto ax = static_cast<std::int32_t>(a >> 32), bx = static_cast<std::int32_t>(b >> 32);
    const auto ay = static_cast<std::int32_t>(a & 0xffffffffu);
    const auto by = static_cast<std::int32_t>(b & 0xffffffffu);
    return ax != bx ? ax < bx : ay < by;
  });
  SeenCells out;
  const std::size_t total = seen_cell_count();
  out.i.reserve(total);
  out.j.reserve(total);
  out.elevation_m.reserve(total);
  out.certainty.reserve(total);
  const int n = params_.tile_size_cells;
  for (const std::uint64_t key : keys) {
    const Tile& t = *tiles_.at(key);
    if (t.seen == 0) continue;
    const int ti = static_cast<std::int32_t>(key >> 32);
    const int tj = static_cast<std::int32_t>(key & 0xffffffffu);
    for (int lj = 0; lj < n; ++lj) {
      for (int li = 0; li < n; ++li) {
        const std::size_t k = static_cast<std::size_t>(lj) * n + li;
        if (t.c[k] == 0) continue;
        out.i.push_back(ti * n + li);
        out.j.push_back(tj * n + lj);
        out.elevation_m.push_back(t.h[k]);
        out.certainty.push_back(t.c[k]);
      }
    }
  }
  return out;
}

std::size_t TerrainMap::seen_cell_count() const {
  std::size_t total = 0;
  for (const auto& kv : tiles_) total += static_cast<std::size_t>(kv.second->seen);
  return total;
}

bool TerrainMap::seen_bounds(CellIndex* lo, CellIndex* hi) const {
  bool any = false;
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
  const int n = params_.tile_size_cells;
  for (const auto& kv : tiles_) {
    const Tile& t = *kv.second;
    if (t.seen == 0) continue;
    const int ti = static_cast<std::int32_t>(kv.first >> 32);
    const int tj = static_cast<std::int32_t>(kv.first & 0xffffffffu);
    // The tile's own bounds, cell by cell.
    int a0 = n, a1 = -1, b0 = n, b1 = -1;
    for (int b = 0; b < n; ++b) {
      const std::uint8_t* row = &t.c[static_cast<std::size_t>(b) * n];
      for (int a = 0; a < n; ++a) {
        if (row[a] == 0) continue;
        a0 = std::min(a0, a);
        a1 = std::max(a1, a);
        b0 = std::min(b0, b);
        b1 = std::max(b1, b);
      }
    }
    if (a1 < 0) continue;
    const int ci0 = ti * n + a0, ci1 = ti * n + a1, cj0 = tj * n + b0, cj1 = tj * n + b1;
    if (!any) {
      i0 = ci0, i1 = ci1, j0 = cj0, j1 = cj1;
      any = true;
    } else {
      i0 = std::min(i0, ci0), i1 = std::max(i1, ci1), j0 = std::min(j0, cj0), j1 = std::max(j1, cj1);
    }
  }
  if (!any) return false;
  if (lo != nullptr) *lo = CellIndex{i0, j0};
  if (hi != nullptr) *hi = CellIndex{i1, j1};
  return true;
}

std::uint64_t TerrainMap::tile_revision(int i, int j) const {
  Lookup cache;
  const Tile* t = tile_for_read(i, j, cache);
  return t == nullptr ? 0 : t->revision;
}

std::size_t TerrainMap::tile_count() const { return tiles_.size(); }

std::size_t TerrainMap::memory_bytes() const {
  const std::size_t cells =
      static_cast<std::size_t>(params_.tile_size_cells) * static_cast<std::size_t>(params_.tile_size_cells);
  const std::size_t per_tile = sizeof(Tile) + cells * (sizeof(float) + sizeof(std::uint8_t));
  // A hash node holds the key, the pointer and the next-node link.
  const std::size_t per_node = sizeof(std::uint64_t) + 2 * sizeof(void*);
  return sizeof(*this) + tiles_.size() * (per_tile + per_node) + tiles_.bucket_count() * sizeof(void*) +
         (last_changed_.capacity() + touched_.capacity() + changed_.capacity()) * sizeof(CellIndex);
}

void TerrainMap::clear() {
  tiles_.clear();
  last_changed_.clear();
  touched_.clear();
  changed_.clear();
  pending_filter_.clear();
}

}  // namespace ptinav

// Stage 4 of the private module ptinav._core: the extended terrain map (Eqs. 12–14 and the
// certainty-assisted filter). The public face is ptinav/core/terrain_map.py.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <vector>

#include "bindings.hpp"
#include "ptinav/terrain_map.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

namespace {

// (n, 2) int32 array of cell indices.
py::array_t<std::int32_t> cells_to_array(const std::vector<CellIndex>& cells) {
  py::array_t<std::int32_t> out({static_cast<py::ssize_t>(cells.size()), py::ssize_t{2}});
  auto a = out.mutable_unchecked<2>();
  for (std::size_t k = 0; k < cells.size(); ++k) {
    a(static_cast<py::ssize_t>(k), 0) = cells[k].i;
    a(static_cast<py::ssize_t>(k), 1) = cells[k].j;
  }
  return out;
}

template <typename T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

}  // namespace

void define_terrain_map(py::module_& m) {
  py::class_<TerrainMapParams>(m, "_TerrainMapParams")
      .def(py::init<>())
      .def_readwrite("cell_size_m", &TerrainMapParams::cell_size_m)
      .def_readwrite("certainty_increment", &TerrainMapParams::certainty_increment)
      .def_readwrite("range_error_m", &TerrainMapParams::range_error_m)
      .def_readwrite("tile_size_cells", &TerrainMapParams::tile_size_cells)
      .def_readwrite("filter_enabled", &TerrainMapParams::filter_enabled)
      .def_readwrite("filter_min_neighbours", &TerrainMapParams::filter_min_neighbours)
      .def_readwrite("filter_certainty_margin", &TerrainMapParams::filter_certainty_margin)
      .def_readwrite("filter_height_m", &TerrainMapParams::filter_height_m);

  py::class_<RegistrationStats>(m, "_RegistrationStats")
      .def_readonly("returns_total", &RegistrationStats::returns_total)
      .def_readonly("returns_masked", &RegistrationStats::returns_masked)
      .def_readonly("returns_invalid", &RegistrationStats::returns_invalid)
      .def_readonly("returns_registered", &RegistrationStats::returns_registered)
      .def_readonly("consistent_hits", &RegistrationStats::consistent_hits)
      .def_readonly("inconsistent_hits", &RegistrationStats::inconsistent_hits)
      .def_readonly("elevation_raises", &RegistrationStats::elevation_raises)
      .def_readonly("new_cells", &RegistrationStats::new_cells)
      .def_readonly("cells_changed", &RegistrationStats::cells_changed)
      .def_readonly("cells_removed", &RegistrationStats::cells_removed)
      .def_readonly("tiles_allocated", &RegistrationStats::tiles_allocated);

  m.def("motion_continuity_bound", &motion_continuity_bound, py::arg("pose"), py::arg("previous_pose"),
        py::arg("mount"), py::arg("range"), py::arg("bearing"), py::arg("range_error"),
        "Eq. 12: Δz_max [m] of one return for the pose change.");

  py::class_<TerrainMap>(m, "_TerrainMap")
      .def(py::init<const TerrainMapParams&>(), py::arg("params"))
      .def(
          "register_scan",
          [](TerrainMap& self, const Pose& pose, const Pose& previous, const MountParams& mount,
             const Eigen::Ref<const Eigen::VectorXd>& ranges,
             const Eigen::Ref<const Eigen::VectorXd>& bearings, const Eigen::Ref<const KeepMask>& keep) {
            py::gil_scoped_release release;
            return self.register_scan(pose, previous, mount, ranges, bearings, keep);
          },
          py::arg("pose"), py::arg("previous_pose"), py::arg("mount"), py::arg("ranges"), py::arg("bearings"),
          py::arg("keep"), "Eqs. 11-14 and the certainty filter for one scan; returns _RegistrationStats.")
      .def("register_point", &TerrainMap::register_point, py::arg("x"), py::arg("y"), py::arg("z"),
           py::arg("dz_max"), "Eqs. 13-14 for one point in n [m].")
      .def(
          "filter_cells",
          [](TerrainMap& self,
             const Eigen::Ref<const Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor>>& cells) {
            std::vector<CellIndex> v(static_cast<std::size_t>(cells.rows()));
            for (Eigen::Index k = 0; k < cells.rows(); ++k) v[k] = CellIndex{cells(k, 0), cells(k, 1)};
            return self.filter_cells(v);
          },
          py::arg("cells"), "Certainty filter on (n, 2) cells and their neighbours.")
      .def(
          "cell_of",
          [](const TerrainMap& self, double x, double y) {
            const CellIndex c = self.cell_of(x, y);
            return py::make_tuple(c.i, c.j);
          },
          py::arg("x"), py::arg("y"))
      .def(
          "cell_center",
          [](const TerrainMap& self, int i, int j) {
            const Eigen::Vector2d c = self.cell_center(i, j);
            return py::make_tuple(c.x(), c.y());
          },
          py::arg("i"), py::arg("j"))
      .def("elevation_at", &TerrainMap::elevation_at, py::arg("i"), py::arg("j"))
      .def(
          "certainty_at", [](const TerrainMap& self, int i, int j) { return int(self.certainty_at(i, j)); },
          py::arg("i"), py::arg("j"))
      .def(
          "extract_window",
          [](const TerrainMap& self, int ci, int cj, int size) {
            ElevationGrid h(size, size);
            SeenGrid seen(size, size);
            CertaintyGrid c(size, size);
            {
              py::gil_scoped_release release;
              self.extract_window(ci, cj, size, h, seen, c);
            }
            return py::make_tuple(h, seen, c);
          },
          py::arg("center_i"), py::arg("center_j"), py::arg("size"),
          "(elevation, seen, certainty): element [r, c] is cell (ci - half + c, cj - half + r).")
      .def("seen_cells",
           [](const TerrainMap& self) {
             const SeenCells s = self.seen_cells();
             return py::make_tuple(to_array(s.i), to_array(s.j), to_array(s.elevation_m),
                                   to_array(s.certainty));
           })
      .def("seen_cell_count", &TerrainMap::seen_cell_count)
      .def("last_changed_cells",
           [](const TerrainMap& self) { return cells_to_array(self.last_changed_cells()); })
      .def("revision", &TerrainMap::revision)
      .def("tile_revision", &TerrainMap::tile_revision, py::arg("i"), py::arg("j"))
      .def("tile_count", &TerrainMap::tile_count)
      .def("memory_bytes", &TerrainMap::memory_bytes)
      .def("clear", &TerrainMap::clear);
}

}  // namespace ptinav::bindings

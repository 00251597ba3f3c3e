// The simulator's private entry points: the height field and the LMS 200 beam caster
// (include/ptinav/sim/raycast.hpp). The public face is python/ptinav/sim/.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>

#include "bindings.hpp"
#include "ptinav/sensor_model.hpp"
#include "ptinav/sim/lms200.hpp"
#include "ptinav/sim/p3dx_contact.hpp"
#include "ptinav/sim/raycast.hpp"

namespace py = pybind11;

namespace ptinav::bindings {

namespace {

using FloatGrid = py::array_t<float, py::array::c_style | py::array::forcecast>;

std::vector<float> grid_values(const FloatGrid& a, const char* name, py::ssize_t rows, py::ssize_t cols) {
  if (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols) {
    throw std::invalid_argument(std::string(name) + ": expected a (rows, cols) array");
  }
  return std::vector<float>(a.data(), a.data() + a.size());
}

template <typename T>
py::array_t<T> to_numpy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

using DoubleVec = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::vector<double> vec_values(const DoubleVec& a, const char* name) {
  if (a.ndim() != 1) throw std::invalid_argument(std::string(name) + ": expected a 1-D array");
  return std::vector<double>(a.data(), a.data() + a.size());
}

py::tuple contact_tuple(const sim::ContactState& s) {
  return py::make_tuple(static_cast<int>(s.problem), s.wheel, s.step_up, s.touch_x, s.touch_y, s.z, s.roll,
                        s.pitch, s.grade);
}

py::array_t<bool> to_bool_numpy(const std::vector<std::uint8_t>& v) {
  py::array_t<bool> a(static_cast<py::ssize_t>(v.size()));
  bool* p = a.mutable_data();
  for (size_t i = 0; i < v.size(); ++i) p[i] = v[i] != 0;
  return a;
}

}  // namespace

void define_sim(py::module_& m) {
  py::class_<sim::HeightField>(m, "_HeightField")
      .def(py::init([](const FloatGrid& heights, const FloatGrid& reflectivity, double resolution_m,
                       int block_cells) {
             if (heights.ndim() != 2) throw std::invalid_argument("heights: expected a 2-D array");
             const py::ssize_t rows = heights.shape(0), cols = heights.shape(1);
             return sim::HeightField(static_cast<int>(rows), static_cast<int>(cols), resolution_m,
                                     grid_values(heights, "heights", rows, cols),
                                     grid_values(reflectivity, "reflectivity", rows, cols), block_cells);
           }),
           py::arg("heights"), py::arg("reflectivity"), py::arg("resolution_m"), py::arg("block_cells") = 8)
      .def_property_readonly("rows", &sim::HeightField::rows)
      .def_property_readonly("cols", &sim::HeightField::cols)
      .def_property_readonly("resolution_m", &sim::HeightField::resolution_m)
      .def_property_readonly("min_height_m", &sim::HeightField::min_height_m)
      .def_property_readonly("max_height_m", &sim::HeightField::max_height_m)
      .def("height", &sim::HeightField::height, py::arg("x"), py::arg("y"),
           "Bilinear height at (x, y) [m]; NaN outside the field.")
      .def(
          "heights",
          [](const sim::HeightField& f,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& x,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& y) {
            if (x.ndim() != 1 || y.ndim() != 1 || x.shape(0) != y.shape(0)) {
              throw std::invalid_argument("x, y: expected two 1-D arrays of equal length");
            }
            py::array_t<double> out(x.shape(0));
            const double* px = x.data();
            const double* py_ = y.data();
            double* po = out.mutable_data();
            for (py::ssize_t i = 0; i < x.shape(0); ++i) po[i] = f.height(px[i], py_[i]);
            return out;
          },
          py::arg("x"), py::arg("y"), "Bilinear heights at points (x[i], y[i]) [m]; NaN outside.")
      .def("normal", &sim::HeightField::normal, py::arg("x"), py::arg("y"),
           "Upward unit normal of the surface at (x, y).");

  py::class_<sim::BeamParams>(m, "_BeamParams")
      .def(py::init<>())
      .def_readwrite("cast_range_m", &sim::BeamParams::cast_range_m)
      .def_readwrite("divergence_rad", &sim::BeamParams::divergence_rad)
      .def_readwrite("exit_diameter_m", &sim::BeamParams::exit_diameter_m)
      .def_readwrite("footprint_rays", &sim::BeamParams::footprint_rays)
      .def_readwrite("incidence_exponent", &sim::BeamParams::incidence_exponent)
      .def_readwrite("min_remission", &sim::BeamParams::min_remission)
      .def_readwrite("mixed_gap_min_m", &sim::BeamParams::mixed_gap_min_m)
      .def_readwrite("mixed_gap_saturation_m", &sim::BeamParams::mixed_gap_saturation_m)
      .def_readwrite("mixed_boost", &sim::BeamParams::mixed_boost)
      .def_readwrite("mixed_full_share", &sim::BeamParams::mixed_full_share);

  m.def(
      "sim_cast_ray",
      [](const sim::HeightField& field, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
         double max_range_m) {
        sim::RayHit h;
        {
          py::gil_scoped_release release;
          h = sim::cast_ray(field, origin, direction, max_range_m);
        }
        return py::make_tuple(h.hit, h.range_m, h.point, h.normal, h.reflectivity);
      },
      py::arg("field"), py::arg("origin"), py::arg("direction"), py::arg("max_range_m"),
      "One ray into the height field -> (hit, range [m], point (3,), normal (3,), "
      "material reflectivity).");

  m.def(
      "sim_cast_beam",
      [](const sim::HeightField& field, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
         const Eigen::Vector3d& spot_u, const Eigen::Vector3d& spot_v, const sim::BeamParams& params) {
        sim::validate(params);
        sim::BeamReturn b;
        {
          py::gil_scoped_release release;
          b = sim::cast_beam(field, origin, direction, spot_u, spot_v, params);
        }
        return py::make_tuple(b.echo, b.range_m, b.remission, b.mixed, b.gap_m);
      },
      py::arg("field"), py::arg("origin"), py::arg("direction"), py::arg("spot_u"), py::arg("spot_v"),
      py::arg("params"), "One beam with its footprint -> (echo, range [m], remission 0..1, mixed, gap [m]).");

  m.def(
      "sim_cast_scan",
      [](const sim::HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
         const std::vector<double>& bearings, const sim::BeamParams& params) {
        sim::ScanReturns s;
        {
          py::gil_scoped_release release;
          s = sim::cast_scan(field, first, last, mount, bearings, params);
        }
        return py::make_tuple(to_numpy(s.range_m), to_numpy(s.remission), to_bool_numpy(s.echo),
                              to_bool_numpy(s.mixed), to_numpy(s.gap_m));
      },
      py::arg("field"), py::arg("first"), py::arg("last"), py::arg("mount"), py::arg("bearings"),
      py::arg("params"), "Noise-free echoes of a scan -> (range [m], remission 0..1, echo, mixed, gap [m]).");

  py::class_<sim::ScanBearings>(m, "_ScanBearings")
      .def(py::init<std::vector<double>>(), py::arg("bearings"),
           "Bearings [rad] of a scan with their cosines and sines, for sim_lms_scan.");

  m.def(
      "sim_lms_scan",
      [](const sim::HeightField& field, const Pose& first, const Pose& last, const MountParams& mount,
         const sim::ScanBearings& bearings, const sim::BeamParams& params, int first_beam,
         const std::vector<double>& normals, double range_noise_std_m, double max_range_m, bool quantize_mm) {
        sim::LmsMeasurement s;
        {
          py::gil_scoped_release release;
          const sim::ScanReturns cast = sim::cast_scan(field, first, last, mount, bearings, params);
          sim::LmsDeviceParams device;
          device.range_noise_std_m = range_noise_std_m;
          device.max_range_m = max_range_m;
          device.quantize_mm = quantize_mm;
          s = sim::measure_scan(cast, first_beam, normals, device);
        }
        return py::make_tuple(to_numpy(s.ranges), to_numpy(s.reflectivity), to_bool_numpy(s.valid),
                              to_numpy(s.range_mm), to_numpy(s.true_ranges), to_bool_numpy(s.mixed));
      },
      py::arg("field"), py::arg("first"), py::arg("last"), py::arg("mount"), py::arg("bearings"),
      py::arg("params"), py::arg("first_beam"), py::arg("normals"), py::arg("range_noise_std_m"),
      py::arg("max_range_m"), py::arg("quantize_mm"),
      "A scan as the LMS 200 reports it (no noise returns), the beams from first_beam on cast "
      "-> (ranges [m], reflectivity uint8, valid, range_mm uint16, true ranges [m], mixed).");

  // The P3-DX's terrain contact (include/ptinav/sim/p3dx_contact.hpp); the geometry is
  // built by python/ptinav/sim/robot.py. Results are tuples (problem, wheel, step_up,
  // touch_x, touch_y, z, roll, pitch, grade), problem as sim::ContactProblem.
  py::class_<sim::P3dxGeometry>(m, "_P3dxGeometry")
      .def(py::init([](const DoubleVec& centres_b, const DoubleVec& rim_d, const DoubleVec& rim_s,
                       const DoubleVec& drop, int n_wheel, int n_caster, const DoubleVec& grade_x,
                       const DoubleVec& grade_xc, const DoubleVec& body_x, const DoubleVec& body_y,
                       const DoubleVec& body_z, double max_step_m, double track_width_m, double caster_x_m,
                       double caster_dz_m) {
             sim::P3dxGeometry g;
             if (centres_b.size() != 9) throw std::invalid_argument("centres_b: expected 3 x 3 values");
             std::copy(centres_b.data(), centres_b.data() + 9, g.centres_b.begin());
             g.rim_d = vec_values(rim_d, "rim_d");
             g.rim_s = vec_values(rim_s, "rim_s");
             g.drop = vec_values(drop, "drop");
             g.n_wheel = n_wheel;
             g.n_caster = n_caster;
             g.grade_x = vec_values(grade_x, "grade_x");
             g.grade_xc = vec_values(grade_xc, "grade_xc");
             g.body_x = vec_values(body_x, "body_x");
             g.body_y = vec_values(body_y, "body_y");
             g.body_z = vec_values(body_z, "body_z");
             g.max_step_m = max_step_m;
             g.track_width_m = track_width_m;
             g.caster_x_m = caster_x_m;
             g.caster_dz_m = caster_dz_m;
             g.validate();
             return g;
           }),
           py::arg("centres_b"), py::arg("rim_d"), py::arg("rim_s"), py::arg("drop"), py::arg("n_wheel"),
           py::arg("n_caster"), py::arg("grade_x"), py::arg("grade_xc"), py::arg("body_x"), py::arg("body_y"),
           py::arg("body_z"), py::arg("max_step_m"), py::arg("track_width_m"), py::arg("caster_x_m"),
           py::arg("caster_dz_m"));

  m.def(
      "sim_settle",
      [](const sim::HeightField& field, const sim::P3dxGeometry& g, double x, double y, double yaw,
         double v_left, double v_right, double roll_guess, double pitch_guess, bool check_body) {
        return contact_tuple(
            sim::settle(field, g, x, y, yaw, v_left, v_right, roll_guess, pitch_guess, check_body));
      },
      py::arg("field"), py::arg("geometry"), py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("v_left"),
      py::arg("v_right"), py::arg("roll_guess"), py::arg("pitch_guess"), py::arg("check_body"),
      "One settling pass of the P3-DX at (x, y, yaw).");

  m.def(
      "sim_settle_converged",
      [](const sim::HeightField& field, const sim::P3dxGeometry& g, double x, double y, double yaw,
         double v_left, double v_right, double roll, double pitch, int iterations, double tol) {
        return contact_tuple(
            sim::settle_converged(field, g, x, y, yaw, v_left, v_right, roll, pitch, iterations, tol));
      },
      py::arg("field"), py::arg("geometry"), py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("v_left"),
      py::arg("v_right"), py::arg("roll"), py::arg("pitch"), py::arg("iterations"), py::arg("tol"),
      "Settling passes until the attitude converges, then the body check.");

  m.def(
      "sim_check_body",
      [](const sim::HeightField& field, const sim::P3dxGeometry& g, double x, double y, double yaw, double z,
         double roll, double pitch) {
        sim::ContactState s;
        s.z = z;
        s.roll = roll;
        s.pitch = pitch;
        sim::check_body(field, g, s, x, y, yaw);
        return contact_tuple(s);
      },
      py::arg("field"), py::arg("geometry"), py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("z"),
      py::arg("roll"), py::arg("pitch"), "The body underside against the terrain.");

  m.def(
      "sim_body_rates",
      [](double roll0, double pitch0, double yaw0, double roll1, double pitch1, double yaw1, double h) {
        const Eigen::Vector3d w = sim::body_rates(roll0, pitch0, yaw0, roll1, pitch1, yaw1, h);
        return py::make_tuple(w.x(), w.y(), w.z());
      },
      py::arg("roll0"), py::arg("pitch0"), py::arg("yaw0"), py::arg("roll1"), py::arg("pitch1"),
      py::arg("yaw1"), py::arg("h"), "Mean body rates log(R0^T R1) / h [rad/s] as (p, q, r).");
}

}  // namespace ptinav::bindings

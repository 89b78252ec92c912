// The extrinsics file: robot_T_cam as YAML (written atomically, read back strictly) and the URDF line.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <iomanip>
#include <sstream>
#include <string>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::calib {
namespace {

// Shortest text that reads back to the same double (YAML-safe: plain decimal or exponent).
std::string num(double v) {
  if (v == 0.0) v = 0.0;  // no "-0"
  for (int p = 6; p < 17; ++p) {
    std::ostringstream t;
    t << std::setprecision(p) << v;
    if (std::stod(t.str()) == v) return t.str();
  }
  std::ostringstream t;
  t << std::setprecision(17) << v;
  return t.str();
}

template <class It>
std::string seq(It begin, It end) {
  std::string out = "[";
  for (It it = begin; it != end; ++it) out += (it == begin ? "" : ", ") + num(*it);
  return out + "]";
}

std::string fixed6(double v) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(6) << (std::abs(v) < 5e-7 ? 0.0 : v);
  return s.str();
}

[[noreturn]] void fail(const std::string& file, const YAML::Mark& mark, const std::string& key,
                       const std::string& problem) {
  std::string where = file;
  if (!mark.is_null()) where += ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
  throw Error(where + ": key '" + key + "': " + problem);
}

std::vector<double> numbers(const std::string& file, const YAML::Node& parent, const std::string& key,
                            const std::string& full_key, size_t count) {
  const YAML::Node n = parent[key];
  if (!n) fail(file, parent.Mark(), full_key, "missing");
  if (!n.IsSequence())
    fail(file, n.Mark(), full_key, "expected a sequence of " + std::to_string(count) + " numbers");
  if (n.size() != count) {
    fail(file, n.Mark(), full_key,
         "expected " + std::to_string(count) + " values, found " + std::to_string(n.size()));
  }
  std::vector<double> v;
  for (size_t i = 0; i < count; ++i) {
    try {
      v.push_back(n[i].as<double>());
    } catch (const YAML::Exception&) {
      fail(file, n[i].Mark(), full_key, "value " + std::to_string(i + 1) + " is not a number");
    }
    if (!std::isfinite(v.back()))
      fail(file, n[i].Mark(), full_key, "value " + std::to_string(i + 1) + " is not finite");
  }
  return v;
}

}  // namespace

std::string urdf_origin(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d t = T.translation(), rpy = rpy_from_rotation(T.linear());
  return "<origin xyz=\"" + fixed6(t.x()) + " " + fixed6(t.y()) + " " + fixed6(t.z()) + "\" rpy=\"" +
         fixed6(rpy.x()) + " " + fixed6(rpy.y()) + " " + fixed6(rpy.z()) + "\"/>";
}

std::string extrinsics_yaml(const ExtrinsicsResult& r, const ExtrinsicsInput& in,
                            const ExtrinsicsRefinement* refinement) {
  const Eigen::Isometry3d& T = refinement ? refinement->robot_T_cam : r.robot_T_cam;
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Quaterniond q(R);
  const Eigen::Vector3d rpy = rpy_from_rotation(R);
  const bool floor = in.origin == RobotOrigin::kFloor;
  std::vector<double> rows(R.data(), R.data() + 9);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rows[static_cast<size_t>(3 * i + j)] = R(i, j);
  }
  std::vector<double> rr_o(9);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rr_o[static_cast<size_t>(3 * i + j)] = in.robot_R_target(i, j);
  }
  std::vector<double> angles, rot_res, z_res;
  for (const RotatedView& v : in.after) angles.push_back(rad2deg(v.angle));
  for (double a : r.rotation_residuals) rot_res.push_back(rad2deg(a));
  z_res = r.z_residuals;
  std::string xy_res = "[";
  for (size_t k = 0; k < r.xy_residuals.size(); ++k) {
    xy_res += (k ? ", " : "") + seq(r.xy_residuals[k].data(), r.xy_residuals[k].data() + 2);
  }
  xy_res += "]";

  std::ostringstream y;
  y << "# qrlandmark camera extrinsics: pure-rotation calibration (paper section 3.2, docs/calibration.md).\n"
    << "# robot_T_cam is the pose of the camera's optical frame (z forward, x right, y down) in the robot\n"
    << "# frame (REP-103: x forward, y left, z up; origin on the rotation axis, "
    << (floor ? "on the floor" : "on the top surface") << "): p_robot = robot_T_cam * p_cam.\n"
    << "parent_frame: " << (floor ? "base_footprint" : "base_top") << "\n"
    << "child_frame: camera_optical\n"
    << "robot_origin: " << (floor ? "floor" : "top_surface") << "\n"
    << "robot_T_cam:\n"
    << "  translation: " << seq(T.translation().data(), T.translation().data() + 3) << "  # m\n"
    << "  rotation: {rows: 3, cols: 3, data: " << seq(rows.begin(), rows.end()) << "}  # row-major\n"
    << "  quaternion_xyzw: [" << num(q.x()) << ", " << num(q.y()) << ", " << num(q.z()) << ", " << num(q.w())
    << "]\n"
    << "  rpy: " << seq(rpy.data(), rpy.data() + 3) << "  # rad, R = Rz(yaw) Ry(pitch) Rx(roll)\n"
    << "urdf: '" << urdf_origin(T) << "'\n"
    << "method: " << (refinement ? "refined" : "closed_form") << "\n";
  if (refinement) {
    const Eigen::Vector3d t0 = r.robot_T_cam.translation(), rpy0 = rpy_from_rotation(r.robot_T_cam.linear());
    y << "refinement:  # joint fit of every view's corners (docs/calibration.md)\n"
      << "  initial_rms_px: " << num(refinement->initial_rms_px) << "\n"
      << "  rms_px: " << num(refinement->rms_px) << "\n"
      << "  iterations: " << refinement->iterations << "\n"
      << "  converged: " << (refinement->converged ? "true" : "false") << "\n"
      << "  target_xy: " << seq(refinement->target_xy.data(), refinement->target_xy.data() + 2)
      << "  # m, in {R}\n"
      << "  closed_form_translation: " << seq(t0.data(), t0.data() + 3) << "\n"
      << "  closed_form_rpy: " << seq(rpy0.data(), rpy0.data() + 3) << "\n"
      << "  camera_height_above_floor: "
      << num(floor ? T.translation().z() : T.translation().z() + *in.robot_height) << "\n";
  }
  y << "calibration:  # the closed form's record\n"
    << "  target_height: " << num(*in.target_height) << "  # H_o, m\n"
    << "  robot_height: " << (in.robot_height ? num(*in.robot_height) : std::string("null")) << "  # H_R, m\n"
    << "  robot_R_target: {rows: 3, cols: 3, data: " << seq(rr_o.begin(), rr_o.end()) << "}\n"
    << "  angles_deg: " << seq(angles.begin(), angles.end()) << "\n"
    << "  rotation_residuals_deg: " << seq(rot_res.begin(), rot_res.end())
    << "  # before, then each rotation\n"
    << "  xy_residuals_m: " << xy_res << "\n"
    << "  z_residuals_m: " << seq(z_res.begin(), z_res.end()) << "\n"
    << "  xy_condition: " << num(r.xy_condition) << "\n"
    << "  xy_noise_gain: " << num(r.xy_noise_gain) << "\n"
    << "  z_spread_m: " << num(r.z_spread) << "\n"
    << "  camera_height_above_floor: " << num(r.camera_height_above_floor) << "\n"
    << "  camera_height_above_top: "
    << (r.camera_height_above_top ? num(*r.camera_height_above_top) : std::string("null")) << "\n";
  return y.str();
}

void write_extrinsics(const std::filesystem::path& path, const ExtrinsicsResult& result,
                      const ExtrinsicsInput& input, const ExtrinsicsRefinement* refinement) {
  write_file_atomic(path, extrinsics_yaml(result, input, refinement));
}

Eigen::Isometry3d read_extrinsics(const std::filesystem::path& path) {
  return parse_extrinsics(read_file(path), path.string());
}

Eigen::Isometry3d parse_extrinsics(std::string_view text, const std::string& file) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(text));
  } catch (const YAML::ParserException& e) {
    fail(file, e.mark, "(document)", e.msg);
  }
  if (!root.IsMap()) fail(file, root.Mark(), "(document)", "expected a map");
  const YAML::Node node = root["robot_T_cam"];
  if (!node) fail(file, root.Mark(), "robot_T_cam", "missing");
  if (!node.IsMap()) fail(file, node.Mark(), "robot_T_cam", "expected a map with translation and rotation");
  const std::vector<double> t = numbers(file, node, "translation", "robot_T_cam.translation", 3);
  const YAML::Node rot = node["rotation"];
  if (!rot) fail(file, node.Mark(), "robot_T_cam.rotation", "missing");
  if (!rot.IsMap())
    fail(file, rot.Mark(), "robot_T_cam.rotation", "expected {rows: 3, cols: 3, data: [9 numbers]}");
  const std::vector<double> d = numbers(file, rot, "data", "robot_T_cam.rotation.data", 9);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T.linear()(i, j) = d[static_cast<size_t>(3 * i + j)];
  }
  const Eigen::Matrix3d R = T.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      std::abs(R.determinant() - 1.0) > 1e-6) {
    fail(file, rot.Mark(), "robot_T_cam.rotation", "is not a rotation matrix (orthonormal, det +1)");
  }
  T.translation() << t[0], t[1], t[2];
  return T;
}

}  // namespace qrl::calib

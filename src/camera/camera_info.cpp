// ROS camera_info YAML (the format of camera_calibration_parsers), strict reading with line numbers.
#include <yaml-cpp/yaml.h>

#include <Eigen/Dense>
#include <charconv>
#include <cmath>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::camera {
namespace {

class Reader {
 public:
  Reader(std::string_view source, const YAML::Node& root) : source_(source), root_(root) {}

  [[noreturn]] void fail(const YAML::Mark& mark, const std::string& key, const std::string& problem) const {
    std::string where{source_};
    if (!mark.is_null()) where += ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
    throw Error(where + ": key '" + key + "': " + problem);
  }

  YAML::Node require(const std::string& key) const {
    YAML::Node n = root_[key];
    if (!n) fail(root_.Mark(), key, "missing");
    return n;
  }

  template <class T>
  T scalar(const YAML::Node& n, const std::string& key, const char* what) const {
    if (!n.IsScalar()) fail(n.Mark(), key, std::string("expected ") + what);
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      fail(n.Mark(), key, std::string("expected ") + what + ", found '" + n.Scalar() + "'");
    }
  }

  // {rows: R, cols: C, data: [R*C numbers]}, row-major.
  std::vector<double> matrix(const std::string& key, int rows, int cols) const {
    const YAML::Node n = require(key);
    if (!n.IsMap()) fail(n.Mark(), key, "expected a map with rows, cols and data");
    for (const char* part : {"rows", "cols", "data"}) {
      if (!n[part]) fail(n.Mark(), key + "." + part, "missing");
    }
    const int r = scalar<int>(n["rows"], key + ".rows", "an integer");
    if (r != rows)
      fail(n["rows"].Mark(), key + ".rows", "is " + std::to_string(r) + ", expected " + std::to_string(rows));
    const int c = scalar<int>(n["cols"], key + ".cols", "an integer");
    if (c != cols)
      fail(n["cols"].Mark(), key + ".cols", "is " + std::to_string(c) + ", expected " + std::to_string(cols));
    const YAML::Node data = n["data"];
    if (!data.IsSequence()) fail(data.Mark(), key + ".data", "expected a sequence of numbers");
    if (data.size() != static_cast<std::size_t>(rows * cols)) {
      fail(data.Mark(), key + ".data",
           "expected " + std::to_string(rows * cols) + " values, found " + std::to_string(data.size()));
    }
    std::vector<double> v;
    v.reserve(data.size());
    for (std::size_t i = 0; i < data.size(); ++i) {
      const std::string k = key + ".data[" + std::to_string(i) + "]";
      const double x = scalar<double>(data[i], k, "a number");
      if (!std::isfinite(x)) fail(data[i].Mark(), k, "is not a finite number");
      v.push_back(x);
    }
    return v;
  }

  YAML::Mark mark(const std::string& key) const { return root_[key].Mark(); }

 private:
  std::string_view source_;
  YAML::Node root_;
};

std::string fmt(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);  // shortest text that round-trips
  std::string s(buf, res.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".";  // keep it a float for YAML readers
  return s;
}

void write_matrix(std::string& out, const char* key, int rows, int cols, const double* data) {
  out += key;
  out += ":\n  rows: " + std::to_string(rows) + "\n  cols: " + std::to_string(cols) + "\n  data: [";
  for (int i = 0; i < rows * cols; ++i) {
    if (i) out += ", ";
    out += fmt(data[i]);
  }
  out += "]\n";
}

}  // namespace

Camera parse_camera_info(std::string_view yaml_text, std::string_view source_name) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml_text));
  } catch (const YAML::Exception& e) {
    std::string where{source_name};
    if (!e.mark.is_null())
      where += ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1);
    throw Error(where + ": not valid YAML: " + e.msg);
  }
  if (!root.IsMap()) throw Error(std::string(source_name) + ": not a camera_info file (expected a YAML map)");
  const Reader rd(source_name, root);

  Camera cam;
  cam.width = rd.scalar<int>(rd.require("image_width"), "image_width", "an integer");
  if (cam.width <= 0) rd.fail(rd.mark("image_width"), "image_width", "must be positive");
  cam.height = rd.scalar<int>(rd.require("image_height"), "image_height", "an integer");
  if (cam.height <= 0) rd.fail(rd.mark("image_height"), "image_height", "must be positive");
  cam.name = rd.scalar<std::string>(rd.require("camera_name"), "camera_name", "a string");

  const std::vector<double> k = rd.matrix("camera_matrix", 3, 3);
  cam.K = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(k.data());
  const YAML::Mark k_mark = root["camera_matrix"]["data"].Mark();
  if (cam.K(2, 2) != 1.0) rd.fail(k_mark, "camera_matrix", "K[2][2] is " + fmt(cam.K(2, 2)) + ", expected 1");
  if (cam.K(1, 0) != 0.0 || cam.K(2, 0) != 0.0 || cam.K(2, 1) != 0.0) {
    rd.fail(k_mark, "camera_matrix", "K[1][0], K[2][0] and K[2][1] must be 0");
  }

  // ROS: a missing distortion_model means plumb_bob (backwards compatibility of its parser).
  if (root["distortion_model"]) {
    const auto model = rd.scalar<std::string>(root["distortion_model"], "distortion_model", "a string");
    if (model != "plumb_bob") {
      rd.fail(rd.mark("distortion_model"), "distortion_model",
              "unknown model '" + model + "' (supported: plumb_bob)");
    }
  }
  const std::vector<double> d = rd.matrix("distortion_coefficients", 1, 5);
  std::copy(d.begin(), d.end(), cam.dist.begin());

  const std::vector<double> r = rd.matrix("rectification_matrix", 3, 3);
  cam.rectification = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(r.data());
  const std::vector<double> p = rd.matrix("projection_matrix", 3, 4);
  cam.projection = Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(p.data());

  // Remaining consistency checks (principal point, focal lengths, P vs K, R a rotation), each
  // reported at the key it concerns.
  if (const std::string why = cam.validate(); !why.empty()) {
    std::string key = "camera_matrix";
    if (why.rfind("rectification", 0) == 0) key = "rectification_matrix";
    if (why.rfind("projection", 0) == 0) key = "projection_matrix";
    if (why.rfind("distortion", 0) == 0) key = "distortion_coefficients";
    rd.fail(root[key]["data"].Mark(), key, why);
  }
  return cam;
}

Camera read_camera_info(const std::filesystem::path& path) {
  return parse_camera_info(read_file(path), path.string());
}

std::string camera_info_yaml(const Camera& camera) {
  if (const std::string why = camera.validate(); !why.empty()) {
    throw Error("camera '" + camera.name + "' is invalid: " + why);
  }
  YAML::Emitter name;
  name << camera.name;  // quotes the name when YAML needs it
  std::string out;
  out += "image_width: " + std::to_string(camera.width) + "\n";
  out += "image_height: " + std::to_string(camera.height) + "\n";
  out += "camera_name: " + std::string(name.c_str()) + "\n";
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> k = camera.K;
  write_matrix(out, "camera_matrix", 3, 3, k.data());
  out += "distortion_model: plumb_bob\n";
  write_matrix(out, "distortion_coefficients", 1, 5, camera.dist.data());
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = camera.rectification;
  write_matrix(out, "rectification_matrix", 3, 3, r.data());
  Eigen::Matrix<double, 3, 4, Eigen::RowMajor> p;
  if (camera.projection) {
    p = *camera.projection;
  } else {
    p.leftCols<3>() = camera.K;
    p.col(3).setZero();
  }
  write_matrix(out, "projection_matrix", 3, 4, p.data());
  return out;
}

void write_camera_info(const Camera& camera, const std::filesystem::path& path) {
  write_file_atomic(path, camera_info_yaml(camera));
}

Camera resolve_camera(std::string_view name_or_path) {
  if (name_or_path == kPaperCameraName) return paper_camera();
  const std::filesystem::path path{std::string(name_or_path)};
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw Error("camera '" + std::string(name_or_path) +
                "' is neither a built-in camera (paper) nor a readable camera_info YAML file");
  }
  return read_camera_info(path);
}

}  // namespace qrl::camera

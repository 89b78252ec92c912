// Helpers shared by the map stage's sources (not public API).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <charconv>
#include <cmath>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>

#include "qrlandmark/common.hpp"

namespace qrl::map::detail {

// Shortest text that reads back as the same double (std::to_chars), e.g. "0.05", not "0.050000000000000003".
inline std::string format_double(double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Rotation vector of R (angle * axis), angle in [0, pi].
inline Eigen::Vector3d log_so3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

inline Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// URDF / ROS fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
inline Eigen::Matrix3d rotation_from_rpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Quaternion with w >= 0 (one canonical sign for files).
inline Eigen::Quaterniond canonical_quaternion(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q;
}

// Strict reading of JSON with errors "SOURCE: /json/pointer: what".
class JsonChecker {
 public:
  explicit JsonChecker(std::string source) : source_(std::move(source)) {}
  const std::string& source() const { return source_; }

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    throw Error(source_ + ": " + (path.empty() ? std::string("/") : path) + ": " + what);
  }
  static std::string got(const nlohmann::json& v) { return std::string("got ") + v.type_name(); }

  const nlohmann::json& object(const nlohmann::json& v, const std::string& path) const {
    if (!v.is_object()) fail(path, "expected an object, " + got(v));
    return v;
  }
  const nlohmann::json& require(const nlohmann::json& obj, const std::string& path, const char* key) const {
    auto it = obj.find(key);
    if (it == obj.end()) fail(path, std::string("missing key '") + key + "'");
    return *it;
  }
  const nlohmann::json* optional(const nlohmann::json& obj, const char* key) const {
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }
  void only_keys(const nlohmann::json& obj, const std::string& path,
                 std::initializer_list<const char*> keys) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool known = false;
      for (const char* k : keys) known = known || it.key() == k;
      if (!known) {
        std::string list;
        for (const char* k : keys) list += std::string(list.empty() ? "" : ", ") + k;
        fail(path, "unknown key '" + it.key() + "' (expected " + list + ")");
      }
    }
  }
  double number(const nlohmann::json& v, const std::string& path) const {
    if (!v.is_number()) fail(path, "expected a number, " + got(v));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(path, "expected a finite number");
    return d;
  }
  long long integer(const nlohmann::json& v, const std::string& path, long long lo, long long hi) const {
    if (!v.is_number_integer()) fail(path, "expected an integer, " + got(v));
    const long long i = v.get<long long>();
    if (i < lo || i > hi)
      fail(path, "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " +
                     std::to_string(i));
    return i;
  }
  std::string string(const nlohmann::json& v, const std::string& path) const {
    if (!v.is_string()) fail(path, "expected a string, " + got(v));
    return v.get<std::string>();
  }
  const nlohmann::json& array(const nlohmann::json& v, const std::string& path, std::size_t min_size,
                              std::size_t max_size) const {
    if (!v.is_array()) fail(path, "expected an array, " + got(v));
    if (v.size() < min_size || v.size() > max_size) {
      const std::string want = min_size == max_size
                                   ? std::to_string(min_size)
                                   : std::to_string(min_size) + ".." + std::to_string(max_size);
      fail(path, "expected an array of " + want + " elements, got " + std::to_string(v.size()));
    }
    return v;
  }
  template <int N>
  Eigen::Matrix<double, N, 1> vector(const nlohmann::json& v, const std::string& path) const {
    array(v, path, N, N);
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i)
      out[i] = number(v[static_cast<std::size_t>(i)], path + "/" + std::to_string(i));
    return out;
  }

 private:
  std::string source_;
};

}  // namespace qrl::map::detail

// The landmark registry: landmark id -> map_T_landmark, as strict YAML with line numbers.
#include <yaml-cpp/yaml.h>

#include <climits>
#include <cmath>
#include <set>
#include <string_view>

#include "common/yaml_check.hpp"
#include "detail.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {

namespace {

constexpr double kQuaternionNormTolerance = 1e-3;  // hand-written quaternions are rounded

using qrl::detail::YamlChecker;

PoseJson read_pose(const YamlChecker& c, const YAML::Node& n, const std::string& path) {
  c.map(n, path);
  c.only_keys(n, path, {"xyz", "quat", "rpy", "covariance"});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const auto xyz = c.numbers(c.require(n, path, "xyz"), path + ".xyz", 3);
  T.translation() = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
  const YAML::Node quat = n["quat"], rpy = n["rpy"];
  if (quat && rpy) c.fail(rpy, path, "give either quat or rpy, not both");
  if (!quat && !rpy) c.fail(n, path, "missing key 'quat' (x, y, z, w) or 'rpy' (roll, pitch, yaw in rad)");
  if (quat) {
    const auto q = c.numbers(quat, path + ".quat", 4);
    Eigen::Quaterniond qq(q[3], q[0], q[1], q[2]);
    if (std::abs(qq.norm() - 1.0) > kQuaternionNormTolerance) {
      c.fail(quat, path + ".quat",
             "norm " + detail::format_double(qq.norm()) + " is not 1 (order x, y, z, w)");
    }
    T.linear() = qq.normalized().toRotationMatrix();
  } else {
    const auto a = c.numbers(rpy, path + ".rpy", 3);
    T.linear() = detail::rotation_from_rpy(a[0], a[1], a[2]);
  }
  PoseJson out;
  out.pose = T;
  if (const YAML::Node cov = n["covariance"]) {
    const auto v = c.numbers(cov, path + ".covariance", 36);
    Matrix6d C;
    for (int i = 0; i < 36; ++i) C(i / 6, i % 6) = v[static_cast<std::size_t>(i)];
    if (auto why = validate_covariance(C); !why.empty()) c.fail(cov, path + ".covariance", why);
    out.covariance = C;
  }
  return out;
}

}  // namespace

const char* to_string(LandmarkKind kind) { return kind == LandmarkKind::Object ? "object" : "navigation"; }

const RegistryEntry* Registry::find(int id) const {
  for (const auto& e : landmarks) {
    if (e.id == id) return &e;
  }
  return nullptr;
}

std::string Registry::validate() const {
  std::set<int> ids;
  for (std::size_t i = 0; i < landmarks.size(); ++i) {
    const RegistryEntry& e = landmarks[i];
    const std::string where = "landmarks[" + std::to_string(i) + "] (id " + std::to_string(e.id) + "): ";
    if (e.id < 0) return where + "id must be >= 0";
    if (!ids.insert(e.id).second) return where + "duplicate id";
    const Eigen::Matrix3d R = e.map_T_landmark.linear();
    if (!e.map_T_landmark.matrix().allFinite()) return where + "pose is not finite";
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-9 || R.determinant() < 0) {
      return where + "rotation is not a rotation matrix";
    }
    if (e.covariance) {
      if (auto why = validate_covariance(*e.covariance); !why.empty()) return where + why;
    }
  }
  if (frame.empty()) return "frame must not be empty";
  return {};
}

Registry parse_registry(std::string_view yaml_text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml_text));
  } catch (const YAML::Exception& e) {
    std::string where = source;
    if (e.mark.line >= 0)
      where += ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1);
    throw Error(where + ": YAML syntax error: " + e.msg);
  }
  const YamlChecker c(source);
  c.map(root, "");
  c.only_keys(root, "", {"version", "frame", "landmarks"});
  const YAML::Node version = c.require(root, "", "version");
  if (c.integer(version, "version") != 1)
    c.fail(version, "version", "unsupported version (this reader knows 1)");
  Registry reg;
  if (const YAML::Node frame = root["frame"]) {
    reg.frame = c.string(frame, "frame");
    if (reg.frame.empty()) c.fail(frame, "frame", "must not be empty");
  }
  const YAML::Node list = c.require(root, "", "landmarks");
  if (!list.IsSequence()) c.fail(list, "landmarks", "expected a sequence, got " + YamlChecker::kind(list));
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node n = list[i];
    const std::string path = "landmarks[" + std::to_string(i) + "]";
    c.map(n, path);
    c.only_keys(n, path, {"id", "kind", "name", "map_T_landmark"});
    RegistryEntry e;
    e.line = n.Mark().line + 1;
    const YAML::Node id = c.require(n, path, "id");
    const long long idv = c.integer(id, path + ".id");
    if (idv < 0 || idv > INT_MAX) c.fail(id, path + ".id", "must be in 0.." + std::to_string(INT_MAX));
    e.id = static_cast<int>(idv);
    for (std::size_t j = 0; j < reg.landmarks.size(); ++j) {
      if (reg.landmarks[j].id == e.id) {
        c.fail(id, path + ".id",
               "duplicate id " + std::to_string(e.id) + " (also at line " +
                   std::to_string(reg.landmarks[j].line) + ")");
      }
    }
    const YAML::Node kind = c.require(n, path, "kind");
    const std::string k = c.string(kind, path + ".kind");
    if (k == "object") {
      e.kind = LandmarkKind::Object;
    } else if (k == "navigation") {
      e.kind = LandmarkKind::Navigation;
    } else {
      c.fail(kind, path + ".kind", "'" + k + "' is neither 'object' nor 'navigation'");
    }
    if (const YAML::Node name = n["name"]; name && !name.IsNull()) e.name = c.string(name, path + ".name");
    PoseJson pose = read_pose(c, c.require(n, path, "map_T_landmark"), path + ".map_T_landmark");
    e.map_T_landmark = pose.pose;
    e.covariance = pose.covariance;
    reg.landmarks.push_back(std::move(e));
  }
  return reg;
}

Registry read_registry(const std::filesystem::path& path) {
  return parse_registry(read_file(path), path.string());
}

std::string to_yaml(const Registry& registry) {
  if (auto why = registry.validate(); !why.empty()) throw Error("registry: " + why);
  using detail::format_double;
  YAML::Emitter e;
  e << YAML::Comment("qrlandmark landmark registry (docs/maps.md): metres, quaternions x, y, z, w");
  e << YAML::BeginMap;
  e << YAML::Key << "version" << YAML::Value << 1;
  e << YAML::Key << "frame" << YAML::Value << registry.frame;
  e << YAML::Key << "landmarks" << YAML::Value << YAML::BeginSeq;
  for (const auto& l : registry.landmarks) {
    e << YAML::BeginMap;
    e << YAML::Key << "id" << YAML::Value << l.id;
    e << YAML::Key << "kind" << YAML::Value << to_string(l.kind);
    if (!l.name.empty()) e << YAML::Key << "name" << YAML::Value << YAML::DoubleQuoted << l.name;
    e << YAML::Key << "map_T_landmark" << YAML::Value << YAML::BeginMap;
    const Eigen::Vector3d t = l.map_T_landmark.translation();
    const Eigen::Quaterniond q = detail::canonical_quaternion(l.map_T_landmark.linear());
    e << YAML::Key << "xyz" << YAML::Value << YAML::Flow << YAML::BeginSeq << format_double(t.x())
      << format_double(t.y()) << format_double(t.z()) << YAML::EndSeq;
    e << YAML::Key << "quat" << YAML::Value << YAML::Flow << YAML::BeginSeq << format_double(q.x())
      << format_double(q.y()) << format_double(q.z()) << format_double(q.w()) << YAML::EndSeq;
    if (l.covariance) {
      e << YAML::Key << "covariance" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (int i = 0; i < 36; ++i) e << format_double((*l.covariance)(i / 6, i % 6));
      e << YAML::EndSeq;
    }
    e << YAML::EndMap << YAML::EndMap;
  }
  e << YAML::EndSeq << YAML::EndMap;
  if (!e.good()) throw Error("registry: YAML emitter: " + e.GetLastError());
  return std::string(e.c_str()) + "\n";
}

void write_registry(const std::filesystem::path& path, const Registry& registry) {
  write_file_atomic(path, to_yaml(registry));
}

}  // namespace qrl::map

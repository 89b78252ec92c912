// The global semantic map: merge policy, approach poses and the strict JSON file.
#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cctype>
#include <climits>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "detail.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {

using nlohmann::json;

namespace {

constexpr const char* kFormat = "qrlandmark semantic map";

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& ch : out) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return out;
}

std::string join(const std::array<std::string, 3>& slots) {
  return slots[0] + "," + slots[1] + "," + slots[2];
}

std::string size_text(const payload::ObjectLandmark& o) {
  return std::to_string(o.length_cm) + "x" + std::to_string(o.width_cm) + "x" + std::to_string(o.height_cm) +
         " cm";
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.precision(digits);
  s << std::fixed << v;
  return s.str();
}

std::string position_text(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d t = T.translation();
  return "xyz (" + fixed(t.x(), 3) + ", " + fixed(t.y(), 3) + ", " + fixed(t.z(), 3) + ") m";
}

// Up to 3 slots, trailing empty slots dropped (an inner empty slot stays, as "").
json slots_to_json(const std::array<std::string, 3>& slots) {
  std::size_t n = 3;
  while (n > 0 && slots[n - 1].empty()) --n;
  json a = json::array();
  for (std::size_t i = 0; i < n; ++i) a.push_back(slots[i]);
  return a;
}

std::array<std::string, 3> slots_from_json(const detail::JsonChecker& c, const json& v,
                                           const std::string& path) {
  c.array(v, path, 0, 3);
  std::array<std::string, 3> out;
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = c.string(v[i], path + "/" + std::to_string(i));
  return out;
}

// "related[1]" / "size.length" (payload field names) -> "/related/1" / "/size/length".
std::string field_to_pointer(const std::string& field) {
  std::string out = "/";
  for (char ch : field) {
    if (ch == '.' || ch == '[') {
      out += '/';
    } else if (ch != ']') {
      out += ch;
    }
  }
  return out;
}

int centimetres(const detail::JsonChecker& c, const json& v, const std::string& path) {
  const double m = c.number(v, path);
  const double cm = std::round(m * 100.0);
  if (std::abs(m * 100.0 - cm) > 1e-6 || cm < 0 || cm > 999) {
    c.fail(path, "expected a whole number of centimetres in 0..9.99 m, got " + detail::format_double(m));
  }
  return static_cast<int>(cm);
}

}  // namespace

// ---------------------------------------------------------------- approach pose
std::optional<FloorPose> approach_pose(const Eigen::Isometry3d& map_T_landmark, double distance,
                                       double max_tilt) {
  const Eigen::Vector3d z = map_T_landmark.linear().col(2);
  const double horizontal = std::hypot(z.x(), z.y());
  if (horizontal < 1e-12 || std::atan2(std::abs(z.z()), horizontal) > max_tilt) return std::nullopt;
  const Eigen::Vector2d n = Eigen::Vector2d(z.x(), z.y()) / horizontal;
  const Eigen::Vector3d t = map_T_landmark.translation();
  return FloorPose{t.x() + distance * n.x(), t.y() + distance * n.y(), std::atan2(-n.y(), -n.x())};
}

Eigen::Vector3d SemanticEntry::size_m() const {
  return Eigen::Vector3d(object.length_cm, object.width_cm, object.height_cm) / 100.0;
}

std::string MergeOptions::validate() const {
  if (!(approach_distance >= 0) || !std::isfinite(approach_distance))
    return "approach_distance must be >= 0 (m)";
  if (!(max_approach_tilt >= 0) || !(max_approach_tilt <= kPi / 2))
    return "max_approach_tilt must be in [0, pi/2]";
  if (!(position_tolerance > 0) || !std::isfinite(position_tolerance))
    return "position_tolerance must be > 0 (m)";
  if (!(angle_tolerance > 0) || !(angle_tolerance <= kPi)) return "angle_tolerance must be in (0, pi] (rad)";
  return {};
}

const char* to_string(MergeOutcome outcome) {
  switch (outcome) {
    case MergeOutcome::Added:
      return "added";
    case MergeOutcome::Updated:
      return "updated";
    case MergeOutcome::Duplicate:
      return "duplicate";
    case MergeOutcome::Conflict:
      return "conflict";
  }
  return "?";
}

// ---------------------------------------------------------------- merge
const SemanticEntry* SemanticMap::find(int id) const {
  auto it = std::lower_bound(objects_.begin(), objects_.end(), id,
                             [](const SemanticEntry& e, int v) { return e.object.id < v; });
  return it != objects_.end() && it->object.id == id ? &*it : nullptr;
}

std::vector<const SemanticEntry*> SemanticMap::find_by_name(std::string_view name) const {
  const std::string full = lower(name), short_name = lower(payload::abbreviate(name));
  std::vector<const SemanticEntry*> out;
  for (const auto& e : objects_) {
    const std::string n = lower(e.object.name);
    if (n == full || n == short_name) out.push_back(&e);
  }
  return out;
}

MergeResult SemanticMap::merge(const ObjectReading& r, double now, const MergeOptions& options) {
  if (auto why = options.validate(); !why.empty()) throw Error("merge options: " + why);
  if (r.covariance && !r.map_T_landmark) throw Error("reading " + r.source + ": a covariance without a pose");
  if (r.covariance) {
    if (auto why = validate_covariance(*r.covariance); !why.empty())
      throw Error("reading " + r.source + ": " + why);
  }
  if (r.stamp && !std::isfinite(*r.stamp)) throw Error("reading " + r.source + ": stamp is not finite");
  const double when = r.stamp.value_or(now);
  const payload::ObjectLandmark& o = r.object;
  // The reading may come from code, not the parser: hold it to the payload's rules.
  if (const auto encoded = payload::encode(o); !encoded) {
    throw Error("reading " + r.source + ": object landmark refused: " + encoded.error.to_string());
  }
  if (r.map_T_landmark) {
    const Eigen::Matrix3d R = r.map_T_landmark->linear();
    if (!r.map_T_landmark->matrix().allFinite() || !(R.transpose() * R).isIdentity(1e-6) || !(R.determinant() > 0)) {
      throw Error("reading " + r.source + ": map_T_landmark is not a finite rigid transform");
    }
  }
  std::vector<std::string> warnings;
  const std::array<int, 3> size{o.length_cm, o.width_cm, o.height_cm};
  const std::string what = "reading " + r.source + ": object " + std::to_string(o.id) + " '" + o.name + "' size " +
                           std::to_string(o.length_cm) + "x" + std::to_string(o.width_cm) + "x" +
                           std::to_string(o.height_cm) + " cm";
  if (std::find(size.begin(), size.end(), 0) != size.end()) {
    warnings.push_back(what + " has a zero dimension: the size is unknown, not a point obstacle");
  }
  if (*std::max_element(size.begin(), size.end()) > kMaxPlausibleObjectSizeCm) {
    warnings.push_back(what + " exceeds " + std::to_string(kMaxPlausibleObjectSizeCm / 100) +
                       " m: implausible for an indoor object, check the landmark");
  }
  MergeResult result = merge_checked(r, when, options);
  result.warnings = std::move(warnings);
  return result;
}

MergeResult SemanticMap::merge_checked(const ObjectReading& r, double when, const MergeOptions& options) {
  const payload::ObjectLandmark& o = r.object;

  auto it = std::lower_bound(objects_.begin(), objects_.end(), o.id,
                             [](const SemanticEntry& e, int v) { return e.object.id < v; });
  if (it == objects_.end() || it->object.id != o.id) {
    SemanticEntry e;
    e.object = o;
    e.map_T_landmark = r.map_T_landmark;
    e.covariance = r.covariance;
    e.pose_readings = r.map_T_landmark ? 1 : 0;
    if (r.map_T_landmark) {
      e.approach = approach_pose(*r.map_T_landmark, options.approach_distance, options.max_approach_tilt);
      e.approach_distance = options.approach_distance;
    }
    e.times_seen = 1;
    e.first_seen = e.last_seen = when;
    if (r.stamp) e.stamps.push_back(*r.stamp);
    objects_.insert(it, std::move(e));
    return {MergeOutcome::Added, {}, {}};
  }
  SemanticEntry& e = *it;

  // Fields: any difference is a conflict; the stored entry stays as it is.
  MergeResult result{MergeOutcome::Conflict, {}, {}};
  const auto conflict = [&](const char* field, std::string stored, std::string read, std::string message) {
    result.conflicts.push_back({e.object.id, e.object.name, field, std::move(stored), std::move(read),
                                r.stamp, r.source, std::move(message)});
  };
  const std::string who = "id " + std::to_string(o.id) + " ('" + e.object.name + "')";
  if (o.name != e.object.name) {
    conflict("name", e.object.name, o.name, who + ": read name '" + o.name + "'");
  }
  if (o.length_cm != e.object.length_cm || o.width_cm != e.object.width_cm ||
      o.height_cm != e.object.height_cm) {
    conflict("size", size_text(e.object), size_text(o),
             who + ": read size " + size_text(o) + ", stored " + size_text(e.object));
  }
  if (o.related != e.object.related) {
    conflict(
        "related", join(e.object.related), join(o.related),
        who + ": read related objects '" + join(o.related) + "', stored '" + join(e.object.related) + "'");
  }
  if (o.room != e.object.room) {
    conflict("room", e.object.room, o.room,
             who + ": read room '" + o.room + "', stored '" + e.object.room + "'");
  }
  if (o.attributes != e.object.attributes) {
    conflict(
        "attributes", join(e.object.attributes), join(o.attributes),
        who + ": read attributes '" + join(o.attributes) + "', stored '" + join(e.object.attributes) + "'");
  }
  const bool duplicate = r.stamp && std::binary_search(e.stamps.begin(), e.stamps.end(), *r.stamp);
  if (result.conflicts.empty() && duplicate) return {MergeOutcome::Duplicate, {}, {}};

  Vector6d innovation = Vector6d::Zero();
  if (result.conflicts.empty() && r.map_T_landmark && e.map_T_landmark) {
    innovation = difference(*r.map_T_landmark, *e.map_T_landmark);
    const double dp = innovation.head<3>().norm(), da = innovation.tail<3>().norm();
    if (dp > options.position_tolerance || da > options.angle_tolerance) {
      conflict("pose", position_text(*e.map_T_landmark), position_text(*r.map_T_landmark),
               who + ": read " + fixed(dp, 3) + " m and " + fixed(rad2deg(da), 1) +
                   " deg from the stored pose (tolerances " + fixed(options.position_tolerance, 3) + " m, " +
                   fixed(rad2deg(options.angle_tolerance), 1) + " deg): moved, or a bad robot pose");
    }
  }
  if (!result.conflicts.empty()) {
    for (const auto& c : result.conflicts) {
      if (std::find(conflicts_.begin(), conflicts_.end(), c) == conflicts_.end()) conflicts_.push_back(c);
    }
    return result;
  }

  // The same object seen again.
  ++e.times_seen;
  e.first_seen = std::min(e.first_seen, when);
  e.last_seen = std::max(e.last_seen, when);
  if (r.stamp) e.stamps.insert(std::upper_bound(e.stamps.begin(), e.stamps.end(), *r.stamp), *r.stamp);
  if (r.map_T_landmark) {
    if (!e.map_T_landmark) {
      e.map_T_landmark = r.map_T_landmark;
      e.covariance = r.covariance;
    } else {
      bool fused = false;
      if (e.covariance && r.covariance) {
        // Kalman update with the reading as a direct measurement of the pose:
        // K = P (P + R)^-1, x = x (+) K e, P = (I - K) P.
        const Eigen::LLT<Matrix6d> llt(*e.covariance + *r.covariance);
        if (llt.info() == Eigen::Success) {
          const Matrix6d K = (llt.solve(*e.covariance)).transpose();  // P S^-1 (P, S symmetric)
          e.map_T_landmark = perturbed(*e.map_T_landmark, K * innovation);
          Matrix6d P = (Matrix6d::Identity() - K) * *e.covariance;
          e.covariance = 0.5 * (P + P.transpose());
          fused = true;
        }
      }
      if (!fused) {
        // Running mean of all pose readings (geodesic for the rotation); no covariance to track.
        const double w = 1.0 / (e.pose_readings + 1);
        e.map_T_landmark = perturbed(*e.map_T_landmark, w * innovation);
        e.covariance.reset();
      }
    }
    ++e.pose_readings;
    e.approach = approach_pose(*e.map_T_landmark, options.approach_distance, options.max_approach_tilt);
    e.approach_distance = options.approach_distance;
  }
  return {MergeOutcome::Updated, {}, {}};
}

// ---------------------------------------------------------------- JSON
json pose_to_json(const Eigen::Isometry3d& pose, const std::optional<Matrix6d>& covariance) {
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Quaterniond q = detail::canonical_quaternion(pose.linear());
  json j = {{"xyz", {t.x(), t.y(), t.z()}}, {"quat", {q.x(), q.y(), q.z(), q.w()}}};
  if (covariance) {
    json c = json::array();
    for (int i = 0; i < 36; ++i) c.push_back((*covariance)(i / 6, i % 6));
    j["covariance"] = c;
  }
  return j;
}

PoseJson parse_pose_json(const json& v, const std::string& source, const std::string& path) {
  const detail::JsonChecker c(source);
  c.object(v, path);
  c.only_keys(v, path, {"xyz", "quat", "rpy", "covariance"});
  PoseJson out;
  out.pose.translation() = c.vector<3>(c.require(v, path, "xyz"), path + "/xyz");
  const json* quat = c.optional(v, "quat");
  const json* rpy = c.optional(v, "rpy");
  if (quat && rpy) c.fail(path, "give either quat or rpy, not both");
  if (!quat && !rpy) c.fail(path, "missing key 'quat' (x, y, z, w) or 'rpy' (roll, pitch, yaw in rad)");
  if (quat) {
    const Eigen::Vector4d q = c.vector<4>(*quat, path + "/quat");
    const Eigen::Quaterniond qq(q[3], q[0], q[1], q[2]);
    if (std::abs(qq.norm() - 1.0) > 1e-3) {
      c.fail(path + "/quat", "norm " + detail::format_double(qq.norm()) + " is not 1 (order x, y, z, w)");
    }
    out.pose.linear() = qq.normalized().toRotationMatrix();
  } else {
    const Eigen::Vector3d a = c.vector<3>(*rpy, path + "/rpy");
    out.pose.linear() = detail::rotation_from_rpy(a[0], a[1], a[2]);
  }
  if (const json* cov = c.optional(v, "covariance")) {
    c.array(*cov, path + "/covariance", 36, 36);
    Matrix6d C;
    for (int i = 0; i < 36; ++i) {
      C(i / 6, i % 6) =
          c.number((*cov)[static_cast<std::size_t>(i)], path + "/covariance/" + std::to_string(i));
    }
    if (auto why = validate_covariance(C); !why.empty()) c.fail(path + "/covariance", why);
    out.covariance = C;
  }
  return out;
}

json to_json(const SemanticEntry& e) {
  const payload::ObjectLandmark& o = e.object;
  json j;
  j["id"] = o.id;
  j["name"] = o.name;
  j["size"] = {
      {"length", o.length_cm / 100.0}, {"width", o.width_cm / 100.0}, {"height", o.height_cm / 100.0}};
  j["related"] = slots_to_json(o.related);
  j["room"] = o.room;
  j["attributes"] = slots_to_json(o.attributes);
  j["map_T_landmark"] = e.map_T_landmark ? pose_to_json(*e.map_T_landmark, e.covariance) : json(nullptr);
  j["pose_readings"] = e.pose_readings;
  j["approach"] = e.approach ? json{{"x", e.approach->x},
                                    {"y", e.approach->y},
                                    {"yaw", e.approach->yaw},
                                    {"distance", e.approach_distance}}
                             : json(nullptr);
  j["seen"] = {{"count", e.times_seen}, {"first", e.first_seen}, {"last", e.last_seen}, {"stamps", e.stamps}};
  return j;
}

json SemanticMap::to_json() const {
  json objects = json::array(), conflicts = json::array();
  for (const auto& e : objects_) objects.push_back(map::to_json(e));
  for (const auto& c : conflicts_) {
    json j = {{"id", c.id}, {"name", c.name}, {"field", c.field}, {"stored", c.stored}, {"read", c.read}};
    j["stamp"] = c.stamp ? json(*c.stamp) : json(nullptr);
    j["source"] = c.source;
    j["message"] = c.message;
    conflicts.push_back(j);
  }
  return {{"format", kFormat},
          {"version", kVersion},
          {"frame", "map"},
          {"objects", objects},
          {"conflicts", conflicts}};
}

SemanticMap SemanticMap::from_json(const json& j, const std::string& source) {
  const detail::JsonChecker c(source);
  c.object(j, "");
  c.only_keys(j, "", {"format", "version", "frame", "objects", "conflicts"});
  if (c.string(c.require(j, "", "format"), "/format") != kFormat) {
    c.fail("/format", std::string("expected \"") + kFormat + "\"");
  }
  if (c.integer(c.require(j, "", "version"), "/version", 0, 1'000'000) != kVersion) {
    c.fail("/version", "unsupported version (this reader knows " + std::to_string(kVersion) + ")");
  }
  if (c.string(c.require(j, "", "frame"), "/frame").empty()) c.fail("/frame", "must not be empty");
  SemanticMap map;
  const json& objects = c.require(j, "", "objects");
  c.array(objects, "/objects", 0, 1000);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string p = "/objects/" + std::to_string(i);
    const json& v = c.object(objects[i], p);
    c.only_keys(v, p,
                {"id", "name", "size", "related", "room", "attributes", "map_T_landmark", "pose_readings",
                 "approach", "seen"});
    SemanticEntry e;
    payload::ObjectLandmark& o = e.object;
    o.id = static_cast<int>(c.integer(c.require(v, p, "id"), p + "/id", 0, 999));
    if (!map.objects_.empty() && map.objects_.back().object.id >= o.id) {
      c.fail(p + "/id", "ids must be unique and ascending (after " +
                            std::to_string(map.objects_.back().object.id) + ")");
    }
    o.name = c.string(c.require(v, p, "name"), p + "/name");
    const json& size = c.object(c.require(v, p, "size"), p + "/size");
    c.only_keys(size, p + "/size", {"length", "width", "height"});
    o.length_cm = centimetres(c, c.require(size, p + "/size", "length"), p + "/size/length");
    o.width_cm = centimetres(c, c.require(size, p + "/size", "width"), p + "/size/width");
    o.height_cm = centimetres(c, c.require(size, p + "/size", "height"), p + "/size/height");
    o.related = slots_from_json(c, c.require(v, p, "related"), p + "/related");
    o.room = c.string(c.require(v, p, "room"), p + "/room");
    o.attributes = slots_from_json(c, c.require(v, p, "attributes"), p + "/attributes");
    // The payload encoder is the one authority on what a field may hold.
    const auto encoded = payload::encode(o);
    if (!encoded) c.fail(p + field_to_pointer(encoded.error.field), encoded.error.message);
    if (!encoded.value->warnings.empty())
      c.fail(p, encoded.value->warnings.front() + " (must fit its field)");

    const json& pose = c.require(v, p, "map_T_landmark");
    if (!pose.is_null()) {
      PoseJson pj = parse_pose_json(pose, source, p + "/map_T_landmark");
      e.map_T_landmark = pj.pose;
      e.covariance = pj.covariance;
    }
    e.pose_readings =
        static_cast<int>(c.integer(c.require(v, p, "pose_readings"), p + "/pose_readings", 0, INT_MAX));
    if ((e.pose_readings > 0) != e.map_T_landmark.has_value()) {
      c.fail(p + "/pose_readings", "must be > 0 exactly when map_T_landmark is not null");
    }
    const json& approach = c.require(v, p, "approach");
    if (!approach.is_null()) {
      const std::string ap = p + "/approach";
      if (!e.map_T_landmark) c.fail(ap, "an approach pose needs a map_T_landmark");
      c.object(approach, ap);
      c.only_keys(approach, ap, {"x", "y", "yaw", "distance"});
      e.approach = FloorPose{c.number(c.require(approach, ap, "x"), ap + "/x"),
                             c.number(c.require(approach, ap, "y"), ap + "/y"),
                             c.number(c.require(approach, ap, "yaw"), ap + "/yaw")};
      e.approach_distance = c.number(c.require(approach, ap, "distance"), ap + "/distance");
      if (e.approach_distance < 0) c.fail(ap + "/distance", "must be >= 0");
    }
    const std::string sp = p + "/seen";
    const json& seen = c.object(c.require(v, p, "seen"), sp);
    c.only_keys(seen, sp, {"count", "first", "last", "stamps"});
    e.times_seen = static_cast<int>(c.integer(c.require(seen, sp, "count"), sp + "/count", 1, INT_MAX));
    e.first_seen = c.number(c.require(seen, sp, "first"), sp + "/first");
    e.last_seen = c.number(c.require(seen, sp, "last"), sp + "/last");
    if (e.last_seen < e.first_seen) c.fail(sp + "/last", "is before first");
    const json& stamps = c.require(seen, sp, "stamps");
    c.array(stamps, sp + "/stamps", 0, static_cast<std::size_t>(e.times_seen));
    for (std::size_t k = 0; k < stamps.size(); ++k) {
      const double s = c.number(stamps[k], sp + "/stamps/" + std::to_string(k));
      if (!e.stamps.empty() && s <= e.stamps.back())
        c.fail(sp + "/stamps/" + std::to_string(k), "must be ascending");
      if (s < e.first_seen || s > e.last_seen)
        c.fail(sp + "/stamps/" + std::to_string(k), "outside [first, last]");
      e.stamps.push_back(s);
    }
    map.objects_.push_back(std::move(e));
  }
  const json& conflicts = c.require(j, "", "conflicts");
  c.array(conflicts, "/conflicts", 0, 1'000'000);
  for (std::size_t i = 0; i < conflicts.size(); ++i) {
    const std::string p = "/conflicts/" + std::to_string(i);
    const json& v = c.object(conflicts[i], p);
    c.only_keys(v, p, {"id", "name", "field", "stored", "read", "stamp", "source", "message"});
    Conflict k;
    k.id = static_cast<int>(c.integer(c.require(v, p, "id"), p + "/id", 0, 999));
    k.name = c.string(c.require(v, p, "name"), p + "/name");
    k.field = c.string(c.require(v, p, "field"), p + "/field");
    static const char* kFields[] = {"name", "size", "related", "room", "attributes", "pose"};
    if (std::none_of(std::begin(kFields), std::end(kFields), [&](const char* f) { return k.field == f; })) {
      c.fail(p + "/field", "'" + k.field + "' is not one of name, size, related, room, attributes, pose");
    }
    k.stored = c.string(c.require(v, p, "stored"), p + "/stored");
    k.read = c.string(c.require(v, p, "read"), p + "/read");
    const json& stamp = c.require(v, p, "stamp");
    if (!stamp.is_null()) k.stamp = c.number(stamp, p + "/stamp");
    k.source = c.string(c.require(v, p, "source"), p + "/source");
    k.message = c.string(c.require(v, p, "message"), p + "/message");
    map.conflicts_.push_back(std::move(k));
  }
  return map;
}

SemanticMap load_semantic_map(const std::filesystem::path& path) {
  const std::string text = read_file(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw Error(path.string() + ": JSON syntax error at byte " + std::to_string(e.byte) + ": " + e.what());
  }
  return SemanticMap::from_json(j, path.string());
}

void save_semantic_map(const std::filesystem::path& path, const SemanticMap& map) {
  write_file_atomic(path, map.to_json().dump(2) + "\n");
}

}  // namespace qrl::map

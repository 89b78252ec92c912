// Inputs of `map build`: decoded payload text, or JSON lines with the payload and where it was read.
#include <nlohmann/json.hpp>
#include <set>

#include "detail.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {

using nlohmann::json;

namespace {

// The lines of `text` with their 1-based numbers; a trailing '\r' (CRLF files) is dropped.
std::vector<std::pair<int, std::string_view>> lines_of(std::string_view text) {
  std::vector<std::pair<int, std::string_view>> out;
  int number = 0;
  while (!text.empty()) {
    const std::size_t end = text.find('\n');
    std::string_view line = text.substr(0, end);
    ++number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    out.emplace_back(number, line);
    if (end == std::string_view::npos) break;
    text.remove_prefix(end + 1);
  }
  return out;
}

bool blank(std::string_view s) { return s.find_first_not_of(" \t\r\n") == std::string_view::npos; }

// The object landmark of a payload text; std::nullopt (with a warning) for a navigation payload.
std::optional<payload::ObjectLandmark> object_payload(std::string_view text, const std::string& where,
                                                      const std::string& field, ReadingsFile& out) {
  auto parsed = payload::parse(text);
  if (!parsed) throw Error(where + ": " + field + "payload " + parsed.error.to_string());
  if (auto* object = std::get_if<payload::ObjectLandmark>(&*parsed.value)) return *object;
  out.warnings.push_back(where +
                         ": navigation payload skipped (the semantic map holds object landmarks; "
                         "use `qrlandmark map grid` for a room)");
  return std::nullopt;
}

}  // namespace

ReadingsFile parse_readings(std::string_view text, const std::string& source) {
  ReadingsFile out;
  const std::size_t first = text.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return out;
  const bool json_lines = text[first] == '{';
  std::set<std::string> unknown_keys;
  for (const auto& [number, line] : lines_of(text)) {
    if (blank(line)) continue;
    const std::string where = source + ":" + std::to_string(number);
    if (!json_lines) {
      if (auto object = object_payload(line, where, "", out))
        out.readings.push_back({*object, {}, {}, {}, where});
      continue;
    }
    json j;
    try {
      j = json::parse(line);
    } catch (const json::parse_error& e) {
      throw Error(where + ": JSON syntax error at byte " + std::to_string(e.byte) +
                  " of the line: " + e.what());
    }
    const detail::JsonChecker c(where);
    c.object(j, "");
    for (auto it = j.begin(); it != j.end(); ++it) {
      static const std::set<std::string> kKnown = {"payload", "stamp", "map_T_landmark", "map_T_robot",
                                                   "robot_T_landmark"};
      if (!kKnown.count(it.key()) && unknown_keys.insert(it.key()).second) {
        out.warnings.push_back(where + ": ignoring key '" + it.key() + "' (and on later lines)");
      }
    }
    const std::string text_field = c.string(c.require(j, "", "payload"), "/payload");
    auto object = object_payload(text_field, where, "/payload: ", out);
    if (!object) continue;
    ObjectReading r;
    r.object = *object;
    r.source = where;
    if (const json* stamp = c.optional(j, "stamp")) r.stamp = c.number(*stamp, "/stamp");
    const json* direct = c.optional(j, "map_T_landmark");
    const json* robot = c.optional(j, "map_T_robot");
    const json* detected = c.optional(j, "robot_T_landmark");
    if (direct && (robot || detected)) {
      c.fail("", "give either map_T_landmark or map_T_robot with robot_T_landmark, not both");
    }
    if (static_cast<bool>(robot) != static_cast<bool>(detected)) {
      c.fail("", robot ? "map_T_robot without robot_T_landmark" : "robot_T_landmark without map_T_robot");
    }
    if (direct) {
      PoseJson p = parse_pose_json(*direct, where, "/map_T_landmark");
      r.map_T_landmark = p.pose;
      r.covariance = p.covariance;
    } else if (robot) {
      // Where the landmark was: the robot's pose when it read it, times the detected pose.
      const PoseJson a = parse_pose_json(*robot, where, "/map_T_robot");
      const PoseJson b = parse_pose_json(*detected, where, "/robot_T_landmark");
      r.map_T_landmark = a.pose * b.pose;
      if (a.covariance && b.covariance) {
        r.covariance = compose({a.pose, *a.covariance}, {b.pose, *b.covariance}).covariance;
      } else if (a.covariance || b.covariance) {
        out.warnings.push_back(where +
                               ": covariance ignored: map_T_robot and robot_T_landmark both need one");
      }
    }
    out.readings.push_back(std::move(r));
  }
  return out;
}

ReadingsFile read_readings(const std::filesystem::path& path) {
  return parse_readings(read_file(path), path.string());
}

}  // namespace qrl::map

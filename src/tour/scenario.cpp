// The tour's scenario: strict YAML with positions, the payloads it implies, and its checks.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "common/yaml_check.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/tour.hpp"

namespace qrl::tour {

using qrl::detail::YamlChecker;

namespace {

constexpr double kOnWall = 0.05;  // m: how far a door or a wall landmark may be from the wall line

int to_cm(double m) { return static_cast<int>(std::lround(100.0 * m)); }

std::string index_path(const char* list, std::size_t i) { return std::string(list) + "[" + std::to_string(i) + "]"; }

// Distance from the world point p to the rectangle's boundary, and which wall is nearest
// (0 south, 1 east, 2 north, 3 west).
std::pair<double, int> nearest_wall(const Room& r, const Eigen::Vector2d& p) {
  const Eigen::Vector2d q = p - r.origin;
  const double d[4] = {std::abs(q.y()), std::abs(q.x() - r.size.x()), std::abs(q.y() - r.size.y()), std::abs(q.x())};
  int best = 0;
  for (int k = 1; k < 4; ++k)
    if (d[k] < d[best]) best = k;
  return {d[best], best};
}

bool inside(const Room& r, const Eigen::Vector2d& p, double margin) {
  const Eigen::Vector2d q = p - r.origin;
  return q.x() >= -margin && q.y() >= -margin && q.x() <= r.size.x() + margin && q.y() <= r.size.y() + margin;
}

char item_kind_for(const std::string& name) {
  const char c = static_cast<char>(std::tolower(static_cast<unsigned char>(name.empty() ? 'o' : name[0])));
  if (c == 'w') return 'W';
  if (c == 'd') return 'D';
  if (c == 'p') return 'p';
  return c;
}

// Distance from point p to the axis-aligned rectangle (0 inside).
double rect_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& centre, const Eigen::Vector2d& size) {
  const Eigen::Vector2d d = ((p - centre).cwiseAbs() - size / 2).cwiseMax(0.0);
  return d.norm();
}

std::vector<std::string> string_list(const YamlChecker& c, const YAML::Node& n, const std::string& path,
                                     std::size_t max) {
  if (!n.IsSequence()) c.fail(n, path, "expected a sequence of at most " + std::to_string(max) + " strings, got " + YamlChecker::kind(n));
  if (n.size() > max) c.fail(n, path, "at most " + std::to_string(max) + " entries, got " + std::to_string(n.size()));
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(c.string(n[i], path + "[" + std::to_string(i) + "]"));
  return out;
}

Eigen::Vector2d vec2(const YamlChecker& c, const YAML::Node& n, const std::string& path) {
  const std::vector<double> v = c.numbers(n, path, 2);
  return {v[0], v[1]};
}

Eigen::Vector2d positive_size(const YamlChecker& c, const YAML::Node& n, const std::string& path) {
  const Eigen::Vector2d s = vec2(c, n, path);
  if (!(s.x() > 0 && s.y() > 0)) c.fail(n, path, "sizes must be > 0");
  if (s.x() > 99.99 || s.y() > 99.99) c.fail(n, path, "sizes must be at most 99.99 m (the payload's 4 digits of cm)");
  return s;
}

}  // namespace

// ---------------------------------------------------------------- derived payloads

payload::NavigationLandmark Scenario::navigation_payload(std::size_t r) const {
  if (r >= rooms.size()) throw Error("scenario: room index out of range");
  const Room& room = rooms[r];
  payload::NavigationLandmark nav;
  const int L = to_cm(room.size.x()), W = to_cm(room.size.y());
  nav.room_length_cm = L;
  nav.room_width_cm = W;
  nav.items.push_back({'w', 1, {0, 0, L, 0}});
  nav.items.push_back({'w', 2, {L, 0, L, W}});
  nav.items.push_back({'w', 3, {L, W, 0, W}});
  nav.items.push_back({'w', 4, {0, W, 0, 0}});
  int door_number = 0;
  for (const Door& d : doors) {
    if (d.rooms[0] != r && d.rooms[1] != r) continue;
    const Eigen::Vector2d q = d.centre - room.origin;
    const int wall = nearest_wall(room, d.centre).second;
    const int orientation = (wall == 1 || wall == 3) ? payload::kDoorNorthSouth : payload::kDoorEastWest;
    nav.items.push_back({'d', ++door_number % 10, {std::clamp(to_cm(q.x()), 0, L), std::clamp(to_cm(q.y()), 0, W),
                                                   to_cm(d.width), orientation}});
  }
  std::map<char, int> numbers;
  for (const Obstacle& o : room.obstacles) {
    const char k = item_kind_for(o.name);
    // Objects are centre and half extents (docs/payload.md, the paper's table 3).
    nav.items.push_back({k, ++numbers[k] % 10,
                         {to_cm(o.centre.x()), to_cm(o.centre.y()), to_cm(o.size.x() / 2), to_cm(o.size.y() / 2)}});
  }
  for (const LandmarkSpec& l : landmarks) {
    if (l.room != r || l.kind != map::LandmarkKind::Navigation) continue;
    const Eigen::Vector2d q = Eigen::Vector2d(l.world_T_floor.x, l.world_T_floor.y) - room.origin;
    int facing = static_cast<int>(std::lround(rad2deg(l.world_T_floor.yaw)));
    facing = ((facing % 360) + 360) % 360;
    nav.items.push_back({'P', 1, {std::clamp(to_cm(q.x()), 0, L), std::clamp(to_cm(q.y()), 0, W),
                                  to_cm(setup.landmark_height), facing}});
  }
  return nav;
}

std::string Scenario::payload_text(std::size_t i) const {
  if (i >= landmarks.size()) throw Error("scenario: landmark index out of range");
  const LandmarkSpec& l = landmarks[i];
  auto enc = l.kind == map::LandmarkKind::Object ? payload::encode(l.object) : payload::encode(navigation_payload(l.room));
  if (!enc) throw Error(source + ": landmark " + label(i) + ": " + enc.error.to_string());
  return enc.value->text;
}

std::string Scenario::label(std::size_t i) const {
  const LandmarkSpec& l = landmarks.at(i);
  if (l.kind == map::LandmarkKind::Object) return l.object.name;
  return rooms.at(l.room).name + " navigation";
}

std::size_t Scenario::room_at(const Eigen::Vector2d& p) const {
  std::size_t best = 0;
  double best_d = 1e300;
  for (std::size_t r = 0; r < rooms.size(); ++r) {
    const Eigen::Vector2d c = rooms[r].origin + rooms[r].size / 2;
    const double d = rect_distance(p, c, rooms[r].size);
    if (d < best_d) {
      best_d = d;
      best = r;
    }
  }
  return best;
}

// ---------------------------------------------------------------- parsing

Scenario parse_scenario(std::string_view yaml_text, const std::string& source, const std::filesystem::path& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml_text));
  } catch (const YAML::Exception& e) {
    std::string where = source;
    if (e.mark.line >= 0) where += ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1);
    throw Error(where + ": YAML syntax error: " + e.msg);
  }
  const YamlChecker c(source);
  c.map(root, "");
  c.only_keys(root, "", {"name", "camera", "robot", "landmark_height", "rooms", "doors", "landmarks"});
  Scenario s;
  s.source = source;
  s.name = c.string(c.require(root, "", "name"), "name");
  if (s.name.empty()) c.fail(root["name"], "name", "must not be empty");

  // camera and robot
  const YAML::Node cam = c.require(root, "", "camera");
  const std::string cam_name = c.string(cam, "camera");
  if (cam_name == "paper") {
    s.setup.camera = camera::paper_camera();
  } else {
    const std::filesystem::path p = std::filesystem::path(cam_name).is_absolute() ? std::filesystem::path(cam_name) : base_dir / cam_name;
    try {
      s.setup.camera = camera::read_camera_info(p);
    } catch (const Error& e) {
      c.fail(cam, "camera", e.what());
    }
  }
  const YAML::Node robot = c.require(root, "", "robot");
  c.map(robot, "robot");
  c.only_keys(robot, "robot", {"start", "camera_forward", "camera_height"});
  const YAML::Node start = c.require(robot, "robot", "start");
  const std::vector<double> st = c.numbers(start, "robot.start", 3);
  s.world_T_start = {st[0], st[1], robot::wrap_angle(deg2rad(st[2]))};
  double forward = 0.10, height = 0.35;
  if (robot["camera_forward"]) forward = c.number(robot["camera_forward"], "robot.camera_forward");
  if (robot["camera_height"]) height = c.number(robot["camera_height"], "robot.camera_height");
  if (!(height > 0.05 && height < 3.0)) c.fail(robot["camera_height"], "robot.camera_height", "must be in (0.05, 3) m");
  if (!(std::abs(forward) < 1.0)) c.fail(robot["camera_forward"], "robot.camera_forward", "must be within +-1 m");
  s.setup.robot_T_cam = servo::Setup::default_robot_T_cam(forward, height);
  const YAML::Node lh = c.require(root, "", "landmark_height");
  s.setup.landmark_height = c.number(lh, "landmark_height");
  if (!(s.setup.landmark_height > 0.15 && s.setup.landmark_height < 3.0)) c.fail(lh, "landmark_height", "must be in (0.15, 3) m");
  if (std::string why = s.setup.validate(); !why.empty()) c.fail(robot, "robot", why);

  // rooms
  const YAML::Node rooms = c.require(root, "", "rooms");
  if (!rooms.IsSequence() || rooms.size() == 0) c.fail(rooms, "rooms", "expected a non-empty sequence, got " + YamlChecker::kind(rooms));
  std::map<std::string, std::size_t> room_index;
  for (std::size_t i = 0; i < rooms.size(); ++i) {
    const YAML::Node n = rooms[i];
    const std::string p = index_path("rooms", i);
    c.map(n, p);
    c.only_keys(n, p, {"name", "origin", "size", "furniture"});
    Room r;
    r.line = n.Mark().line + 1;
    r.name = c.string(c.require(n, p, "name"), p + ".name");
    if (r.name.empty() || r.name.size() > 8) c.fail(n["name"], p + ".name", "1 to 8 characters (the payload's room field)");
    for (char ch : r.name)
      if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '_' && ch != '-')
        c.fail(n["name"], p + ".name", "letters, digits, '_' and '-' only");
    if (room_index.count(r.name)) c.fail(n["name"], p + ".name", "duplicate room name '" + r.name + "'");
    r.origin = vec2(c, c.require(n, p, "origin"), p + ".origin");
    r.size = positive_size(c, c.require(n, p, "size"), p + ".size");
    if (const YAML::Node f = n["furniture"]) {
      if (!f.IsSequence()) c.fail(f, p + ".furniture", "expected a sequence, got " + YamlChecker::kind(f));
      for (std::size_t k = 0; k < f.size(); ++k) {
        const std::string q = p + "." + index_path("furniture", k);
        c.map(f[k], q);
        c.only_keys(f[k], q, {"name", "centre", "size"});
        Obstacle o;
        o.line = f[k].Mark().line + 1;
        o.name = c.string(c.require(f[k], q, "name"), q + ".name");
        if (o.name.empty() || !std::isalpha(static_cast<unsigned char>(o.name[0])))
          c.fail(f[k]["name"], q + ".name", "must start with a letter (its initial is the payload item's kind)");
        if (std::tolower(static_cast<unsigned char>(o.name[0])) == 'p')
          c.fail(f[k]["name"], q + ".name", "must not start with 'p' ('P' is the placement item; a reader of the plain format would confuse them)");
        o.centre = vec2(c, c.require(f[k], q, "centre"), q + ".centre");
        o.size = positive_size(c, c.require(f[k], q, "size"), q + ".size");
        const Eigen::Vector2d lo = o.centre - o.size / 2, hi = o.centre + o.size / 2;
        if (lo.x() < -1e-9 || lo.y() < -1e-9 || hi.x() > r.size.x() + 1e-9 || hi.y() > r.size.y() + 1e-9)
          c.fail(f[k], q, "outside the room (room frame: [0, " + std::to_string(r.size.x()) + "] x [0, " + std::to_string(r.size.y()) + "])");
        r.obstacles.push_back(o);
      }
    }
    for (std::size_t j = 0; j < s.rooms.size(); ++j) {
      const Room& o = s.rooms[j];
      const Eigen::Vector2d lo = r.origin.cwiseMax(o.origin), hi = (r.origin + r.size).cwiseMin(o.origin + o.size);
      if (hi.x() - lo.x() > 1e-6 && hi.y() - lo.y() > 1e-6) c.fail(n, p, "overlaps room '" + o.name + "'");
    }
    room_index[r.name] = s.rooms.size();
    s.rooms.push_back(r);
  }
  auto find_room = [&](const YAML::Node& n, const std::string& p) {
    const std::string name = c.string(n, p);
    auto it = room_index.find(name);
    if (it == room_index.end()) c.fail(n, p, "no room named '" + name + "'");
    return it->second;
  };

  // doors
  if (const YAML::Node doors = root["doors"]) {
    if (!doors.IsSequence()) c.fail(doors, "doors", "expected a sequence, got " + YamlChecker::kind(doors));
    for (std::size_t i = 0; i < doors.size(); ++i) {
      const YAML::Node n = doors[i];
      const std::string p = index_path("doors", i);
      c.map(n, p);
      c.only_keys(n, p, {"rooms", "centre", "width"});
      Door d;
      d.line = n.Mark().line + 1;
      const YAML::Node rs = c.require(n, p, "rooms");
      if (!rs.IsSequence() || rs.size() != 2) c.fail(rs, p + ".rooms", "expected the names of the 2 rooms it joins");
      d.rooms = {find_room(rs[0], p + ".rooms[0]"), find_room(rs[1], p + ".rooms[1]")};
      if (d.rooms[0] == d.rooms[1]) c.fail(rs, p + ".rooms", "a door joins two different rooms");
      d.centre = vec2(c, c.require(n, p, "centre"), p + ".centre");
      d.width = c.number(c.require(n, p, "width"), p + ".width");
      if (!(d.width >= 0.6 && d.width <= 3.0)) c.fail(n["width"], p + ".width", "must be in [0.6, 3] m (the robot must pass)");
      int walls[2];
      for (int k = 0; k < 2; ++k) {
        const Room& room = s.rooms[d.rooms[k]];
        const auto [dist, wall] = nearest_wall(room, d.centre);
        if (dist > kOnWall || !inside(room, d.centre, kOnWall))
          c.fail(n["centre"], p + ".centre", "not on a wall of room '" + room.name + "'");
        walls[k] = wall;
        const Eigen::Vector2d q = d.centre - room.origin;
        const double along = (wall == 1 || wall == 3) ? q.y() : q.x();
        const double extent = (wall == 1 || wall == 3) ? room.size.y() : room.size.x();
        if (along - d.width / 2 < 0.1 || along + d.width / 2 > extent - 0.1)
          c.fail(n, p, "the opening does not fit in the wall of room '" + room.name + "'");
      }
      if ((walls[0] + 2) % 4 != walls[1]) c.fail(n["centre"], p + ".centre", "the two rooms do not share this wall");
      s.doors.push_back(d);
    }
  }

  // landmarks
  const YAML::Node lms = c.require(root, "", "landmarks");
  if (!lms.IsSequence() || lms.size() == 0) c.fail(lms, "landmarks", "expected a non-empty sequence, got " + YamlChecker::kind(lms));
  std::set<int> ids;
  std::vector<int> navigation_count(s.rooms.size(), 0);
  std::vector<YAML::Node> landmark_nodes;
  for (std::size_t i = 0; i < lms.size(); ++i) {
    const YAML::Node n = lms[i];
    const std::string p = index_path("landmarks", i);
    c.map(n, p);
    LandmarkSpec l;
    l.line = n.Mark().line + 1;
    const std::string type = c.string(c.require(n, p, "type"), p + ".type");
    if (type == "navigation") {
      l.kind = map::LandmarkKind::Navigation;
      c.only_keys(n, p, {"type", "room", "position", "facing"});
    } else if (type == "object") {
      l.kind = map::LandmarkKind::Object;
      c.only_keys(n, p, {"type", "room", "position", "facing", "id", "name", "size_cm", "related", "attributes"});
    } else {
      c.fail(n["type"], p + ".type", "expected 'navigation' or 'object', got '" + type + "'");
    }
    l.room = find_room(c.require(n, p, "room"), p + ".room");
    const Room& room = s.rooms[l.room];
    const YAML::Node pos = c.require(n, p, "position");
    const Eigen::Vector2d xy = vec2(c, pos, p + ".position");
    const YAML::Node fac = c.require(n, p, "facing");
    const double facing = robot::wrap_angle(deg2rad(c.number(fac, p + ".facing")));
    l.world_T_floor = {xy.x(), xy.y(), facing};
    if (!inside(room, xy, 1e-6)) c.fail(pos, p + ".position", "outside room '" + room.name + "'");
    // Facing into the room: a step of 0.5 m along the face's normal stays inside.
    const Eigen::Vector2d ahead = xy + 0.5 * Eigen::Vector2d(std::cos(facing), std::sin(facing));
    if (!inside(room, ahead, -0.05)) c.fail(fac, p + ".facing", "the landmark does not face into room '" + room.name + "'");
    if (l.kind == map::LandmarkKind::Navigation) {
      if (nearest_wall(room, xy).first > kOnWall)
        c.fail(pos, p + ".position", "a navigation landmark hangs on a wall of its room (within 5 cm)");
      ++navigation_count[l.room];
    } else {
      payload::ObjectLandmark& o = l.object;
      const YAML::Node idn = c.require(n, p, "id");
      const long long id = c.integer(idn, p + ".id");
      if (id < 0 || id > 999) c.fail(idn, p + ".id", "must be 0..999");
      if (!ids.insert(static_cast<int>(id)).second) c.fail(idn, p + ".id", "duplicate object id " + std::to_string(id));
      o.id = static_cast<int>(id);
      o.name = c.string(c.require(n, p, "name"), p + ".name");
      const YAML::Node sz = c.require(n, p, "size_cm");
      const std::vector<double> v = c.numbers(sz, p + ".size_cm", 3);
      for (double x : v)
        if (x < 0 || x > 999 || x != std::floor(x)) c.fail(sz, p + ".size_cm", "whole centimetres 0..999");
      o.length_cm = static_cast<int>(v[0]);
      o.width_cm = static_cast<int>(v[1]);
      o.height_cm = static_cast<int>(v[2]);
      if (n["related"]) {
        const auto r = string_list(c, n["related"], p + ".related", 3);
        for (std::size_t k = 0; k < r.size(); ++k) o.related[k] = r[k];
      }
      if (n["attributes"]) {
        const auto a = string_list(c, n["attributes"], p + ".attributes", 3);
        for (std::size_t k = 0; k < a.size(); ++k) o.attributes[k] = a[k];
      }
      o.room = room.name;
      auto enc = payload::encode(o);
      if (!enc) c.fail(n, p, "payload: " + enc.error.to_string());
    }
    landmark_nodes.push_back(n);
    s.landmarks.push_back(l);
  }
  for (std::size_t r = 0; r < s.rooms.size(); ++r) {
    if (navigation_count[r] != 1) {
      YAML::Node at = rooms[r];
      c.fail(at, index_path("rooms", r), "room '" + s.rooms[r].name + "' needs exactly one navigation landmark, has " +
                                             std::to_string(navigation_count[r]));
    }
    const payload::NavigationLandmark nav = s.navigation_payload(r);
    if (nav.items.size() > payload::kMaxNavItems) {
      YAML::Node at = rooms[r];
      c.fail(at, index_path("rooms", r), "its navigation payload needs " + std::to_string(nav.items.size()) +
                                             " items (4 walls, doors, furniture, the placement); the QR code holds " +
                                             std::to_string(payload::kMaxNavItems));
    }
    auto enc = payload::encode(nav);
    if (!enc) c.fail(rooms[r], index_path("rooms", r), "navigation payload: " + enc.error.to_string());
  }
  // Reading poses and the start must be clear of furniture and walls (the robot could not stand there).
  const double clearance = 0.25;  // the tour's robot radius (0.20 m) and planning margin (0.05 m)
  auto blocked = [&](std::size_t r, const Eigen::Vector2d& world) -> std::string {
    const Room& room = s.rooms[r];
    for (const Obstacle& o : room.obstacles)
      if (rect_distance(world - room.origin, o.centre, o.size) < clearance) return "the " + o.name;
    const Eigen::Vector2d q = world - room.origin;
    if (q.x() < clearance || q.y() < clearance || q.x() > room.size.x() - clearance || q.y() > room.size.y() - clearance)
      return "a wall";
    return {};
  };
  const double reading = 0.8 + s.setup.robot_T_cam.translation().x();
  for (std::size_t i = 0; i < s.landmarks.size(); ++i) {
    const LandmarkSpec& l = s.landmarks[i];
    const Eigen::Vector2d at = Eigen::Vector2d(l.world_T_floor.x, l.world_T_floor.y) +
                               reading * Eigen::Vector2d(std::cos(l.world_T_floor.yaw), std::sin(l.world_T_floor.yaw));
    if (std::string b = blocked(l.room, at); !b.empty())
      c.fail(landmark_nodes[i], index_path("landmarks", i), "its reading pose (0.8 m in front) is blocked by " + b);
  }
  const Eigen::Vector2d st_xy(s.world_T_start.x, s.world_T_start.y);
  const std::size_t sr = s.room_at(st_xy);
  if (!inside(s.rooms[sr], st_xy, 0.0)) c.fail(start, "robot.start", "not inside any room");
  if (std::string b = blocked(sr, st_xy); !b.empty()) c.fail(start, "robot.start", "blocked by " + b);
  return s;
}

Scenario load_scenario(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open the scenario file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_scenario(ss.str(), path.string(), path.parent_path());
}

Scenario default_scenario() { return parse_scenario(default_scenario_yaml(), "default scenario (scenarios/home.yaml)"); }

}  // namespace qrl::tour

// Shared fixtures of the map stage's tests.
#pragma once

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "qrlandmark/payload.hpp"

namespace qrl::map::test {

// A 4 m x 3 m room: 4 walls on its sides, an east-west door (0.9 m) in the south wall, a north-south
// door (0.8 m) in the east wall, a bed b1 and a table t1, and the landmark's placement on the west
// wall facing east. 9 items, the standard's maximum.
inline payload::NavigationLandmark test_room() {
  payload::NavigationLandmark room;
  room.room_length_cm = 400;
  room.room_width_cm = 300;
  room.items = {
      {'w', 1, {0, 0, 400, 0}},     {'w', 2, {400, 0, 400, 300}}, {'w', 3, {400, 300, 0, 300}},
      {'w', 4, {0, 300, 0, 0}},     {'d', 1, {200, 0, 90, 1}},    {'d', 2, {400, 150, 80, 0}},
      {'b', 1, {100, 200, 50, 30}}, {'t', 1, {300, 100, 40, 20}}, {'P', 1, {0, 150, 120, 0}},
  };
  return room;
}

// The same room as payload text.
inline const char* kTestRoomText =
    "xy:0400,0300"
    "w10000 0000 0400 0000"
    "w20400 0000 0400 0300"
    "w30400 0300 0000 0300"
    "w40000 0300 0000 0000"
    "d10200 0000 0090 0001"
    "d20400 0150 0080 0000"
    "b10100 0200 0050 0030"
    "t10300 0100 0040 0020"
    "P10000 0150 0120 0000"
    "000";

inline const char* kFridgeText =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

inline payload::ObjectLandmark fridge() {
  payload::ObjectLandmark o;
  o.id = 1;
  o.name = "fridge";
  o.length_cm = 60;
  o.width_cm = 70;
  o.height_cm = 180;
  o.related = {"cup", "bottle", "milk"};
  o.room = "kitchen";
  o.attributes = {"cold", "white", "tall"};
  return o;
}

// JSON equality with numbers compared to `tol` (a rotation through a matrix and back keeps its value,
// not always its last bit).
inline bool json_near(const nlohmann::json& a, const nlohmann::json& b, double tol = 1e-15) {
  if (a.is_number() && b.is_number()) return std::abs(a.get<double>() - b.get<double>()) <= tol;
  if (a.type() != b.type() || a.size() != b.size()) return false;
  if (a.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (!b.contains(it.key()) || !json_near(*it, b[it.key()], tol)) return false;
    }
    return true;
  }
  if (a.is_array()) {
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!json_near(a[i], b[i], tol)) return false;
    }
    return true;
  }
  return a == b;
}

// A fresh folder under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("qrl_map_test_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

}  // namespace qrl::map::test

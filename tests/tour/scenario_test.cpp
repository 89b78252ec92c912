// The tour's scenario reader (strict YAML with positions), the payloads it derives, and the grids
// and planner the tour uses.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <array>
#include <fstream>
#include <sstream>
#include <string>

#include "qrlandmark/tour.hpp"

namespace {

using qrl::tour::Scenario;

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const std::string kTwoRooms = read(std::string(QRL_SOURCE_DIR) + "/tests/tour/data/two_rooms.yaml");

// The text with the first occurrence of `from` replaced by `to` (the test must find it).
std::string with(const std::string& text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  if (at == std::string::npos) ADD_FAILURE() << "mutation target not found: " << from;
  std::string out = text;
  if (at != std::string::npos) out.replace(at, from.size(), to);
  return out;
}

std::string error_of(const std::string& yaml) {
  try {
    qrl::tour::parse_scenario(yaml, "s.yaml");
  } catch (const qrl::Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Scenario, DefaultHomeParsesAndEveryPayloadFitsTheStandard) {
  const Scenario s = qrl::tour::default_scenario();
  EXPECT_EQ(s.rooms.size(), 3u);
  EXPECT_EQ(s.doors.size(), 2u);
  EXPECT_EQ(s.landmarks.size(), 9u);
  int navigation = 0;
  for (std::size_t i = 0; i < s.landmarks.size(); ++i) {
    const std::string text = s.payload_text(i);
    auto parsed = qrl::payload::parse(text);
    ASSERT_TRUE(parsed) << s.label(i) << ": " << parsed.error.to_string();
    if (s.landmarks[i].kind == qrl::map::LandmarkKind::Navigation) {
      ++navigation;
      const auto& nav = std::get<qrl::payload::NavigationLandmark>(*parsed.value);
      EXPECT_LE(nav.items.size(), qrl::payload::kMaxNavItems);
      // The placement item is the landmark itself, in the room frame.
      const auto placement = qrl::map::find_placement(nav);
      ASSERT_TRUE(placement);
      const auto& room = s.rooms[s.landmarks[i].room];
      EXPECT_NEAR(placement->translation().x(), s.landmarks[i].world_T_floor.x - room.origin.x(), 0.005);
      EXPECT_NEAR(placement->translation().y(), s.landmarks[i].world_T_floor.y - room.origin.y(), 0.005);
      EXPECT_NEAR(placement->translation().z(), s.setup.landmark_height, 0.005);
    }
  }
  EXPECT_EQ(navigation, 3);
}

TEST(Scenario, ADoorIsTheSameWorldPointInBothRoomsPayloads) {
  const Scenario s = qrl::tour::parse_scenario(kTwoRooms, "two_rooms.yaml");
  ASSERT_EQ(s.doors.size(), 1u);
  for (std::size_t r = 0; r < 2; ++r) {
    const auto nav = s.navigation_payload(r);
    int doors = 0;
    for (const auto& it : nav.items) {
      if (it.kind != 'd') continue;
      ++doors;
      EXPECT_NEAR(it.values[0] / 100.0 + s.rooms[r].origin.x(), 3.5, 1e-9);
      EXPECT_NEAR(it.values[1] / 100.0 + s.rooms[r].origin.y(), 1.0, 1e-9);
      EXPECT_EQ(it.values[3], qrl::payload::kDoorNorthSouth);  // in the wall x = 3.5, parallel to y
    }
    EXPECT_EQ(doors, 1);
  }
}

// Furniture becomes object items of centre and half extents, and the grid covers exactly it.
TEST(Scenario, FurnitureIsAnObjectItemOfCentreAndHalfExtents) {
  const Scenario s = qrl::tour::parse_scenario(kTwoRooms, "two_rooms.yaml");
  const auto nav = s.navigation_payload(0);
  const auto fridge = std::find_if(nav.items.begin(), nav.items.end(), [](const auto& it) { return it.kind == 'f'; });
  ASSERT_NE(fridge, nav.items.end());
  EXPECT_EQ(fridge->values, (std::array<int, 4>{260, 265, 35, 35}));  // centre (2.6, 2.65), 0.7 x 0.7 m
  const auto grid = qrl::map::build_grid(nav).grid;
  auto cell = [&](double x, double y) {
    const auto c = grid.cell_of(x, y);
    return c ? grid.at((*c)[0], (*c)[1]) : qrl::map::Cell::Unknown;
  };
  EXPECT_EQ(cell(2.6, 2.65), qrl::map::Cell::Object);
  EXPECT_EQ(cell(2.26, 2.65), qrl::map::Cell::Object);  // 1 cm inside its west side
  EXPECT_EQ(cell(2.20, 2.65), qrl::map::Cell::Free);    // 5 cm outside
  EXPECT_EQ(cell(2.6, 2.24), qrl::map::Cell::Free);
}

TEST(Scenario, MalformedScenariosNameTheLineAndTheField) {
  struct Case {
    std::string yaml, expected;
  };
  const std::vector<Case> cases = {
      {with(kTwoRooms, "landmark_height: 0.35", "landmark_hieght: 0.35"), "s.yaml:8:1: document: unknown key 'landmark_hieght'"},
      {with(kTwoRooms, "size: [3.5, 3.0]", "size: [3.5, -3.0]"), "s.yaml:12:11: rooms[0].size: sizes must be > 0"},
      {with(kTwoRooms, "position: [2.6, 2.3], facing: -90", "position: [2.6, 3.3], facing: -90"),
       "s.yaml:24:45: landmarks[1].position: outside room 'kitchen'"},
      {with(kTwoRooms, "position: [0.0, 1.5], facing: 0", "position: [0.0, 1.5], facing: 180"),
       "landmarks[0].facing: the landmark does not face into room 'kitchen'"},
      {with(kTwoRooms, "position: [2.6, 2.3], facing: -90", "position: [2.6, 2.3], facing: 90"),
       "s.yaml:24:5: landmarks[1]: its reading pose (0.8 m in front) is blocked by the fridge"},
      {with(kTwoRooms, "centre: [3.5, 1.0], width: 0.9", "centre: [3.2, 1.0], width: 0.9"),
       "s.yaml:21:38: doors[0].centre: not on a wall of room 'kitchen'"},
      {with(kTwoRooms, "rooms: [kitchen, hall]", "rooms: [kitchen, attic]"), "doors[0].rooms[1]: no room named 'attic'"},
      {with(kTwoRooms, "  - {type: navigation, room: hall, position: [6.5, 1.4], facing: 180}\n", ""),
       "s.yaml:15:5: rooms[1]: room 'hall' needs exactly one navigation landmark, has 0"},
      {with(kTwoRooms, "centre: [2.0, 2.75], size: [1.2, 0.5]", "centre: [2.0, 1.4], size: [1.2, 0.5]"),
       "landmarks[2]: its reading pose (0.8 m in front) is blocked by the bench"},
      {with(kTwoRooms, "id: 7,", "id: 7000,"), "landmarks[1].id: must be 0..999"},
      {with(kTwoRooms, "start: [1.2, 1.5, 30]", "start: [1.2, 1.5]"), "s.yaml:5:10: robot.start: expected 3 numbers, got 2"},
      {with(kTwoRooms, "name: hall", "name: hallway_nine"), "rooms[1].name: 1 to 8 characters"},
      {with(kTwoRooms, "    furniture:\n      - {name: fridge",
            "    furniture:\n      - {name: a1, centre: [0.5, 0.3], size: [0.2, 0.2]}\n"
            "      - {name: a2, centre: [1.0, 0.3], size: [0.2, 0.2]}\n"
            "      - {name: a3, centre: [1.5, 0.3], size: [0.2, 0.2]}\n"
            "      - {name: a4, centre: [2.0, 0.3], size: [0.2, 0.2]}\n      - {name: fridge"),
       "rooms[0]: its navigation payload needs 11 items"},
      {with(kTwoRooms, "rooms:\n", "rooms: [\n"), "s.yaml:"},  // a YAML syntax error, with its position
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.yaml);
    EXPECT_NE(e.find(c.expected), std::string::npos) << "expected '" << c.expected << "' in: " << e;
  }
}

TEST(Grids, MergingTheRoomsAtTheirTruePlacesGivesTheTrueHome) {
  const Scenario s = qrl::tour::parse_scenario(kTwoRooms, "two_rooms.yaml");
  std::vector<qrl::map::GridResult> grids;
  for (std::size_t r = 0; r < s.rooms.size(); ++r) grids.push_back(qrl::map::build_grid(s.navigation_payload(r)));
  auto agreement = [&](double shift) {
    const auto merged = qrl::tour::merge_grids(
        {{&grids[0].grid, {0, 0, 0}}, {&grids[1].grid, {s.rooms[1].origin.x() + shift, 0, 0}}}, 0.05);
    const auto truth = qrl::tour::truth_grid(s, {0, 0, 0});
    std::size_t known = 0, same = 0;
    for (int y = 0; y < merged.height; ++y)
      for (int x = 0; x < merged.width; ++x) {
        const auto p = merged.centre(x, y);
        const auto c = truth.cell_of(p.x(), p.y());
        const auto t = c ? truth.occupancy_at((*c)[0], (*c)[1]) : qrl::map::Occupancy::Unknown;
        const auto e = merged.occupancy_at(x, y);
        if (e == qrl::map::Occupancy::Unknown && t == qrl::map::Occupancy::Unknown) continue;
        ++known;
        same += e == t;
      }
    return static_cast<double>(same) / known;
  };
  EXPECT_DOUBLE_EQ(agreement(0.0), 1.0);
  EXPECT_LT(agreement(0.3), 0.97);  // a misplaced room shows
  // The door is open in the merged grid: the cell at its centre is free (a door cell).
  const auto merged = qrl::tour::merge_grids({{&grids[0].grid, {0, 0, 0}}, {&grids[1].grid, {3.5, 0, 0}}}, 0.05);
  const auto c = merged.cell_of(3.5, 1.0);
  ASSERT_TRUE(c);
  EXPECT_EQ(merged.at((*c)[0], (*c)[1]), qrl::map::Cell::Door);
}

TEST(Planner, GoesAroundFurnitureAndThroughTheDoorOnly) {
  const Scenario s = qrl::tour::parse_scenario(kTwoRooms, "two_rooms.yaml");
  const auto truth = qrl::tour::truth_grid(s, {0, 0, 0});
  const double clearance = 0.25;
  // From the kitchen to the hall: the path must pass the door (x = 3.5, y in [0.55, 1.45]).
  const auto path = qrl::tour::plan_path(truth, {1.0, 2.0}, {5.5, 2.0}, clearance);
  ASSERT_TRUE(path);
  bool through_door = false;
  for (std::size_t k = 1; k < path->size(); ++k) {
    const Eigen::Vector2d a = (*path)[k - 1], b = (*path)[k];
    // Every segment keeps the clearance: sample it against the occupied cells.
    for (int i = 0; i <= 50; ++i) {
      const Eigen::Vector2d p = a + (b - a) * (i / 50.0);
      const auto c = truth.cell_of(p.x(), p.y());
      ASSERT_TRUE(c);
      EXPECT_EQ(truth.occupancy_at((*c)[0], (*c)[1]), qrl::map::Occupancy::Free) << p.transpose();
      if (std::abs(p.x() - 3.5) < 0.05) {
        through_door = true;
        EXPECT_GT(p.y(), 0.55 + 0.2);
        EXPECT_LT(p.y(), 1.45 - 0.2);
      }
    }
  }
  EXPECT_TRUE(through_door);
  // A goal inside the fridge, or a clearance wider than the door: no path.
  EXPECT_FALSE(qrl::tour::plan_path(truth, {1.0, 2.0}, {2.6, 2.65}, clearance));
  EXPECT_FALSE(qrl::tour::plan_path(truth, {1.0, 2.0}, {5.5, 2.0}, 0.5));
}

}  // namespace

// Adversarial landmarks (issue 9): payloads that are well-formed but absurd, and structs built in code
// that the parser would refuse. The map builders reject them or clamp them with a warning; none is
// trusted blindly (docs/reliability.md says what the robot does with each).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/map.hpp"
#include "qrlandmark/payload.hpp"

namespace qrl::map {
namespace {

using payload::NavItem;
using payload::NavigationLandmark;

bool has_warning(const std::vector<std::string>& warnings, const std::string& text) {
  for (const auto& w : warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

NavigationLandmark small_room() {
  NavigationLandmark n;
  n.room_length_cm = 500;
  n.room_width_cm = 400;
  n.items = {NavItem{'w', 1, {0, 0, 500, 0}}};
  return n;
}

// A 99.99 m object in a 5 m room (valid payload: its centre is in the room) does not blow the map up
// to 200 m: it is clipped at the room's edge (plus half a wall), with a warning.
TEST(Adversarial, HugeObjectIsClippedToTheRoom) {
  NavigationLandmark n = small_room();
  n.items.push_back(NavItem{'b', 1, {250, 200, 9999, 9999}});
  const std::string text = payload::encode(n).value->text;
  ASSERT_TRUE(payload::parse(text)) << "the payload itself is valid";
  const GridResult r = build_grid(n);
  EXPECT_TRUE(has_warning(r.warnings, "object b1 reaches beyond the room")) << ::testing::PrintToString(r.warnings);
  // Room 5 x 4 m + the wall's half thickness + 1 border cell each side at 0.05 m.
  EXPECT_EQ(r.grid.width, 104);  // 5.1 m / 0.05 + 2
  EXPECT_EQ(r.grid.height, 84);  // 4.1 m / 0.05 + 2
  EXPECT_EQ(r.grid.at(50, 40), Cell::Object);
  EXPECT_EQ(r.grid.at(0, 0), Cell::Unknown) << "the border stays unknown";
}

TEST(Adversarial, HugeDoorIsClippedToTheRoom) {
  NavigationLandmark n = small_room();
  n.items.push_back(NavItem{'d', 1, {250, 0, 9999, payload::kDoorEastWest}});
  const GridResult r = build_grid(n);
  EXPECT_TRUE(has_warning(r.warnings, "door d1 reaches beyond the room")) << ::testing::PrintToString(r.warnings);
  EXPECT_EQ(r.grid.width, 104);  // 5.1 m / 0.05 + 2
}

// An object or a door that stays within the room is drawn as before, without a warning.
TEST(Adversarial, ObjectInsideTheRoomIsNotClipped) {
  NavigationLandmark n = small_room();
  n.items.push_back(NavItem{'b', 1, {100, 200, 50, 30}});
  const GridResult r = build_grid(n);
  EXPECT_FALSE(has_warning(r.warnings, "beyond the room"));
}

// Zero sizes: a zero-extent object covers no cell (warning, nothing drawn); a 0 cm room is refused by
// the parser and by the builder.
TEST(Adversarial, ZeroSizes) {
  NavigationLandmark n = small_room();
  n.items.push_back(NavItem{'b', 1, {100, 200, 0, 0}});
  const GridResult r = build_grid(n);
  EXPECT_TRUE(has_warning(r.warnings, "covers no cell centre"));
  EXPECT_EQ(r.grid.counts().occupied, build_grid(small_room()).grid.counts().occupied);
  EXPECT_FALSE(payload::parse("xy:0000,0400000"));
  NavigationLandmark zero = small_room();
  zero.room_width_cm = 0;
  EXPECT_THROW(build_grid(zero), Error);
}

// The largest room the format allows at the default resolution is a 2002 x 2002 grid (4 M cells),
// fine; at 1 mm it would be 10^8 cells: refused instead of allocating gigabytes.
TEST(Adversarial, HugeRoom) {
  NavigationLandmark n;
  n.room_length_cm = n.room_width_cm = 9999;
  EXPECT_EQ(build_grid(n).grid.width, 2002);
  GridOptions fine;
  fine.resolution = 0.001;
  fine.wall_thickness = 0.001;
  EXPECT_THROW(build_grid(n, fine), Error);
}

// Structs built in code are held to the parser's rules: an item outside the room, 1000 items, two
// placements are refused with the rule that failed.
TEST(Adversarial, StructsThePayloadWouldRefuseAreRejected) {
  NavigationLandmark outside = small_room();
  outside.items.push_back(NavItem{'b', 1, {9000, 200, 10, 10}});
  try {
    build_grid(outside);
    FAIL() << "an object outside the room was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("refused"), std::string::npos) << e.what();
  }
  NavigationLandmark many = small_room();
  for (int i = 0; i < 1000; ++i) many.items.push_back(NavItem{'b', i % 10, {100, 100, 10, 10}});
  EXPECT_THROW(build_grid(many), Error);
  NavigationLandmark two = small_room();
  two.items.push_back(NavItem{'P', 1, {250, 0, 150, 90}});
  two.items.push_back(NavItem{'P', 2, {0, 200, 150, 0}});
  EXPECT_THROW(build_grid(two), Error);
  // The text of 1000 items: longer than the QR code holds, refused by the parser.
  std::string text = "xy:0500,0400";
  for (int i = 0; i < 1000; ++i) text += "b10100 0100 0010 0010";
  EXPECT_FALSE(payload::parse(text + "000"));
}

ObjectReading object_reading(int id, int l, int w, int h) {
  ObjectReading r;
  r.object.id = id;
  r.object.name = "thing";
  r.object.length_cm = l;
  r.object.width_cm = w;
  r.object.height_cm = h;
  r.object.room = "lab";
  r.source = "test";
  return r;
}

TEST(Adversarial, ObjectSizesZeroOrHugeAreMergedWithAWarning) {
  SemanticMap m;
  MergeResult r = m.merge(object_reading(1, 0, 0, 0), 1.0);
  EXPECT_EQ(r.outcome, MergeOutcome::Added);
  EXPECT_TRUE(has_warning(r.warnings, "zero dimension"));
  r = m.merge(object_reading(2, 999, 999, 999), 1.0);
  EXPECT_TRUE(has_warning(r.warnings, "implausible"));
  r = m.merge(object_reading(3, 60, 70, 180), 1.0);
  EXPECT_TRUE(r.warnings.empty());
}

TEST(Adversarial, ObjectStructsThePayloadWouldRefuseAreRejected) {
  SemanticMap m;
  EXPECT_THROW(m.merge(object_reading(5000, 1, 1, 1), 1.0), Error);   // id beyond 999
  EXPECT_THROW(m.merge(object_reading(1, -5, 1, 1), 1.0), Error);     // negative size
  EXPECT_THROW(m.merge(object_reading(1, 1000, 1, 1), 1.0), Error);   // beyond the format
  ObjectReading bad_pose = object_reading(1, 1, 1, 1);
  bad_pose.map_T_landmark = Eigen::Isometry3d::Identity();
  bad_pose.map_T_landmark->translation().x() = std::nan("");
  EXPECT_THROW(m.merge(bad_pose, 1.0), Error);
  bad_pose.map_T_landmark = Eigen::Isometry3d::Identity();
  bad_pose.map_T_landmark->linear() *= 2.0;
  EXPECT_THROW(m.merge(bad_pose, 1.0), Error);
  EXPECT_TRUE(m.objects().empty());
}

// 1000 readings of one id that contradict each other: the first is kept, every other one is a
// conflict that changes nothing; 1000 distinct ids (all the format has) are 1000 entries.
TEST(Adversarial, AThousandReadings) {
  SemanticMap m;
  for (int i = 0; i < 1000; ++i) {
    ObjectReading r = object_reading(7, 10, 10, 10);
    r.object.name = std::to_string(i);
    r.object.name.insert(r.object.name.begin(), 't');  // (not "t" + ...: GCC 12's false -Wrestrict)
    m.merge(r, 1.0 + i);
  }
  ASSERT_EQ(m.objects().size(), 1u);
  EXPECT_EQ(m.objects()[0].object.name, "t0");
  EXPECT_EQ(m.objects()[0].times_seen, 1);
  EXPECT_EQ(m.conflicts().size(), 999u);
  SemanticMap all;
  for (int i = 0; i < 1000; ++i) all.merge(object_reading(i, 10, 10, 10), 1.0);
  EXPECT_EQ(all.objects().size(), 1000u);
}

}  // namespace
}  // namespace qrl::map

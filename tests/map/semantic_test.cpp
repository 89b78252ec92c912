// The semantic map: merge policy, JSON file, readings input.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "map_test_support.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {
namespace {

using nlohmann::json;
using test::fridge;

constexpr double kNow = 1.7e9;

// The fridge's landmark on its door, 1.2 m up at (3, 2), facing west.
Eigen::Isometry3d fridge_pose(double dx = 0.0) {
  Eigen::Isometry3d T = placement_pose({'P', 1, {300, 200, 120, 180}});
  T.translation().x() += dx;
  return T;
}

ObjectReading reading(std::optional<double> stamp, double dx = 0.0) {
  return {fridge(), fridge_pose(dx), std::nullopt, stamp, "test"};
}

TEST(Semantic, SameReadingTwiceIsOneEntry) {
  SemanticMap map;
  EXPECT_EQ(map.merge(reading(100.0), kNow).outcome, MergeOutcome::Added);
  const json before = map.to_json();
  EXPECT_EQ(map.merge(reading(100.0), kNow).outcome, MergeOutcome::Duplicate);
  ASSERT_EQ(map.objects().size(), 1u);
  EXPECT_EQ(map.to_json(), before);  // idempotent: nothing changed
  const SemanticEntry& e = map.objects()[0];
  EXPECT_EQ(e.times_seen, 1);
  EXPECT_EQ(e.object, fridge());
  EXPECT_TRUE(e.map_T_landmark->isApprox(fridge_pose(), 1e-12));
  EXPECT_TRUE(e.size_m().isApprox(Eigen::Vector3d(0.6, 0.7, 1.8)));

  // Seen again later: still one entry, seen twice, the same pose.
  EXPECT_EQ(map.merge(reading(200.0), kNow).outcome, MergeOutcome::Updated);
  ASSERT_EQ(map.objects().size(), 1u);
  EXPECT_EQ(map.objects()[0].times_seen, 2);
  EXPECT_EQ(map.objects()[0].pose_readings, 2);
  EXPECT_DOUBLE_EQ(map.objects()[0].first_seen, 100.0);
  EXPECT_DOUBLE_EQ(map.objects()[0].last_seen, 200.0);
  EXPECT_EQ(map.objects()[0].stamps, (std::vector<double>{100.0, 200.0}));
  EXPECT_TRUE(map.objects()[0].map_T_landmark->isApprox(fridge_pose(), 1e-12));
  // An unstamped reading is never a duplicate: its time is `now`.
  EXPECT_EQ(map.merge(reading(std::nullopt), kNow).outcome, MergeOutcome::Updated);
  EXPECT_EQ(map.objects()[0].times_seen, 3);
  EXPECT_DOUBLE_EQ(map.objects()[0].last_seen, kNow);
  EXPECT_TRUE(map.conflicts().empty());
}

TEST(Semantic, RunningMeanWithoutCovariance) {
  SemanticMap map;
  map.merge(reading(1.0, 0.00), kNow);
  map.merge(reading(2.0, 0.10), kNow);
  EXPECT_NEAR(map.objects()[0].map_T_landmark->translation().x(), 3.05, 1e-12);
  map.merge(reading(3.0, -0.04), kNow);
  EXPECT_NEAR(map.objects()[0].map_T_landmark->translation().x(), 3.02, 1e-12);
  // Rotations average on the geodesic: readings at +-6 deg of yaw give the middle.
  SemanticMap rot;
  ObjectReading a = reading(1.0), b = reading(2.0);
  a.map_T_landmark->linear() =
      Eigen::AngleAxisd(deg2rad(6), Eigen::Vector3d::UnitZ()) * fridge_pose().linear();
  b.map_T_landmark->linear() =
      Eigen::AngleAxisd(deg2rad(-6), Eigen::Vector3d::UnitZ()) * fridge_pose().linear();
  rot.merge(a, kNow);
  rot.merge(b, kNow);
  EXPECT_TRUE(rot.objects()[0].map_T_landmark->linear().isApprox(fridge_pose().linear(), 1e-12));
}

TEST(Semantic, CovarianceWeightedFusion) {
  SemanticMap map;
  ObjectReading a = reading(1.0), b = reading(2.0, 0.10);
  Matrix6d Pa = Matrix6d::Identity() * 1e-4, Pb = Matrix6d::Identity() * 4e-4;  // 1 cm and 2 cm
  a.covariance = Pa;
  b.covariance = Pb;
  map.merge(a, kNow);
  map.merge(b, kNow);
  const SemanticEntry& e = map.objects()[0];
  // x = xa + Pa / (Pa + Pb) (xb - xa) = 3 + 0.2 * 0.1; P = Pa Pb / (Pa + Pb).
  EXPECT_NEAR(e.map_T_landmark->translation().x(), 3.02, 1e-12);
  ASSERT_TRUE(e.covariance.has_value());
  EXPECT_NEAR((*e.covariance)(0, 0), 1e-4 * 4e-4 / 5e-4, 1e-15);
  EXPECT_NEAR((*e.covariance)(5, 5), 0.8e-4, 1e-15);
  // A reading without a covariance falls back to the running mean and drops the covariance.
  map.merge(reading(3.0, 0.0), kNow);
  EXPECT_FALSE(map.objects()[0].covariance.has_value());
  EXPECT_NEAR(map.objects()[0].map_T_landmark->translation().x(), 3.02 + (3.0 - 3.02) / 3, 1e-12);
}

TEST(Semantic, ConflictsAreReportedNotApplied) {
  SemanticMap map;
  map.merge(reading(1.0), kNow);
  const json stored = map.to_json()["objects"];

  // Same id, another name.
  ObjectReading other = reading(2.0);
  other.object.name = "freezer";
  other.source = "tour.jsonl:7";
  MergeResult r = map.merge(other, kNow);
  EXPECT_EQ(r.outcome, MergeOutcome::Conflict);
  ASSERT_EQ(r.conflicts.size(), 1u);
  EXPECT_EQ(r.conflicts[0].field, "name");
  EXPECT_EQ(r.conflicts[0].stored, "fridge");
  EXPECT_EQ(r.conflicts[0].read, "freezer");
  EXPECT_EQ(r.conflicts[0].source, "tour.jsonl:7");
  EXPECT_EQ(map.objects().size(), 1u);
  EXPECT_EQ(map.to_json()["objects"], stored);
  EXPECT_EQ(map.conflicts().size(), 1u);
  // The same conflicting reading again: reported, not listed twice.
  EXPECT_EQ(map.merge(other, kNow).outcome, MergeOutcome::Conflict);
  EXPECT_EQ(map.conflicts().size(), 1u);

  // Same id and name, another room and size: one conflict per field.
  ObjectReading moved = reading(3.0);
  moved.object.room = "garage";
  moved.object.height_cm = 170;
  r = map.merge(moved, kNow);
  ASSERT_EQ(r.conflicts.size(), 2u);
  EXPECT_EQ(r.conflicts[0].field, "size");
  EXPECT_EQ(r.conflicts[0].read, "60x70x170 cm");
  EXPECT_EQ(r.conflicts[1].field, "room");
  EXPECT_EQ(map.to_json()["objects"], stored);

  // A pose 1 m from the stored one.
  r = map.merge(reading(4.0, 1.0), kNow);
  EXPECT_EQ(r.outcome, MergeOutcome::Conflict);
  ASSERT_EQ(r.conflicts.size(), 1u);
  EXPECT_EQ(r.conflicts[0].field, "pose");
  EXPECT_NE(r.conflicts[0].message.find("1.000 m"), std::string::npos) << r.conflicts[0].message;
  // ... or turned by 30 deg.
  ObjectReading turned = reading(5.0);
  turned.map_T_landmark->linear() =
      Eigen::AngleAxisd(deg2rad(30), Eigen::Vector3d::UnitZ()) * turned.map_T_landmark->linear();
  EXPECT_EQ(map.merge(turned, kNow).outcome, MergeOutcome::Conflict);
  EXPECT_EQ(map.to_json()["objects"], stored);
  EXPECT_EQ(map.conflicts().size(), 5u);
  // A looser tolerance accepts the moved pose.
  MergeOptions loose;
  loose.position_tolerance = 2.0;
  EXPECT_EQ(map.merge(reading(6.0, 1.0), kNow, loose).outcome, MergeOutcome::Updated);
}

TEST(Semantic, ApproachPose) {
  SemanticMap map;
  map.merge(reading(1.0), kNow);
  // Facing west (180 deg) from (3, 2): the approach pose is 0.5 m west, facing east.
  const auto& a = map.objects()[0].approach;
  ASSERT_TRUE(a.has_value());
  EXPECT_NEAR(a->x, 2.5, 1e-12);
  EXPECT_NEAR(a->y, 2.0, 1e-12);
  EXPECT_NEAR(a->yaw, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(map.objects()[0].approach_distance, 0.5);
  // A landmark tilted 45 deg back still has a front; lying face up it has none.
  Eigen::Isometry3d tilted = placement_pose({'P', 1, {100, 100, 50, 90}});
  tilted.linear() = Eigen::AngleAxisd(deg2rad(-45), Eigen::Vector3d::UnitX()) * tilted.linear();
  const auto t = approach_pose(tilted, 1.0);
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR(t->x, 1.0, 1e-12);
  EXPECT_NEAR(t->y, 2.0, 1e-12);
  EXPECT_NEAR(t->yaw, -kPi / 2, 1e-12);
  Eigen::Isometry3d up = Eigen::Isometry3d::Identity();  // z_o = +z
  EXPECT_FALSE(approach_pose(up, 1.0).has_value());
  MergeOptions far;
  far.approach_distance = 1.25;
  SemanticMap m2;
  m2.merge(reading(1.0), kNow, far);
  EXPECT_NEAR(m2.objects()[0].approach->x, 1.75, 1e-12);
}

TEST(Semantic, FindByNameAndOrder) {
  SemanticMap map;
  payload::ObjectLandmark chair = fridge();
  chair.name = "chair";
  chair.id = 9;
  map.merge({chair, {}, {}, 1.0, "a"}, kNow);
  chair.id = 4;
  map.merge({chair, {}, {}, 1.0, "b"}, kNow);
  payload::ObjectLandmark long_name = fridge();
  long_name.id = 2;
  long_name.name = payload::abbreviate("refrigerator");
  map.merge({long_name, {}, {}, 1.0, "c"}, kNow);
  map.merge(reading(1.0), kNow);
  ASSERT_EQ(map.objects().size(), 4u);
  EXPECT_EQ(map.objects()[0].object.id, 1);  // sorted by id
  EXPECT_EQ(map.objects()[3].object.id, 9);
  EXPECT_EQ(map.find_by_name("chair").size(), 2u);
  EXPECT_EQ(map.find_by_name("FRIDGE").size(), 1u);
  ASSERT_EQ(map.find_by_name("refrigerator").size(), 1u);
  EXPECT_EQ(map.find_by_name("refrigerator")[0]->object.id, 2);
  EXPECT_TRUE(map.find_by_name("sofa").empty());
  EXPECT_EQ(map.find(4)->object.name, "chair");
  EXPECT_EQ(map.find(5), nullptr);
}

TEST(Semantic, MisuseThrows) {
  SemanticMap map;
  ObjectReading r = reading(1.0);
  r.covariance = Matrix6d::Identity();
  r.covariance->operator()(0, 1) = 3;
  EXPECT_THROW(map.merge(r, kNow), Error);
  MergeOptions bad;
  bad.position_tolerance = 0;
  EXPECT_NE(bad.validate().find("position_tolerance"), std::string::npos);
  EXPECT_THROW(map.merge(reading(1.0), kNow, bad), Error);
}

// ---------------------------------------------------------------- JSON file
SemanticMap sample_map() {
  SemanticMap map;
  ObjectReading a = reading(100.0);
  a.covariance = Matrix6d::Identity() * 1e-4;
  map.merge(a, kNow);
  payload::ObjectLandmark table = fridge();
  table.id = 7;
  table.name = "table";
  table.related = {"", "cup", ""};
  table.attributes = {};
  map.merge({table, {}, {}, std::nullopt, "t.txt:1"}, kNow);
  ObjectReading c = reading(300.0);
  c.object.room = "hall";
  map.merge(c, kNow);  // a conflict
  return map;
}

// The sample map with the fridge 1 mm away: what json_near must tell apart.
json sample_map_moved() {
  json j = sample_map().to_json();
  j["objects"][0]["map_T_landmark"]["xyz"][0] = 3.001;
  return j;
}

TEST(SemanticJson, RoundTripAndFile) {
  const SemanticMap map = sample_map();
  const json j = map.to_json();
  EXPECT_EQ(j["format"], "qrlandmark semantic map");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["objects"][1]["related"], json::array({"", "cup"}));  // trailing empty slot dropped
  EXPECT_EQ(j["objects"][1]["attributes"], json::array());
  EXPECT_TRUE(j["objects"][1]["map_T_landmark"].is_null());
  EXPECT_TRUE(j["objects"][1]["approach"].is_null());
  EXPECT_DOUBLE_EQ(j["objects"][0]["size"]["height"].get<double>(), 1.8);
  EXPECT_EQ(j["objects"][0]["map_T_landmark"]["covariance"].size(), 36u);
  EXPECT_EQ(j["conflicts"].size(), 1u);
  const SemanticMap back = SemanticMap::from_json(j, "mem");
  EXPECT_TRUE(test::json_near(back.to_json(), j)) << back.to_json().dump() << "\n" << j.dump();
  EXPECT_EQ(back.objects()[1].object.related, (std::array<std::string, 3>{"", "cup", ""}));
  EXPECT_EQ(back.conflicts(), map.conflicts());

  test::TempDir dir;
  save_semantic_map(dir / "semantic_map.json", map);
  EXPECT_TRUE(test::json_near(load_semantic_map(dir / "semantic_map.json").to_json(), j));
  EXPECT_FALSE(test::json_near(load_semantic_map(dir / "semantic_map.json").to_json(), sample_map_moved()));
}

std::string from_json_error(const std::function<void(json&)>& mutate) {
  json j = sample_map().to_json();
  mutate(j);
  try {
    SemanticMap::from_json(j, "m.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SemanticJson, MalformedFilesNameTheJsonPath) {
  struct Case {
    std::function<void(json&)> mutate;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {[](json& j) { j["version"] = 2; }, "m.json: /version: unsupported version"},
      {[](json& j) { j.erase("objects"); }, "m.json: /: missing key 'objects'"},
      {[](json& j) { j["format"] = "x"; }, "m.json: /format"},
      {[](json& j) { j["objects"][0]["size"]["width"] = "70"; },
       "/objects/0/size/width: expected a number, got string"},
      {[](json& j) { j["objects"][0]["size"]["width"] = 0.705; },
       "/objects/0/size/width: expected a whole number"},
      {[](json& j) {
         j["objects"][0]["map_T_landmark"]["quat"] = {0, 0, 1};
       },
       "/objects/0/map_T_landmark/quat: expected an array of 4 elements, got 3"},
      {[](json& j) { j["objects"][0]["map_T_landmark"]["xyz"][2] = nullptr; },
       "/objects/0/map_T_landmark/xyz/2: expected a number, got null"},
      {[](json& j) { j["objects"][0]["map_T_landmark"]["covariance"][1] = 0.5; },
       "/objects/0/map_T_landmark/covariance: covariance is not symmetric"},
      {[](json& j) { j["objects"][0]["seen"].erase("count"); }, "/objects/0/seen: missing key 'count'"},
      {[](json& j) {
         j["objects"][0]["seen"]["stamps"] = {300.0, 100.0};
       },
       "/objects/0/seen/stamps"},
      {[](json& j) { j["objects"][0]["colour"] = "white"; }, "/objects/0: unknown key 'colour'"},
      {[](json& j) { j["objects"][1]["id"] = 1; }, "/objects/1/id: ids must be unique and ascending"},
      {[](json& j) { j["objects"][0]["id"] = 1000; }, "/objects/0/id: expected an integer in 0..999"},
      {[](json& j) { j["objects"][0]["name"] = "fr idge"; }, "/objects/0/name"},
      {[](json& j) {
         j["objects"][0]["related"] = {"a", "b", "c", "d"};
       },
       "/objects/0/related: expected an array of 0..3"},
      {[](json& j) { j["objects"][1]["pose_readings"] = 2; },
       "/objects/1/pose_readings: must be > 0 exactly when"},
      {[](json& j) { j["objects"][0]["approach"].erase("yaw"); }, "/objects/0/approach: missing key 'yaw'"},
      {[](json& j) { j["conflicts"][0]["field"] = "colour"; }, "/conflicts/0/field: 'colour' is not one of"},
      {[](json& j) { j["conflicts"] = json::object(); }, "/conflicts: expected an array, got object"},
  };
  for (const auto& c : cases) {
    const std::string e = from_json_error(c.mutate);
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.expect << "\n-> " << e;
  }
}

TEST(SemanticJson, SyntaxErrorNamesTheByte) {
  test::TempDir dir;
  const std::string text = "{\"format\": \"qrlandmark semantic map\", \"version\": 1,, }";
  std::ofstream(dir / "bad.json") << text;
  // nlohmann counts bytes from 1: the second comma is byte find(",,") + 2.
  const std::string expected = "bad.json: JSON syntax error at byte " + std::to_string(text.find(",,") + 2);
  try {
    load_semantic_map(dir / "bad.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- readings
TEST(Readings, JsonLines) {
  const Eigen::Isometry3d map_T_robot = to_isometry({2.5, 2.0, 0.0});
  const Eigen::Isometry3d robot_T_landmark = map_T_robot.inverse() * fridge_pose();
  const Eigen::Quaterniond q(robot_T_landmark.linear());
  const Eigen::Vector3d t = robot_T_landmark.translation();
  json line2 = {
      {"payload", test::kFridgeText},
      {"stamp", 12.5},
      {"map_T_robot", {{"xyz", {2.5, 2.0, 0.0}}, {"rpy", {0, 0, 0}}}},
      {"robot_T_landmark", {{"xyz", {t.x(), t.y(), t.z()}}, {"quat", {q.x(), q.y(), q.z(), q.w()}}}},
      {"corners", {1, 2, 3}}};
  const std::string text =
      json{{"payload", test::kFridgeText}, {"map_T_landmark", pose_to_json(fridge_pose())}}.dump() + "\n" +
      line2.dump() + "\n\n" + json{{"payload", test::kTestRoomText}}.dump() + "\n" +
      json{{"payload", test::kFridgeText}}.dump() + "\r\n";
  const ReadingsFile f = parse_readings(text, "tour.jsonl");
  ASSERT_EQ(f.readings.size(), 3u);
  EXPECT_EQ(f.readings[0].object, fridge());
  EXPECT_TRUE(f.readings[0].map_T_landmark->isApprox(fridge_pose(), 1e-12));
  EXPECT_FALSE(f.readings[0].stamp.has_value());
  EXPECT_EQ(f.readings[0].source, "tour.jsonl:1");
  EXPECT_TRUE(f.readings[1].map_T_landmark->isApprox(fridge_pose(), 1e-12));  // composed
  EXPECT_EQ(*f.readings[1].stamp, 12.5);
  EXPECT_FALSE(f.readings[2].map_T_landmark.has_value());
  EXPECT_EQ(f.readings[2].source, "tour.jsonl:5");
  ASSERT_EQ(f.warnings.size(), 2u);
  EXPECT_NE(f.warnings[0].find("tour.jsonl:2: ignoring key 'corners'"), std::string::npos);
  EXPECT_NE(f.warnings[1].find("tour.jsonl:4: navigation payload skipped"), std::string::npos);
}

TEST(Readings, ComposedCovariance) {
  Matrix6d C = Matrix6d::Identity() * 1e-4;
  json pose_a = pose_to_json(to_isometry({1, 1, 0.5}), C), pose_b = pose_to_json(fridge_pose(), C);
  const json line = {{"payload", test::kFridgeText}, {"map_T_robot", pose_a}, {"robot_T_landmark", pose_b}};
  const ReadingsFile f = parse_readings(line.dump(), "x");
  ASSERT_EQ(f.readings.size(), 1u);
  ASSERT_TRUE(f.readings[0].covariance.has_value());
  const Matrix6d expected = compose({to_isometry({1, 1, 0.5}), C}, {fridge_pose(), C}).covariance;
  EXPECT_LT((*f.readings[0].covariance - expected).norm(), 1e-15);
  // One covariance alone is not enough: dropped with a warning.
  const json half = {{"payload", test::kFridgeText},
                     {"map_T_robot", pose_a},
                     {"robot_T_landmark", pose_to_json(fridge_pose())}};
  const ReadingsFile g = parse_readings(half.dump(), "x");
  EXPECT_FALSE(g.readings[0].covariance.has_value());
  EXPECT_EQ(g.warnings.size(), 1u);
}

TEST(Readings, PayloadTextLines) {
  const std::string text = std::string(test::kFridgeText) + "\n\n" + test::kTestRoomText + "\n";
  const ReadingsFile f = parse_readings(text, "read.txt");
  ASSERT_EQ(f.readings.size(), 1u);
  EXPECT_EQ(f.readings[0].object, fridge());
  EXPECT_EQ(f.readings[0].source, "read.txt:1");
  EXPECT_FALSE(f.readings[0].map_T_landmark);
  EXPECT_EQ(f.warnings.size(), 1u);
  EXPECT_TRUE(parse_readings("\n  \n", "empty").readings.empty());
}

std::string readings_error(const std::string& text) {
  try {
    parse_readings(text, "in.jsonl");
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Readings, ErrorsNameLineAndPath) {
  const std::string ok = json{{"payload", test::kFridgeText}}.dump() + "\n";
  const std::string pose = pose_to_json(fridge_pose()).dump();
  EXPECT_NE(readings_error(ok + "{\"payload\": 3,}\n").find("in.jsonl:2: JSON syntax error"),
            std::string::npos);
  EXPECT_NE(readings_error(ok + "{\"stamp\": 3}\n").find("in.jsonl:2: /: missing key 'payload'"),
            std::string::npos);
  EXPECT_NE(readings_error(ok + "[1]\n").find("in.jsonl:2: /: expected an object"), std::string::npos);
  EXPECT_NE(readings_error("{\"payload\": \"Ob_Mark:0x1\"}").find("in.jsonl:1: /payload: payload"),
            std::string::npos);
  EXPECT_NE(readings_error("{\"payload\": \"" + std::string(test::kFridgeText) + "\", \"stamp\": \"noon\"}")
                .find("in.jsonl:1: /stamp: expected a number, got string"),
            std::string::npos);
  EXPECT_NE(readings_error("{\"payload\": \"" + std::string(test::kFridgeText) +
                           "\", \"map_T_robot\": " + pose + "}")
                .find("map_T_robot without robot_T_landmark"),
            std::string::npos);
  EXPECT_NE(readings_error("{\"payload\": \"" + std::string(test::kFridgeText) + "\", \"map_T_landmark\": " +
                           pose + ", \"map_T_robot\": " + pose + ", \"robot_T_landmark\": " + pose + "}")
                .find("either map_T_landmark or"),
            std::string::npos);
  EXPECT_NE(readings_error("{\"payload\": \"" + std::string(test::kFridgeText) +
                           "\", \"map_T_landmark\": {\"xyz\": [1, 2, 3], \"quat\": [0, 0, 0, 3]}}")
                .find("in.jsonl:1: /map_T_landmark/quat: norm 3"),
            std::string::npos);
  EXPECT_NE(
      readings_error(std::string(test::kFridgeText) + "\nOb_Mark:garbage\n").find("in.jsonl:2: payload"),
      std::string::npos);
}

}  // namespace
}  // namespace qrl::map

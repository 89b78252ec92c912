// `qrlandmark map grid|build|query` through the built CLI: exit codes 0/1/2 and outputs.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "map_test_support.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {
namespace {

using nlohmann::json;

struct CliRun {
  int code = -1;
  std::string output;  // stdout and stderr
};

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliRun run(const std::string& args) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " 2>&1";
  CliRun r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) r.output.append(buf, n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(CliMap, GridWritesTheThreeFiles) {
  test::TempDir dir;
  const std::string stem = (dir / "room").string();
  CliRun r = run("map grid " + quote(test::kTestRoomText) + " -o " + quote(stem));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("84x64 cells"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4224 free, 860 occupied, 292 unknown"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("landmark at (0, 1.5, 1.2) m facing 0 deg"), std::string::npos) << r.output;
  for (const char* ext : {".yaml", ".pgm", ".png"}) EXPECT_TRUE(std::filesystem::exists(stem + ext)) << ext;

  // From a file with a trailing newline, other options, a robot drawn.
  std::ofstream(dir / "room.txt") << test::kTestRoomText << "\n";
  r = run("map grid " + quote((dir / "room.txt").string()) + " -o " + quote((dir / "b").string()) +
          " --resolution 0.1 --wall-thickness 0.2 --robot 2,1.5,180deg");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("cells of 0.1 m"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "b.png"));
}

TEST(CliMap, GridErrors) {
  test::TempDir dir;
  const std::string out = " -o " + quote((dir / "x").string());
  const std::string room = quote(test::kTestRoomText);
  // Bad flags: exit 2.
  EXPECT_EQ(run("map grid " + room + out + " --resolution 0").code, 2);
  EXPECT_EQ(run("map grid " + room + out + " --resolution abc").code, 2);
  EXPECT_EQ(run("map grid " + room + out + " --wall-thickness 0.01").code, 2);
  EXPECT_EQ(run("map grid " + room + out + " --robot 1,2").code, 2);
  EXPECT_EQ(run("map grid " + room + out + " --robot 1,2,north").code, 2);
  EXPECT_EQ(run("map grid " + room).code, 2);  // no -o
  // Malformed inputs: exit 1 with the reason.
  CliRun r = run("map grid 'xy:0400,03x0000'" + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("malformed payload"), std::string::npos) << r.output;
  r = run("map grid " + quote(test::kFridgeText) + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("needs a navigation landmark"), std::string::npos) << r.output;
  r = run("map grid " + quote((dir / "missing.txt").string()) + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("missing.txt"), std::string::npos) << r.output;
  EXPECT_EQ(run("map grid " + room + " -o /nonexistent-folder/x").code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.yaml"));
}

TEST(CliMap, BuildAndQuery) {
  test::TempDir dir;
  const Eigen::Isometry3d pose = placement_pose({'P', 1, {300, 200, 120, 180}});
  {
    std::ofstream f(dir / "tour.jsonl");
    f << json{{"payload", test::kFridgeText}, {"stamp", 10.0}, {"map_T_landmark", pose_to_json(pose)}}.dump()
      << "\n";
    f << json{{"payload", test::kTestRoomText}}.dump() << "\n";
  }
  payload::ObjectLandmark table = test::fridge();
  table.id = 7;
  table.name = "table";
  table.room = "hall";
  std::ofstream(dir / "table.txt") << payload::encode(table).value->text << "\n";

  const std::string map = (dir / "semantic_map.json").string();
  const std::string inputs = quote((dir / "tour.jsonl").string()) + " " + quote((dir / "table.txt").string());
  CliRun r = run("map build " + inputs + " -o " + quote(map));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("2 readings: 2 added"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("navigation payload skipped"), std::string::npos) << r.output;

  // Idempotent through the CLI: merging the stamped tour again changes nothing.
  const SemanticMap first = load_semantic_map(map);
  r = run("map build --update " + quote((dir / "tour.jsonl").string()) + " -o " + quote(map));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("1 duplicates"), std::string::npos) << r.output;
  EXPECT_TRUE(test::json_near(load_semantic_map(map).to_json(), first.to_json()));
  EXPECT_EQ(load_semantic_map(map).objects()[0].times_seen, 1);

  r = run("map query fridge --map " + quote(map));
  ASSERT_EQ(r.code, 0) << r.output;
  const json q = json::parse(r.output);
  EXPECT_EQ(q["room"], "kitchen");
  EXPECT_DOUBLE_EQ(q["size"]["length"].get<double>(), 0.6);
  EXPECT_DOUBLE_EQ(q["map_T_landmark"]["xyz"][0].get<double>(), 3.0);
  EXPECT_NEAR(q["approach"]["x"].get<double>(), 2.5, 1e-12);
  EXPECT_NEAR(q["approach"]["yaw"].get<double>(), 0.0, 1e-12);

  r = run("map query table --map " + quote(map));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(json::parse(r.output)["approach"].is_null());
  r = run("map query sofa --map " + quote(map));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("no object named 'sofa'"), std::string::npos) << r.output;
  EXPECT_EQ(run("map query table --map " + quote(map) + " --id 3").code, 1);
  EXPECT_EQ(run("map query table --map " + quote(map) + " --id 7").code, 0);
  EXPECT_EQ(run("map query table --map " + quote(map) + " --id 5000").code, 2);
  EXPECT_EQ(run("map query table").code, 2);
  r = run("map query table --map " + quote((dir / "none.json").string()));
  EXPECT_EQ(r.code, 1);
}

TEST(CliMap, BuildErrors) {
  test::TempDir dir;
  std::ofstream(dir / "bad.jsonl") << json{{"payload", test::kFridgeText}}.dump() << "\n{\"payload\": 5}\n";
  const std::string out = " -o " + quote((dir / "m.json").string());
  CliRun r = run("map build " + quote((dir / "bad.jsonl").string()) + out);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("bad.jsonl:2: /payload: expected a string"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.json"));
  std::ofstream(dir / "ok.txt") << test::kFridgeText << "\n";
  const std::string ok = quote((dir / "ok.txt").string());
  EXPECT_EQ(run("map build " + ok + out + " --angle-tolerance abc").code, 2);
  EXPECT_EQ(run("map build " + ok + out + " --position-tolerance -1").code, 2);
  EXPECT_EQ(run("map build " + ok).code, 2);
  EXPECT_EQ(run("map build " + ok + out + " --angle-tolerance 10deg").code, 0);
  // --update on a malformed map: refuses, naming the file.
  std::ofstream(dir / "broken.json") << "{\"format\": 1}";
  r = run("map build --update " + ok + " -o " + quote((dir / "broken.json").string()));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("broken.json: /format"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace qrl::map

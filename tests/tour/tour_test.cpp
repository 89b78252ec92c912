// The tour end to end through `qrlandmark demo --scenario` on the reduced two-room scenario: every
// landmark found and read, the maps and the report checked against the ground truth.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "qrlandmark/map.hpp"
#include "qrlandmark/servo.hpp"
#include "qrlandmark/tour.hpp"

namespace {
namespace fs = std::filesystem;

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int run(const std::string& args, const fs::path& log) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " > '" + log.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Two runs of the demo: with the sim stage's default odometry errors (what the demo uses), and with
// perfect wheels, where every error left is the detector's and the mapping chain's own. Each is run
// once per process, when a test first needs it (CTest runs every test in a process of its own).
struct TourRun {
  fs::path dir;
  int status = -1;
  ~TourRun() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};
const std::string kScenario = std::string(QRL_SOURCE_DIR) + "/tests/tour/data/two_rooms.yaml";

const TourRun& tour_run(bool perfect) {
  static TourRun runs[2];
  TourRun& r = runs[perfect ? 1 : 0];
  if (r.status == -1) {
    r.dir = fs::path(testing::TempDir()) / ("tour_" + std::to_string(::getpid()) + (perfect ? "_perfect" : ""));
    fs::create_directories(r.dir);
    r.status = run(std::string("demo ") + (perfect ? "--no-plots --odometry-errors 0 " : "") + "--scenario '" +
                       kScenario + "' -o '" + (r.dir / "out").string() + "'",
                   r.dir / "log.txt");
  }
  return r;
}

void check_files_and_figures() {
  const TourRun& r = tour_run(false);
  ASSERT_EQ(r.status, 0) << read(r.dir / "log.txt");
  const fs::path out = r.dir / "out";
  for (const char* f : {"report.md", "report.html", "semantic_map.json", "tour.json", "maps/home.yaml", "maps/home.pgm",
                        "maps/kitchen.yaml", "maps/kitchen.pgm", "maps/room2.yaml", "maps/room2.pgm",
                        "landmarks/fridge.pdf", "landmarks/kitchen_navigation.pdf", "tour_path.png",
                        "approaches/02_fridge/steps.csv", "approaches/02_fridge/top_down.png"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const nlohmann::json t = nlohmann::json::parse(read(out / "tour.json"));
  EXPECT_EQ(t["landmarks_read"], 3);
  EXPECT_EQ(t["collisions"], 0);
  for (const auto& a : t["approaches"]) {
    if (a["read"]) {
      EXPECT_TRUE(a["exact"].get<bool>()) << a.dump();
    }
  }
  // Both rooms localised, placed in the map within 2 cm and 1 deg.
  ASSERT_EQ(t["visits"].size(), 2u);
  for (const auto& v : t["visits"]) {
    EXPECT_TRUE(v["localised"].get<bool>());
    EXPECT_LT(v["localisation_error_m"].get<double>(), 0.02);
    EXPECT_LT(v["room_error_m"].get<double>(), 0.02);
    EXPECT_LT(v["room_error_deg"].get<double>(), 1.0);
  }
  // The report says what was read, and the HTML page is self-contained.
  EXPECT_NE(read(out / "report.md").find("| landmarks read (exact text) | 3 / 3"), std::string::npos);
  const std::string html = read(out / "report.html");
  EXPECT_NE(html.find("data:image/png;base64,"), std::string::npos);
  EXPECT_EQ(html.find("src=\"maps/"), std::string::npos);
}

// The fridge's error in the map: `tolerance` metres and `angle` degrees.
void expect_fridge(const fs::path& out, const std::string& scenario, double tolerance, double angle) {
  const qrl::tour::Scenario s = qrl::tour::load_scenario(scenario);
  const qrl::map::SemanticMap m = qrl::map::load_semantic_map(out / "semantic_map.json");
  ASSERT_EQ(m.objects().size(), 1u);
  const auto& e = m.objects()[0];
  EXPECT_EQ(e.object.id, 7);
  EXPECT_EQ(e.object.name, "fridge");
  EXPECT_EQ(e.object.room, "kitchen");
  ASSERT_TRUE(e.map_T_landmark);
  // {M} is the kitchen's frame (the first room localised), the kitchen's origin is the world's.
  const Eigen::Isometry3d truth = s.landmarks[1].world_T_floor.to_isometry() * qrl::servo::floor_T_landmark(0.35);
  EXPECT_LT((e.map_T_landmark->translation() - truth.translation()).norm(), tolerance);
  EXPECT_GT(e.map_T_landmark->linear().col(2).dot(truth.linear().col(2)), std::cos(qrl::deg2rad(angle)));
}

TEST(Tour, WithPerfectWheelsTheFridgeIsMappedToTheMillimetre) {
  const TourRun& r = tour_run(true);
  ASSERT_EQ(r.status, 0) << read(r.dir / "log.txt");
  expect_fridge(r.dir / "out", kScenario, 0.003, 0.2);
}

void check_fridge_with_drift() {
  const TourRun& r = tour_run(false);
  ASSERT_EQ(r.status, 0) << read(r.dir / "log.txt");
  expect_fridge(r.dir / "out", kScenario, 0.20, 4.5);
}

void check_grids() {
  const TourRun& run = tour_run(false);
  ASSERT_EQ(run.status, 0) << read(run.dir / "log.txt");
  const qrl::tour::Scenario s = qrl::tour::load_scenario(kScenario);
  const std::string names[2] = {"kitchen", "room2"};  // the hall has no object landmark to name it
  for (std::size_t r = 0; r < 2; ++r) {
    const auto truth = qrl::map::build_grid(s.navigation_payload(r)).grid;
    EXPECT_EQ(read(run.dir / "out" / "maps" / (names[r] + ".pgm")), qrl::map::to_pgm(truth)) << names[r];
    EXPECT_NE(read(run.dir / "out" / "maps" / (names[r] + ".yaml")).find("resolution: 0.05"), std::string::npos);
  }
  // The merged home grid agrees with the true home.
  const auto t = nlohmann::json::parse(read(run.dir / "out" / "tour.json"));
  EXPECT_GT(t["grid_agreement"].get<double>(), 0.99);
}

// One test for the run with odometry errors (the run takes ~10 s; CTest gives every test a process).
TEST(Tour, ReadsEveryLandmarkAndMapsTheHomeWithOdometryErrors) {
  {
    SCOPED_TRACE("files and figures");
    check_files_and_figures();
  }
  {
    SCOPED_TRACE("room grids");
    check_grids();
  }
  {
    // The fridge is read 2.5 m and ~25 s of driving after the last fix (the kitchen's navigation
    // landmark): the drift of that stretch (several degrees of heading, docs/tour.md) is its error;
    // the bound is that drift's, 4.5 deg x 2.6 m.
    SCOPED_TRACE("fridge");
    check_fridge_with_drift();
  }
}

TEST(TourCli, AMalformedScenarioNamesItsLineAndWritesNothing) {
  const fs::path dir = fs::path(testing::TempDir()) / ("tour_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::string yaml = read(std::string(QRL_SOURCE_DIR) + "/tests/tour/data/two_rooms.yaml");
  yaml.replace(yaml.find("width: 0.9"), 10, "width: wide");
  std::ofstream(dir / "bad.yaml") << yaml;
  EXPECT_EQ(run("demo --scenario '" + (dir / "bad.yaml").string() + "' -o '" + (dir / "out").string() + "'", dir / "log"),
            1);
  const std::string log = read(dir / "log");
  EXPECT_NE(log.find("bad.yaml:21:"), std::string::npos) << log;
  EXPECT_NE(log.find("doors[0].width: expected a finite number"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_EQ(run("demo --scenario '" + (dir / "missing.yaml").string() + "' -o '" + (dir / "out").string() + "'", dir / "log"),
            1);
  EXPECT_NE(read(dir / "log").find("cannot open the scenario file"), std::string::npos);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <thread>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/map.hpp"

namespace fs = std::filesystem;

namespace {
fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("qrl_common_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
size_t count_files(const fs::path& d) {
  size_t n = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(d)) ++n;
  return n;
}
}  // namespace

TEST(AtomicFile, WritesAndReplaces) {
  fs::path d = temp_dir();
  fs::path f = d / "a.txt";
  qrl::write_file_atomic(f, "first");
  EXPECT_EQ(qrl::read_file(f), "first");
  qrl::write_file_atomic(f, "second");
  EXPECT_EQ(qrl::read_file(f), "second");
  EXPECT_EQ(count_files(d), 1u);
  fs::remove_all(d);
}

TEST(AtomicFile, FailedWriterLeavesOldFileAndNoTemp) {
  fs::path d = temp_dir();
  fs::path f = d / "b.txt";
  qrl::write_file_atomic(f, "old");
  EXPECT_THROW(qrl::write_file_atomic_with(f,
                                           [](const fs::path& tmp) {
                                             qrl::write_file_atomic(tmp, "partial");
                                             throw qrl::Error("boom");
                                           }),
               qrl::Error);
  EXPECT_EQ(qrl::read_file(f), "old");
  EXPECT_EQ(count_files(d), 1u);
  fs::remove_all(d);
}

TEST(AtomicFile, KilledWriterLeavesOldFileIntact) {
  fs::path d = temp_dir();
  fs::path f = d / "c.txt";
  qrl::write_file_atomic(f, "old content");
  pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // Child: starts writing, dies mid-way (no destructors, no clean-up).
    qrl::write_file_atomic_with(f, [](const fs::path& tmp) {
      FILE* out = std::fopen(tmp.c_str(), "w");
      std::fputs("half", out);
      std::fflush(out);
      ::_exit(9);
    });
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 9);
  EXPECT_EQ(qrl::read_file(f), "old content");
  fs::remove_all(d);
}

TEST(AtomicFile, SeveralFilesAreOneUpdate) {
  fs::path d = temp_dir();
  qrl::write_file_atomic(d / "a.yaml", "old a");
  qrl::write_files_atomic({{d / "b.pgm", "new b"}, {d / "a.yaml", "new a"}});
  EXPECT_EQ(qrl::read_file(d / "a.yaml"), "new a");
  EXPECT_EQ(qrl::read_file(d / "b.pgm"), "new b");
  // The second file cannot be written: the first is not replaced and no temporary is left.
  EXPECT_THROW(qrl::write_files_atomic({{d / "a.yaml", "newer a"}, {d / "missing" / "c", "c"}}), qrl::Error);
  EXPECT_EQ(qrl::read_file(d / "a.yaml"), "new a");
  EXPECT_EQ(count_files(d), 2u);
  fs::remove_all(d);
}

TEST(AtomicFile, MissingFolderIsANamedError) {
  try {
    qrl::write_file_atomic("/nonexistent-folder-qrl/x.txt", "x");
    FAIL();
  } catch (const qrl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("nonexistent-folder-qrl"), std::string::npos);
  }
  EXPECT_THROW(qrl::read_file("/nonexistent-folder-qrl/x.txt"), qrl::Error);
}

// ---------------------------------------------------------------- the project's writers, killed mid-way
namespace {

// Every regular file in `d` that is not a leftover temporary (".NAME.tmp.*"), with its bytes.
std::map<std::string, std::string> visible_files(const fs::path& d) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(d)) {
    const std::string name = e.path().filename().string();
    if (name.find(".tmp.") != std::string::npos) continue;
    out[name] = qrl::read_file(e.path());
  }
  return out;
}

// Runs `write` in a child process whose file-size limit (RLIMIT_FSIZE) is `limit` bytes: the kernel
// kills it with SIGXFSZ in the middle of the first file longer than that, a deterministic crash at a
// chosen byte. Returns true if the child died that way (and so never finished the write).
bool killed_mid_write(const std::function<void()>& write, rlim_t limit) {
  const pid_t pid = ::fork();
  if (pid < 0) return false;
  if (pid == 0) {
    const rlimit no_core{0, 0};
    ::setrlimit(RLIMIT_CORE, &no_core);
    std::signal(SIGXFSZ, SIG_DFL);
    const rlimit size{limit, limit};
    ::setrlimit(RLIMIT_FSIZE, &size);
    try {
      write();
    } catch (...) {
      ::_exit(3);
    }
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGXFSZ;
}

qrl::map::Registry test_registry(int landmarks, const std::string& frame) {
  qrl::map::Registry r;
  r.frame = frame;
  for (int i = 0; i < landmarks; ++i) {
    qrl::map::RegistryEntry e;
    e.id = i;
    e.kind = i % 2 ? qrl::map::LandmarkKind::Object : qrl::map::LandmarkKind::Navigation;
    e.map_T_landmark.translation() << 0.1 * i, -0.25 * i, 1.2;
    r.landmarks.push_back(e);
  }
  return r;
}

qrl::map::SemanticMap test_semantic_map(int objects, const std::string& room) {
  qrl::map::SemanticMap m;
  for (int i = 0; i < objects; ++i) {
    qrl::map::ObjectReading reading;
    reading.object.id = i;
    reading.object.name = "obj" + std::to_string(i);
    reading.object.length_cm = reading.object.width_cm = reading.object.height_cm = 50;
    reading.object.room = room;
    reading.map_T_landmark = Eigen::Isometry3d(Eigen::Translation3d(0.01 * i, 1.0, 0.8));
    reading.stamp = 1000.0 + i;
    m.merge(reading, 2000.0);
  }
  return m;
}

qrl::map::OccupancyGrid test_grid(int length_cm, int width_cm) {
  qrl::payload::NavigationLandmark room;
  room.room_length_cm = length_cm;
  room.room_width_cm = width_cm;
  room.items = {qrl::payload::NavItem{'w', 1, {0, 0, length_cm, 0}},
                qrl::payload::NavItem{'b', 1, {length_cm / 2, width_cm / 2, 50, 30}}};
  return qrl::map::build_grid(room).grid;
}

void write_test_extrinsics(const fs::path& path, double x) {
  qrl::calib::ExtrinsicsResult result;
  result.robot_T_cam.translation() << x, 0.02, 0.45;
  qrl::calib::ExtrinsicsInput input;
  input.target_height = 0.5;
  input.after.push_back({qrl::deg2rad(30.0), Eigen::Isometry3d::Identity()});
  result.rotation_residuals = {0.0, 0.0};
  result.z_residuals = {0.0};
  result.xy_residuals = {Eigen::Vector2d::Zero()};
  qrl::calib::write_extrinsics(path, result, input);
}

struct WriterCase {
  std::string name;
  std::function<void(const fs::path& dir)> write_old, write_new;
};

std::vector<WriterCase> writer_cases() {
  return {
      {"registry", [](const fs::path& d) { qrl::map::write_registry(d / "reg.yaml", test_registry(3, "map")); },
       [](const fs::path& d) { qrl::map::write_registry(d / "reg.yaml", test_registry(400, "new")); }},
      {"semantic map",
       [](const fs::path& d) { qrl::map::save_semantic_map(d / "sem.json", test_semantic_map(2, "kitchen")); },
       [](const fs::path& d) { qrl::map::save_semantic_map(d / "sem.json", test_semantic_map(200, "lab")); }},
      {"extrinsics", [](const fs::path& d) { write_test_extrinsics(d / "ext.yaml", 0.1); },
       [](const fs::path& d) { write_test_extrinsics(d / "ext.yaml", 0.3); }},
      {"camera_info", [](const fs::path& d) { qrl::camera::write_camera_info(qrl::camera::paper_camera(), d / "cam.yaml"); },
       [](const fs::path& d) {
         qrl::camera::write_camera_info(qrl::camera::paper_camera().scaled(1280, 960), d / "cam.yaml");
       }},
  };
}

}  // namespace

// Each writer of the project, killed by the kernel at half the new file's length: the old file is
// intact, byte for byte, and nothing new is visible. The same writer unkilled does replace the file.
TEST(AtomicFile, ProjectWritersKilledMidWayLeaveTheOldFile) {
  for (const WriterCase& c : writer_cases()) {
    SCOPED_TRACE(c.name);
    const fs::path d = temp_dir() / "writers";
    fs::remove_all(d);
    fs::create_directories(d / "probe");
    c.write_new(d / "probe");  // how long the new file is
    const auto probe = visible_files(d / "probe");
    ASSERT_EQ(probe.size(), 1u);
    const std::size_t new_size = probe.begin()->second.size();
    ASSERT_GT(new_size, 64u);
    fs::remove_all(d / "probe");

    c.write_old(d);
    const auto old_files = visible_files(d);
    ASSERT_EQ(old_files.size(), 1u);
    ASSERT_NE(old_files.begin()->second, probe.begin()->second);
    EXPECT_TRUE(killed_mid_write([&] { c.write_new(d); }, new_size / 2)) << "the writer was not killed mid-way";
    EXPECT_EQ(visible_files(d), old_files);
    c.write_new(d);
    EXPECT_EQ(visible_files(d).begin()->second.size(), new_size);
  }
  fs::remove_all(temp_dir());
}

// The map's three files are one update: killed while writing the second (the PNG), none has changed,
// so that no old YAML (resolution, origin) ever describes a new image.
TEST(AtomicFile, GridKilledMidWayLeavesAllThreeOldFiles) {
  const fs::path d = temp_dir() / "grid";
  fs::remove_all(d);
  fs::create_directories(d);
  const qrl::map::OccupancyGrid old_grid = test_grid(400, 300), new_grid = test_grid(900, 700);
  const std::size_t pgm_size = qrl::map::to_pgm(new_grid).size();
  qrl::map::PreviewOptions big_preview;
  big_preview.pixels_per_cell = 16;
  const std::size_t png_size = qrl::map::render_preview_png(new_grid, big_preview).size();
  ASSERT_GT(png_size, pgm_size + 16) << "the test needs a preview longer than the PGM";
  qrl::map::write_map(old_grid, d / "room");
  const auto old_files = visible_files(d);
  ASSERT_EQ(old_files.size(), 3u);
  // The PGM (written first) fits under the limit, the PNG does not.
  EXPECT_TRUE(
      killed_mid_write([&] { qrl::map::write_map(new_grid, d / "room", big_preview); }, pgm_size + 8));
  EXPECT_EQ(visible_files(d), old_files);
  qrl::map::write_map(new_grid, d / "room");
  EXPECT_EQ(visible_files(d).at("room.pgm"), qrl::map::to_pgm(new_grid));
  fs::remove_all(temp_dir());
}

// fork + SIGKILL at random moments while a child rewrites a large registry in a loop: whatever the
// moment, the file reads back as one complete registry. The child prepares both versions' text before
// it signals the parent, so that most kills land inside a write; the test goes on until several have
// (a temporary file left behind proves it), up to 200 rounds.
TEST(AtomicFile, RegistryRewrittenInALoopSurvivesSigkill) {
  const fs::path d = temp_dir() / "loop";
  fs::remove_all(d);
  fs::create_directories(d);
  const fs::path f = d / "reg.yaml";
  constexpr int kLandmarks = 1000;
  qrl::map::write_registry(f, test_registry(kLandmarks, "v0"));
  std::mt19937 rng(7);
  int interrupted = 0, rounds = 0;
  for (; rounds < 200 && interrupted < 3; ++rounds) {
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string a = qrl::map::to_yaml(test_registry(kLandmarks, "a"));
      const std::string b = qrl::map::to_yaml(test_registry(kLandmarks, "b"));
      if (::write(ready[1], "r", 1) != 1) ::_exit(2);
      for (long v = 0;; ++v) qrl::write_file_atomic(f, v % 2 ? a : b);
    }
    ::close(ready[1]);
    char c = 0;
    ASSERT_EQ(::read(ready[0], &c, 1), 1);
    ::close(ready[0]);
    std::this_thread::sleep_for(std::chrono::microseconds(std::uniform_int_distribution<int>(0, 20000)(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    bool torn = false;
    for (const auto& e : fs::directory_iterator(d)) torn |= e.path().filename() != "reg.yaml";
    interrupted += torn;
    const qrl::map::Registry r = qrl::map::read_registry(f);  // throws on a torn file
    EXPECT_EQ(r.landmarks.size(), static_cast<std::size_t>(kLandmarks));
    for (const auto& e : fs::directory_iterator(d)) {
      if (e.path().filename() != "reg.yaml") fs::remove(e.path());
    }
  }
  EXPECT_GT(interrupted, 0) << "no kill landed in the middle of a write in " << rounds << " rounds";
  std::cout << "registry kill loop: " << interrupted << " kills mid-write in " << rounds << " rounds\n";
  fs::remove_all(temp_dir());
}

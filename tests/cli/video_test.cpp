// Video input and output of the command line: `eval video` writes a rendered sequence, `locate` reads it
// back frame by frame (JSON lines, the frame rate on stderr, an annotated video, the temporal filter).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "qrlandmark/common.hpp"

namespace {
namespace fs = std::filesystem;

int run(const std::string& args, const fs::path& out, const fs::path& err) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class Video : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("qrl_video_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(Video, EvalVideoThenLocateWithTheTemporalFilter) {
  ASSERT_EQ(
      run("eval video --seconds 2 --no-decode -o " + dir_.string(), dir_ / "eval.txt", dir_ / "eval.err"), 0)
      << qrl::read_file(dir_ / "eval.err");
  ASSERT_TRUE(fs::exists(dir_ / "sequence.avi"));
  const std::string summary = qrl::read_file(dir_ / "summary.csv");
  EXPECT_NE(summary.find("static,temporal,30,0,"), std::string::npos) << summary;
  EXPECT_NE(summary.find("moving,none,30,0,"), std::string::npos) << summary;
  EXPECT_NE(qrl::read_file(dir_ / "eval.txt").find("frames/s"), std::string::npos);

  const fs::path ann = dir_ / "annotated.avi";
  ASSERT_EQ(run("locate " + (dir_ / "sequence.avi").string() +
                    " --json --no-decode --temporal --annotate-video " + ann.string(),
                dir_ / "frames.jsonl", dir_ / "locate.err"),
            0)
      << qrl::read_file(dir_ / "locate.err");
  std::istringstream lines(qrl::read_file(dir_ / "frames.jsonl"));
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["image"], (dir_ / "sequence.avi").string() + "#" + std::to_string(n));
    ASSERT_EQ(j["landmarks"].size(), 1u) << n;
    const auto& lm = j["landmarks"][0];
    ASSERT_TRUE(lm.contains("temporal")) << n;
    EXPECT_EQ(lm["temporal"]["new_track"], n == 0);
    // The filtered camera position stays within 2 cm of the frame's own (2 m away, slow motion).
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double d =
          lm["temporal"]["camera_in_landmark"][k].get<double>() - lm["camera_in_landmark"][k].get<double>();
      d2 += d * d;
    }
    EXPECT_LT(std::sqrt(d2), 0.02) << n;
    ++n;
  }
  EXPECT_EQ(n, 60);
  const std::string err = qrl::read_file(dir_ / "locate.err");
  EXPECT_NE(err.find("processed 60 frames"), std::string::npos) << err;
  EXPECT_NE(err.find("frames/s"), std::string::npos) << err;
  ASSERT_TRUE(fs::exists(ann));
  EXPECT_GT(fs::file_size(ann), 10000u);
  for (const auto& e : fs::directory_iterator(dir_))  // no temporary video left
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace

// `qrlandmark eval pose`: outputs, their shape, and the exit codes (through the built CLI).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

#include "qrlandmark/common.hpp"

namespace {
namespace fs = std::filesystem;

int run(const std::string& args) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " >/dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("qrl_pose_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return dir;
}

TEST(EvalPoseCli, WritesCsvMarkdownAndPlot) {
  const fs::path dir = temp_dir("eval");
  ASSERT_EQ(run("eval pose --trials 3 --seed 5 -o " + dir.string()), 0);
  const std::string csv = qrl::read_file(dir / "pose.csv");
  std::istringstream lines(csv);
  std::string header, line;
  std::getline(lines, header);
  EXPECT_EQ(header.rfind("sigma_px,distance_m,yaw_deg,method,trials,failures,t_err_median_pct", 0), 0u);
  int rows = 0, refined = 0, not_fitting = 0;
  while (std::getline(lines, line)) {
    ++rows;
    if (line.find(",refined,3,0,") != std::string::npos) ++refined;
    if (line.find(",refined,0,0,") != std::string::npos) ++not_fitting;  // too near and oblique for 640x480
  }
  EXPECT_EQ(rows, 3 * 8 * 6 * 4);  // sigmas x distances x yaws x methods
  EXPECT_EQ(refined + not_fitting, 3 * 8 * 6);
  EXPECT_LE(not_fitting, 3 * 4);  // only at 0.3 m
  const std::string md = qrl::read_file(dir / "pose.md");
  EXPECT_NE(md.find("## Target checks"), std::string::npos);
  EXPECT_NE(md.find("eval pose -o " + dir.string() + " --trials 3 --seed 5"), std::string::npos);
  const std::string png = qrl::read_file(dir / "pose.png");
  ASSERT_GT(png.size(), 1000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  // The same seed gives the same numbers.
  const fs::path again = temp_dir("again");
  ASSERT_EQ(run("eval pose --trials 3 --seed 5 --no-plot -o " + again.string()), 0);
  EXPECT_EQ(qrl::read_file(again / "pose.csv"), csv);
  EXPECT_FALSE(fs::exists(again / "pose.png"));
  fs::remove_all(dir);
  fs::remove_all(again);
}

TEST(EvalPoseCli, UsageErrorsExitTwo) {
  EXPECT_EQ(run("eval pose --trials 0 -o /tmp"), 2);
  EXPECT_EQ(run("eval pose --trials abc"), 2);
  EXPECT_EQ(run("eval pose --bogus"), 2);
  EXPECT_EQ(run("eval pose -o ''"), 2);
}

TEST(EvalPoseCli, UnwritableOutputExitsOne) {
  const fs::path file = temp_dir("file");
  qrl::write_file_atomic(file, "x");
  EXPECT_EQ(run("eval pose --trials 1 --no-plot -o " + (file / "sub").string()), 1);
  fs::remove(file);
}

}  // namespace

// Smoke test of `qrlandmark eval detect --quick`: the CSV files are written, complete and sane, the
// peers' conventions are right (AprilTag's corners and pose frame), and the images do not depend on
// the number of threads.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
  const std::string& at(std::size_t row, const std::string& name) const { return rows[row][static_cast<std::size_t>(col(name))]; }
  double num(std::size_t row, const std::string& name) const {
    const std::string& s = at(row, name);
    return s.empty() ? NAN : std::stod(s);
  }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::stringstream ss(line);
  while (std::getline(ss, field, ',')) out.push_back(field);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

Csv read_csv(const fs::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  Csv c;
  std::string line;
  if (std::getline(in, line)) c.header = split(line);
  while (std::getline(in, line)) {
    c.rows.push_back(split(line));
    EXPECT_EQ(c.rows.back().size(), c.header.size()) << p << " row " << c.rows.size();
  }
  return c;
}

int run_cli(const std::string& args, const fs::path& log) {
  const std::string cmd = std::string(QRL_CLI_PATH) + " " + args + " >" + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class EvalDetect : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("qrl_eval_detect_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    status_ = run_cli("eval detect --quick --threads 2 -o " + (dir_ / "quick").string(), dir_ / "quick.log");
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
  static int status_;
};
fs::path EvalDetect::dir_;
int EvalDetect::status_ = -1;

// The row of the cells CSV for a series and distance.
std::size_t cell_row(const Csv& c, const std::string& series, double distance) {
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    if (c.at(r, "series") == series && std::abs(c.num(r, "distance_m") - distance) < 1e-9) return r;
  }
  ADD_FAILURE() << "no cell " << series << " at " << distance;
  return 0;
}

TEST_F(EvalDetect, QuickRunWritesCompleteCsv) {
  ASSERT_EQ(status_, 0) << slurp(dir_ / "quick.log");
  const fs::path q = dir_ / "quick";
  const Csv cells = read_csv(q / "detect_cells.csv");
  const Csv images = read_csv(q / "detect_images.csv");
  const Csv fps = read_csv(q / "false_positives.csv");
  // --quick: 5 series x 4 distances, 3 images per cell, 20 clutter images.
  ASSERT_EQ(cells.rows.size(), 20u);
  ASSERT_EQ(images.rows.size(), 60u);
  ASSERT_EQ(fps.rows.size(), 20u);
  for (std::size_t r = 0; r < cells.rows.size(); ++r) {
    EXPECT_EQ(cells.num(r, "images"), 3);
    for (const char* rate : {"ring_in_view_rate", "rings_rate", "frame_rate", "decoded_rate", "zxing_rate"}) {
      const double v = cells.num(r, rate);
      EXPECT_TRUE(v >= 0 && v <= 1) << rate << " row " << r << ": " << v;
    }
  }
  // Each image's success implies the earlier stage; a decode or a frame needs a found ring.
  for (std::size_t r = 0; r < images.rows.size(); ++r) {
    if (images.num(r, "frame_ok") == 1 || images.num(r, "decoded") == 1) {
      EXPECT_EQ(images.num(r, "ring_found"), 1) << r;
    }
    EXPECT_GE(images.num(r, "cpu_ms"), 0);
    const double bytes = images.num(r, "payload_bytes");
    EXPECT_TRUE(bytes == 93 || (bytes >= 36 && bytes <= 99)) << bytes;
  }
  const std::string summary = slurp(q / "detect_summary.md");
  EXPECT_NE(summary.find("| group | yaw |"), std::string::npos);
  EXPECT_NE(summary.find("### Targets"), std::string::npos);
  EXPECT_NE(slurp(dir_ / "quick.log").find("| group | yaw |"), std::string::npos) << "summary printed";
}

TEST_F(EvalDetect, CloseHeadOnEveryMethodSucceeds) {
  ASSERT_EQ(status_, 0);
  const Csv cells = read_csv(dir_ / "quick" / "detect_cells.csv");
  const std::size_t r = cell_row(cells, "yaw0_blur0_noise0_flat", 0.7);
  // At 0.7 m head-on and sharp the frame is ~177 px wide and the QR has ~4 px per module: a harness
  // that matched or scored wrongly would show here.
  EXPECT_EQ(cells.num(r, "ring_in_view_rate"), 1);
  EXPECT_EQ(cells.num(r, "rings_rate"), 1);
  EXPECT_EQ(cells.num(r, "frame_rate"), 1);
  EXPECT_EQ(cells.num(r, "decoded_rate"), 1);
  EXPECT_EQ(cells.num(r, "zxing_rate"), 1);
  EXPECT_LT(cells.num(r, "corner_rms_med_px"), 0.3);
  EXPECT_LT(cells.num(r, "t_err_med_pct"), 1.0);
  // Far away nothing reads the QR code.
  const std::size_t far = cell_row(cells, "yaw0_blur0_noise0_flat", 12);
  EXPECT_EQ(cells.num(far, "decoded_rate"), 0);
  EXPECT_EQ(cells.num(far, "zxing_rate"), 0);
}

TEST_F(EvalDetect, AprilTagConventionsAreCorrected) {
  ASSERT_EQ(status_, 0);
  const Csv cells = read_csv(dir_ / "quick" / "detect_cells.csv");
  const std::size_t r = cell_row(cells, "yaw0_blur0_noise0_flat", 0.7);
  if (cells.at(r, "atag_d1_rate").empty()) GTEST_SKIP() << "built without AprilTag";
  EXPECT_EQ(cells.num(r, "atag_d1_rate"), 1);
  EXPECT_EQ(cells.num(r, "atag_d2_rate"), 1);
  // Uncorrected, AprilTag's corners would be off by (0.5, 0.5) px = 0.71 px.
  EXPECT_LT(cells.num(r, "atag_d1_corner_rms_med_px"), 0.25);
  // A wrong frame conversion (tag frame vs landmark frame) would give errors of 90-180 deg.
  const std::size_t oblique = cell_row(cells, "yaw45_blur0_noise0_flat", 1.4);
  EXPECT_EQ(cells.num(oblique, "atag_d1_rate"), 1);
  EXPECT_LT(cells.num(oblique, "atag_d1_r_err_med_deg"), 3.0);
  EXPECT_LT(cells.num(oblique, "atag_d1_t_err_med_pct"), 1.0);
}

TEST_F(EvalDetect, PlotsAreWrittenWhenGnuplotIsInstalled) {
  ASSERT_EQ(status_, 0);
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) GTEST_SKIP() << "no gnuplot";
  for (const char* png : {"success_yaw_sharp.png", "success_yaw_realistic.png", "rotation_yaw_sharp.png"}) {
    const std::string bytes = slurp(dir_ / "quick" / png);
    ASSERT_GT(bytes.size(), 8u) << png;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << png;
  }
}

TEST_F(EvalDetect, ImagesDoNotDependOnThreads) {
  const fs::path a = dir_ / "one", b = dir_ / "two";
  const std::string common = "eval detect --quick --no-plots --images-per-cell 1 --false-positive-images 0 --seed 5 ";
  ASSERT_EQ(run_cli(common + "--threads 1 -o " + a.string(), dir_ / "one.log"), 0) << slurp(dir_ / "one.log");
  ASSERT_EQ(run_cli(common + "--threads 2 -o " + b.string(), dir_ / "two.log"), 0) << slurp(dir_ / "two.log");
  const Csv x = read_csv(a / "detect_images.csv"), y = read_csv(b / "detect_images.csv");
  ASSERT_EQ(x.rows.size(), 20u);
  ASSERT_EQ(x.rows.size(), y.rows.size());
  for (std::size_t r = 0; r < x.rows.size(); ++r) {
    for (std::size_t c = 0; c < x.header.size(); ++c) {
      if (x.header[c].ends_with("ms")) continue;  // timings
      EXPECT_EQ(x.rows[r][c], y.rows[r][c]) << x.header[c] << " row " << r;
    }
  }
}

TEST_F(EvalDetect, BadOptionsAreUsageErrors) {
  EXPECT_EQ(run_cli("eval detect --quick --images-per-cell 0 -o " + (dir_ / "bad").string(), dir_ / "bad.log"), 2);
  EXPECT_EQ(run_cli("eval detect --quick --threads 0 -o " + (dir_ / "bad").string(), dir_ / "bad.log"), 2);
  EXPECT_EQ(run_cli("eval detect --quick --threads x -o " + (dir_ / "bad").string(), dir_ / "bad.log"), 2);
}

}  // namespace

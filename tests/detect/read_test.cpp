// Step 4, the read (src/detect/read.cpp), on the landmark's true frame: which passes run where.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <optional>
#include <vector>

#include "../../src/detect/internal.hpp"
#include "qrlandmark/imaging.hpp"

namespace qrl::detect::internal {
namespace {

const char* kObject = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

// The read through the true corners' homography of one rendered view.
ReadResult read_view(double dist, double yaw_deg, double roll_deg, const imaging::RenderOptions& opt) {
  const camera::Camera cam = camera::paper_camera();
  const marker::Pattern pattern(kObject);
  const imaging::SceneLandmark lm{&pattern, imaging::view_pose(dist, yaw_deg * M_PI / 180, 0.02, roll_deg * M_PI / 180)};
  const imaging::Rendered r = imaging::render(cam, lm, opt);
  const Options options;
  const std::vector<RingCandidate> rings = find_rings(r.image, options, nullptr);
  EXPECT_EQ(rings.size(), 1u) << dist << " m";
  if (rings.empty()) return {};
  // (The paper's camera has no distortion: its pixels are the undistorted ones.)
  const Eigen::Matrix3d H = corner_homography(r.truth[0].corners_px, options.geometry);
  std::optional<double> blur;
  return read_qr(r.image, cam, H, rings[0], options, blur);
}

// At 2.8-4.2 m the code's version-6 modules are 0.5-0.75 px, too small to sample, and the smaller
// versions' timing patterns are noise: few are worth a joint solve (~1 ms each, and none of them
// reads). Without the evidence test these 24 views ran 25 solves; with it 6 (a correlation one
// standard deviation above noise still comes by chance). At 2.2 m with 0.5 px of blur (1.6 px
// modules) the true version's timing patterns show, and its joint solve reads.
TEST(ReadQr, JointSolveOnlyWhereTheTimingPatternsShow) {
  int seed = 0, views = 0, solves = 0;
  for (double dist : {2.8, 3.0, 3.2, 3.5, 3.8, 4.2}) {
    for (double yaw : {0.0, 15.0, 25.0, 40.0}) {
      imaging::RenderOptions opt;
      opt.noise_sigma = 3;
      opt.seed = static_cast<std::uint64_t>(++seed);
      const ReadResult rr = read_view(dist, yaw, 30.0 * seed, opt);
      EXPECT_TRUE(rr.text.empty()) << dist << " m, yaw " << yaw;
      ++views;
      solves += rr.joint_solves;
    }
  }
  EXPECT_LE(solves, views / 2);
  for (int k = 1; k <= 2; ++k) {
    imaging::RenderOptions opt;
    opt.defocus_sigma_px = 0.5;
    opt.noise_sigma = 3;
    opt.seed = static_cast<std::uint64_t>(10 + k);
    const ReadResult rr = read_view(2.2, 5.0 * k, 3.0, opt);
    EXPECT_EQ(rr.text, kObject) << "view " << k << ": " << rr.error;
    EXPECT_GE(rr.joint_solves, 1) << "view " << k;
  }
}

// Where the modules can be sampled one by one, the version whose timing patterns score best is
// tried first: the code's version 6 is read on the first try, not after versions 1-5 fail (6
// sampled reads a view before, each with two decodes).
TEST(ReadQr, TheBestTimingVersionIsSampledFirst) {
  int seed = 0;
  for (double dist : {0.5, 0.8, 1.1}) {
    for (double yaw : {0.0, 30.0}) {
      imaging::RenderOptions opt;
      opt.noise_sigma = 3;
      opt.seed = static_cast<std::uint64_t>(++seed);
      const ReadResult rr = read_view(dist, yaw, 50.0 * seed, opt);
      EXPECT_EQ(rr.text, kObject) << dist << " m, yaw " << yaw << ": " << rr.error;
      EXPECT_EQ(rr.version, 6) << dist << " m, yaw " << yaw;
      EXPECT_EQ(rr.sampled_reads, 1) << dist << " m, yaw " << yaw;
    }
  }
}

}  // namespace
}  // namespace qrl::detect::internal

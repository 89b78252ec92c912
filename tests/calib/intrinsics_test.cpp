// Intrinsics: the real chessboard photographs against the reference, synthetic exact recovery, and
// the refusals (too few views, mixed sizes, unreadable files).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::calib {
namespace {
namespace fs = std::filesystem;

std::vector<fs::path> chessboard_images() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(fs::path(QRL_SHARED_DATA_DIR) / "chessboard-7x7")) {
    if (e.path().extension() == ".jpg") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("qrl_calib_test_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// Reference of the data set's README: OpenCV 4.6, cornerSubPix winSize (11, 11), no flags.
constexpr double kRefRms = 0.565, kRefFx = 875.7, kRefFy = 871.0, kRefCx = 196.8, kRefCy = 222.4;

TEST(Intrinsics, RealChessboardPhotographsReachTheReference) {
  const std::vector<fs::path> files = chessboard_images();
  ASSERT_EQ(files.size(), 18u);
  const IntrinsicsResult r = calibrate_intrinsics(files, Chessboard{7, 7, 0.0195});
  ASSERT_TRUE(r.ok()) << r.failure;
  EXPECT_EQ(r.used_views, 18);
  EXPECT_TRUE(r.views_without_board.empty());
  EXPECT_NEAR(r.rms_px, kRefRms, 0.1 * kRefRms);
  EXPECT_NEAR(r.camera.fx(), kRefFx, 0.02 * kRefFx);
  EXPECT_NEAR(r.camera.fy(), kRefFy, 0.02 * kRefFy);
  EXPECT_NEAR(r.camera.cx(), kRefCx, 0.02 * kRefCx);
  EXPECT_NEAR(r.camera.cy(), kRefCy, 0.02 * kRefCy);
  EXPECT_EQ(r.camera.width, 640);
  EXPECT_EQ(r.camera.height, 480);
  EXPECT_TRUE(r.camera.validate().empty()) << r.camera.validate();
  RecordProperty("rms_px", std::to_string(r.rms_px));
  // Same number of corners per view: the overall RMS is the quadratic mean of the per-view RMS.
  double sum2 = 0;
  for (const ViewResult& v : r.views) {
    EXPECT_TRUE(v.board_found);
    EXPECT_EQ(v.corners_px.size(), 49u);
    EXPECT_GT(v.rms_px, 0.0);
    sum2 += v.rms_px * v.rms_px;
  }
  EXPECT_NEAR(std::sqrt(sum2 / 18.0), r.rms_px, 1e-6);
  // The per-view RMS equals our own reprojection with the camera model of the camera stage.
  const std::vector<Eigen::Vector3d> obj = Chessboard{7, 7, 0.0195}.object_points();
  for (const ViewResult& v : r.views) {
    double s = 0;
    for (size_t i = 0; i < obj.size(); ++i) {
      s += (r.camera.project(v.cam_T_board * obj[i]) - v.corners_px[i]).squaredNorm();
    }
    EXPECT_NEAR(std::sqrt(s / static_cast<double>(obj.size())), v.rms_px, 1e-3) << v.name;
  }
  for (double sd : r.intrinsics_std) EXPECT_GT(sd, 0.0);

  // The camera_info written by the camera stage reads back to the same camera.
  const fs::path dir = temp_dir("real");
  camera::write_camera_info(r.camera, dir / "camera.yaml");
  const camera::Camera back = camera::read_camera_info(dir / "camera.yaml");
  EXPECT_LT((back.K - r.camera.K).norm(), 1e-9);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(back.dist[i], r.camera.dist[i], 1e-12);
  fs::remove_all(dir);
}

TEST(Intrinsics, ViewsWithoutBoardAreListedAndTooFewAreRefused) {
  const std::vector<fs::path> real = chessboard_images();
  const fs::path dir = temp_dir("noboard");
  cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(128));
  cv::circle(blank, {320, 240}, 80, cv::Scalar(20), -1);
  ASSERT_TRUE(cv::imwrite((dir / "blank.png").string(), blank));

  std::vector<fs::path> four = {real[0], dir / "blank.png", real[3], real[7]};
  const IntrinsicsResult ok = calibrate_intrinsics(four, Chessboard{});
  ASSERT_TRUE(ok.ok()) << ok.failure;
  EXPECT_EQ(ok.used_views, 3);
  ASSERT_EQ(ok.views_without_board.size(), 1u);
  EXPECT_EQ(ok.views_without_board[0], (dir / "blank.png").string());
  EXPECT_FALSE(ok.views[1].board_found);

  std::vector<fs::path> three = {real[0], dir / "blank.png", real[3]};
  const IntrinsicsResult few = calibrate_intrinsics(three, Chessboard{});
  EXPECT_FALSE(few.ok());
  EXPECT_NE(few.failure.find("only 2 of 3"), std::string::npos) << few.failure;
  EXPECT_NE(few.failure.find("at least 3"), std::string::npos) << few.failure;
  ASSERT_EQ(few.views_without_board.size(), 1u);
  fs::remove_all(dir);
}

TEST(Intrinsics, ImagesOfDifferentSizesAreRefused) {
  const std::vector<fs::path> real = chessboard_images();
  const fs::path dir = temp_dir("sizes");
  cv::Mat small = cv::imread(real[1].string(), cv::IMREAD_GRAYSCALE);
  cv::resize(small, small, {320, 240});
  ASSERT_TRUE(cv::imwrite((dir / "small.png").string(), small));
  std::vector<fs::path> files = {real[0], dir / "small.png", real[2]};
  try {
    calibrate_intrinsics(files, Chessboard{});
    FAIL() << "no throw";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("small.png"), std::string::npos) << m;
    EXPECT_NE(m.find("320x240"), std::string::npos) << m;
    EXPECT_NE(m.find("640x480"), std::string::npos) << m;
    EXPECT_NE(m.find(real[0].string()), std::string::npos) << m;
  }
  fs::remove_all(dir);
}

TEST(Intrinsics, UnreadableImagesAreNamed) {
  const std::vector<fs::path> real = chessboard_images();
  const fs::path dir = temp_dir("unreadable");
  write_file_atomic(dir / "not_an_image.jpg", "this is text");
  for (const fs::path& bad : {dir / "not_an_image.jpg", dir / "missing.jpg"}) {
    std::vector<fs::path> files = {real[0], bad, real[2]};
    try {
      calibrate_intrinsics(files, Chessboard{});
      FAIL() << "no throw for " << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  }
  fs::remove_all(dir);
  EXPECT_THROW(calibrate_intrinsics(std::vector<fs::path>{}, Chessboard{}), Error);
  EXPECT_THROW(calibrate_intrinsics(real, Chessboard{7, 7, -1.0}), Error);
}

Eigen::Isometry3d board_pose(std::mt19937& rng, const Chessboard& b) {
  std::uniform_real_distribution<double> tilt(-0.6, 0.6), dist(0.35, 0.6), off(-0.05, 0.05);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(tilt(rng) * 0.5, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  // Board centre on the optical axis at the chosen distance, plus an offset.
  const Eigen::Vector3d centre((b.cols - 1) * b.square / 2, (b.rows - 1) * b.square / 2, 0);
  T.translation() = Eigen::Vector3d(off(rng), off(rng), dist(rng)) - T.linear() * centre;
  return T;
}

TEST(Intrinsics, ExactRecoveryFromNoiselessSyntheticCorners) {
  camera::Camera truth;
  truth.width = 640;
  truth.height = 480;
  truth.K << 812.5, 0, 331.2, 0, 809.1, 228.7, 0, 0, 1;
  truth.dist = {-0.21, 0.09, 0.0012, -0.0007, -0.015};
  const Chessboard board{9, 6, 0.025};
  std::mt19937 rng(31);
  std::vector<ViewResult> views;
  while (views.size() < 12) {
    const Eigen::Isometry3d T = board_pose(rng, board);
    ViewResult v;
    v.name = "synthetic " + std::to_string(views.size());
    v.board_found = true;
    bool inside = true;
    for (const Eigen::Vector3d& p : board.object_points()) {
      v.corners_px.push_back(truth.project(T * p));
      inside = inside && truth.is_inside(v.corners_px.back(), 5.0);
    }
    if (inside) views.push_back(v);
  }
  const IntrinsicsResult r = calibrate_from_corners(views, 640, 480, board);
  ASSERT_TRUE(r.ok()) << r.failure;
  EXPECT_LT(r.rms_px, 1e-3);  // float corners in OpenCV: ~1e-5 px quantisation
  EXPECT_LT((r.camera.K - truth.K).norm(), 0.05);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(r.camera.dist[i], truth.dist[i], 1e-3) << i;
}

TEST(Intrinsics, FindsTheCornersOfARenderedBoardToSubPixelAccuracy) {
  // A 7x7-inner-corner board rendered by warping a 20 px/square image through a known homography.
  const int sq = 20, n = 8;
  cv::Mat flat(sq * (n + 2), sq * (n + 2), CV_8UC1, cv::Scalar(230));
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      if ((r + c) % 2 == 0)
        cv::rectangle(flat, cv::Rect((c + 1) * sq, (r + 1) * sq, sq, sq), cv::Scalar(25), -1);
    }
  }
  // Flat pixel centre (x, y) in integer coordinates; the inner corner (i, j) is at (2 + i) * sq - 0.5.
  const cv::Point2f src[4] = {{-0.5f, -0.5f}, {199.5f, -0.5f}, {199.5f, 199.5f}, {-0.5f, 199.5f}};
  const cv::Point2f dst[4] = {{150.3f, 90.2f}, {470.9f, 120.6f}, {440.1f, 400.4f}, {170.7f, 380.8f}};
  const cv::Mat H = cv::getPerspectiveTransform(src, dst);
  cv::Mat big, image;
  // Supersample 4x before warping so the edges are area-averaged.
  cv::resize(flat, big, {}, 4, 4, cv::INTER_NEAREST);
  cv::Mat S = (cv::Mat_<double>(3, 3) << 0.25, 0, -0.375, 0, 0.25, -0.375, 0, 0, 1);  // big -> flat
  cv::Mat D = (cv::Mat_<double>(3, 3) << 4, 0, 1.5, 0, 4, 1.5, 0, 0, 1);              // image -> 4x image
  cv::Mat image4;
  cv::warpPerspective(big, image4, D * H * S, {640 * 4, 480 * 4}, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                      cv::Scalar(128));
  cv::resize(image4, image, {640, 480}, 0, 0, cv::INTER_AREA);
  const auto found = find_chessboard(image, Chessboard{7, 7, 0.02}, IntrinsicsOptions{});
  ASSERT_TRUE(found.has_value());
  ASSERT_EQ(found->size(), 49u);
  // Compare as sets (the detector may start from either end of the board).
  double worst = 0;
  for (int j = 0; j < 7; ++j) {
    for (int i = 0; i < 7; ++i) {
      std::vector<cv::Point2f> in = {{(2 + i) * sq - 0.5f, (2 + j) * sq - 0.5f}}, out;
      cv::perspectiveTransform(in, out, H);
      double best = 1e9;
      for (const Eigen::Vector2d& p : *found)
        best = std::min(best, std::hypot(p.x() - out[0].x, p.y() - out[0].y));
      worst = std::max(worst, best);
    }
  }
  EXPECT_LT(worst, 0.15);
  RecordProperty("worst_corner_error_px", std::to_string(worst));
  // No board in a flat image.
  EXPECT_FALSE(find_chessboard(cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)), Chessboard{}).has_value());
}

}  // namespace
}  // namespace qrl::calib

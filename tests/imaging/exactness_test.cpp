// Sharp renders are exact: ink area, corner positions, no aliasing at any distance, lens distortion.
#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <vector>

#include "imaging_test_support.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

using test::kObjectPayload;

struct Pose {
  double distance, yaw_deg, pitch_deg, roll_deg;
  Eigen::Vector2d offset;
};

// Poses where the frame's stroke is at least ~3 px wide in the image.
const Pose kPoses[] = {
    {0.6, 0, 0, 0, {0, 0}},         {1.0, 0, 0, 0, {0.3, -0.2}}, {1.0, 30, 10, 20, {40, -25}},
    {0.8, 50, -15, -35, {-60, 30}}, {1.5, 20, 35, 70, {90, 60}}, {0.5, -40, 20, 10, {10, 5}},
};

Eigen::Isometry3d pose_of(const Pose& p, const camera::Camera& cam) {
  return view_pose(p.distance, deg2rad(p.yaw_deg), deg2rad(p.pitch_deg), deg2rad(p.roll_deg), p.offset, &cam);
}

TEST(Exactness, FrameInkAreaMatchesTheProjectedArea) {
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const RenderOptions opt;
  const marker::Geometry& g = pattern.geometry();
  const double h_out = g.side() / 2, h_in = g.s(g.frame_side - 2 * g.frame_stroke) / 2;
  double worst = 0;
  for (const Pose& ps : kPoses) {
    const Eigen::Isometry3d pose = pose_of(ps, cam);
    const Rendered r = render(cam, {&pattern, pose}, opt);
    // Analytic: the projected outer square minus the projected inner square.
    const double analytic = test::shoelace(test::projected_square(cam, pose, h_out)) -
                            test::shoelace(test::projected_square(cam, pose, h_in));
    // Rendered: ink coverage summed over the pixels whose centre sees the band between the QR symbol
    // (half side 55 mm) and the ring (inner radius 110 mm), which holds the frame and paper only.
    double measured = 0;
    for (int v = 0; v < cam.height; ++v) {
      for (int u = 0; u < cam.width; ++u) {
        const Eigen::Vector2d q = test::plane_point(cam, pose, u, v);
        const double box = std::max(std::abs(q.x()), std::abs(q.y()));
        if (box < g.s(0.059) || q.norm() > g.s(0.105)) continue;
        measured += (opt.paper_level - r.image.at<std::uint8_t>(v, u)) / (opt.paper_level - opt.ink_level);
      }
    }
    const double rel = std::abs(measured - analytic) / analytic;
    worst = std::max(worst, rel);
    EXPECT_LT(rel, 1e-3) << "pose d=" << ps.distance << " yaw=" << ps.yaw_deg << ": rendered " << measured
                         << " px^2, analytic " << analytic << " px^2";
  }
  std::cout << "[ figure ] frame ink area, worst relative error over " << std::size(kPoses)
            << " poses: " << worst * 100 << " %\n";
  ::testing::Test::RecordProperty("frame_area_worst_relative_error", std::to_string(worst));
}

TEST(Exactness, MeasuredOuterCornersMatchTheGroundTruth) {
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const RenderOptions opt;
  double worst = 0, worst_rms = 0;
  for (const Pose& ps : kPoses) {
    const Eigen::Isometry3d pose = pose_of(ps, cam);
    const Rendered r = render(cam, {&pattern, pose}, opt);
    ASSERT_TRUE(r.truth[0].in_view);
    const auto measured =
        test::measure_corners(r.image, cam, pattern, pose, opt.paper_level, opt.ink_level, &worst_rms);
    for (int k = 0; k < 4; ++k) {
      const double err = (measured[k] - r.truth[0].corners_px[k]).norm();
      worst = std::max(worst, err);
      EXPECT_LT(err, 0.05) << "P" << k + 1 << " at d=" << ps.distance << " yaw=" << ps.yaw_deg;
    }
  }
  std::cout << "[ figure ] outer frame corners measured from sharp renders vs ground truth, worst over "
            << std::size(kPoses) << " poses x 4 corners: " << worst
            << " px (edge-point rms about the fitted lines " << worst_rms << " px)\n";
  ::testing::Test::RecordProperty("corner_worst_error_px", std::to_string(worst));
}

// Integrated intensity of the image relative to the flat background.
double signal(const cv::Mat& img, double background) {
  double s = 0;
  for (int v = 0; v < img.rows; ++v) {
    for (int u = 0; u < img.cols; ++u) s += img.at<std::uint8_t>(v, u) - background;
  }
  return s;
}

TEST(Exactness, SubPixelShiftsChangeTheTotalIntensitySmoothly) {
  // At 15 m the disc is ~17 px across and a QR module 0.15 px: a point-sampled render would flicker
  // by percents as it moves; an area-sampled one keeps the integrated intensity constant.
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const RenderOptions opt;
  std::vector<double> s;
  double magnitude = 0;
  for (int i = 0; i <= 20; ++i) {
    Eigen::Isometry3d pose = view_pose(15.0, deg2rad(20), deg2rad(10), deg2rad(5));
    pose.translation().x() += 0.05 * i * 15.0 / cam.fx();  // 0.05 px steps
    pose.translation().y() += 0.03 * i * 15.0 / cam.fy();
    const Rendered r = render(cam, {&pattern, pose}, opt);
    s.push_back(signal(r.image, opt.background_level));
    cv::Mat diff;
    cv::absdiff(r.image, cv::Scalar(opt.background_level), diff);
    magnitude = std::max(magnitude, cv::sum(diff)[0]);
  }
  double worst = 0;
  for (double v : s) worst = std::max(worst, std::abs(v - s[0]));
  // For comparison (same shifts, same measure): one ray per pixel centre varies by 10 %, a regular
  // 4 x 4 grid per pixel by 3.2 %; 8-bit rounding alone accounts for ~0.05 %.
  EXPECT_LT(worst, 2e-3 * magnitude) << "integrated intensity varies by " << worst << " of " << magnitude;
  std::cout << "[ figure ] 15 m, 20 sub-pixel shifts: integrated intensity varies by "
            << worst / magnitude * 100 << " % of the landmark's total contrast\n";
}

TEST(Exactness, FarRendersMatchADenselySupersampledReference) {
  // No moire: the adaptive render equals a 48 x 48-samples-per-pixel reference at distances where the
  // QR modules are far below a pixel.
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  RenderOptions ref_opt;
  ref_opt.min_samples_per_axis = ref_opt.max_samples_per_axis = 48;
  for (double d : {4.0, 8.0, 20.0}) {
    const SceneLandmark lm{&pattern, view_pose(d, deg2rad(35), deg2rad(-10), deg2rad(12), {3.3, 1.7})};
    const cv::Mat a = render(cam, lm).image, b = render(cam, lm, ref_opt).image;
    cv::Mat diff;
    cv::absdiff(a, b, diff);
    double max_diff;
    cv::minMaxLoc(diff, nullptr, &max_diff);
    const double mean = cv::sum(diff)[0] / cv::countNonZero((a != 128) | (b != 128));
    // The worst pixels are QR texture (modules < 2 px), supersampled with 100..1024 samples.
    EXPECT_LE(max_diff, 8) << d << " m";
    EXPECT_LT(mean, 0.5) << d << " m";
    std::cout << "[ figure ] " << d << " m: adaptive vs 48x48 reference, max |diff| " << max_diff
              << " levels, mean over the landmark " << mean << "\n";
  }
}

TEST(Exactness, CodeModulesMatchABruteForceAreaAverage) {
  // Close up, where the code's modules are several pixels wide and most pixels inside the frame are
  // crossed by a module edge: every pixel inside the frame (its stroke, the quiet zone, the code)
  // against a 64 x 64 grid of point samples of the pattern (a pixel = ink + (paper - ink) x its paper
  // fraction).
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const RenderOptions opt;
  constexpr int kGrid = 64;
  for (const Pose& pose : {Pose{0.6, 25, -10, 15, {20, -10}}, Pose{1.2, -40, 20, 35, {-50, 30}}}) {
    const Eigen::Isometry3d c_T_o = pose_of(pose, cam);
    const cv::Mat img = render(cam, {&pattern, c_T_o}, opt).image;
    const double inner = pattern.geometry().side() / 2;
    double worst = 0, sum = 0;
    int pixels = 0;
    for (int v = 0; v < img.rows; ++v) {
      for (int u = 0; u < img.cols; ++u) {
        bool inside = true;
        for (const auto& [du, dv] : {std::pair{-0.5, -0.5}, {0.5, -0.5}, {-0.5, 0.5}, {0.5, 0.5}}) {
          const Eigen::Vector2d q = test::plane_point(cam, c_T_o, u + du, v + dv);
          inside = inside && std::abs(q.x()) < inner && std::abs(q.y()) < inner;
        }
        if (!inside) continue;
        int paper = 0;
        for (int j = 0; j < kGrid; ++j) {
          for (int i = 0; i < kGrid; ++i) {
            const Eigen::Vector2d q =
                test::plane_point(cam, c_T_o, u - 0.5 + (i + 0.5) / kGrid, v - 0.5 + (j + 0.5) / kGrid);
            paper += pattern.ink(q.x(), q.y()) == marker::Pattern::Ink::Paper ? 1 : 0;
          }
        }
        const double expected = opt.ink_level + (opt.paper_level - opt.ink_level) * paper / (kGrid * kGrid);
        const double diff = std::abs(img.at<std::uint8_t>(v, u) - expected);
        worst = std::max(worst, diff);
        sum += diff;
        ++pixels;
      }
    }
    ASSERT_GT(pixels, 2000) << pose.distance << " m";
    // The reference's own error: an edge through a 64 x 64 grid, up to ~1.5 levels; the 8-bit rounding 0.5.
    EXPECT_LE(worst, 2.0) << pose.distance << " m";
    EXPECT_LT(sum / pixels, 0.35) << pose.distance << " m";
    std::cout << "[ figure ] " << pose.distance << " m, " << pixels << " pixels inside the frame: render vs "
              << kGrid << "x" << kGrid << " point samples, max |diff| " << worst << " levels, mean " << sum / pixels
              << "\n";
  }
}

TEST(Exactness, RingAndDiscEdgesMatchABruteForceAreaAverage) {
  // The curved edges (the ring's two circles, the notch, the paper disc's rim on the background),
  // which are integrated as a polygon plus a parabolic segment: every pixel whose footprint lies in
  // the band of radii 95-165 mm against a 32 x 32 grid of point samples. The worst pixels hold a
  // corner of the notch (sampled, not integrated); 99.9% are within 1.5 levels.
  const marker::Pattern pattern(kObjectPayload);
  const camera::Camera cam = camera::paper_camera();
  const RenderOptions opt;
  const marker::Rgb rc = pattern.ring_colour();
  const double ring_level =
      opt.ink_level + (opt.paper_level - opt.ink_level) * (0.299 * rc.r + 0.587 * rc.g + 0.114 * rc.b) / 255.0;
  const auto level = [&](marker::Pattern::Ink ink) {
    switch (ink) {
      case marker::Pattern::Ink::Paper: return opt.paper_level;
      case marker::Pattern::Ink::Black: return opt.ink_level;
      case marker::Pattern::Ink::Ring: return ring_level;
      case marker::Pattern::Ink::Outside: break;
    }
    return opt.background_level;
  };
  constexpr int kGrid = 32;
  for (const Pose& pose : {Pose{0.7, 25, -10, 15, {20, -10}}, Pose{1.5, -45, 20, 35, {-50, 30}}}) {
    const Eigen::Isometry3d c_T_o = pose_of(pose, cam);
    const cv::Mat img = render(cam, {&pattern, c_T_o}, opt).image;
    double worst = 0, sum = 0;
    int pixels = 0;
    std::vector<double> diffs;
    for (int v = 0; v < img.rows; ++v) {
      for (int u = 0; u < img.cols; ++u) {
        bool inside = true;
        for (const auto& [du, dv] : {std::pair{-0.5, -0.5}, {0.5, -0.5}, {-0.5, 0.5}, {0.5, 0.5}}) {
          const double r = test::plane_point(cam, c_T_o, u + du, v + dv).norm();
          inside = inside && r > 0.095 && r < 0.165;
        }
        if (!inside) continue;
        double expected = 0;
        for (int j = 0; j < kGrid; ++j) {
          for (int i = 0; i < kGrid; ++i) {
            const Eigen::Vector2d q =
                test::plane_point(cam, c_T_o, u - 0.5 + (i + 0.5) / kGrid, v - 0.5 + (j + 0.5) / kGrid);
            expected += level(pattern.ink(q.x(), q.y()));
          }
        }
        expected /= kGrid * kGrid;
        const double diff = std::abs(img.at<std::uint8_t>(v, u) - expected);
        worst = std::max(worst, diff);
        sum += diff;
        diffs.push_back(diff);
        ++pixels;
      }
    }
    ASSERT_GT(pixels, 2000) << pose.distance << " m";
    std::sort(diffs.begin(), diffs.end());
    const double p999 = diffs[static_cast<std::size_t>(0.999 * (diffs.size() - 1))];
    EXPECT_LE(p999, 1.5) << pose.distance << " m";
    EXPECT_LE(worst, 10.0) << pose.distance << " m";
    EXPECT_LT(sum / pixels, 0.1) << pose.distance << " m";
    std::cout << "[ figure ] " << pose.distance << " m, " << pixels << " pixels on the rings and the disc's rim: render vs "
              << kGrid << "x" << kGrid << " point samples, max |diff| " << worst << " levels, 99.9th percentile " << p999
              << ", mean " << sum / pixels << "\n";
  }
}

TEST(Exactness, LensDistortionBendsStraightEdgesAsTheModelSays) {
  const marker::Pattern pattern(kObjectPayload);
  camera::Camera cam = camera::paper_camera();
  cam.dist = {-0.35, 0.15, 0.0, 0.0, 0.0};
  const RenderOptions opt;
  // Near the image's left edge, where barrel distortion bends vertical lines most.
  const Eigen::Isometry3d pose = view_pose(0.6, 0.0, 0.0, 0.0, {-186.0, 0.0}, &cam);
  const Rendered r = render(cam, {&pattern, pose}, opt);
  ASSERT_TRUE(r.truth[0].in_view);
  const auto corners3 = pattern.geometry().corners();
  for (int k = 0; k < 4; ++k) EXPECT_EQ(r.truth[0].corners_px[k], cam.project(pose * corners3[k]));
  // The left side (P2 -> P3, y_o = +s/2): on each row, where the projected 3-D edge crosses it.
  const Eigen::Vector3d a = pose * corners3[1], b = pose * corners3[2];
  const double h_in = pattern.geometry().s(0.143 - 2 * 0.008) / 2;
  const Eigen::Vector3d ai = pose * Eigen::Vector3d(-h_in, h_in, 0),
                        bi = pose * Eigen::Vector3d(h_in, h_in, 0);
  const auto crossing = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& q, double row) {
    double lo = 0, hi = 1;  // p is the bottom end (larger v)
    for (int i = 0; i < 60; ++i) {
      const double m = (lo + hi) / 2;
      (cam.project(p + m * (q - p)).y() > row ? lo : hi) = m;
    }
    return cam.project(p + lo * (q - p)).x();
  };
  const Eigen::Vector2d pa = cam.project(a), pb = cam.project(b);
  double worst = 0, bow = 0;
  int rows = 0;
  for (int v = static_cast<int>(pb.y()) + 10; v <= static_cast<int>(pa.y()) - 10; ++v) {
    const double outer = crossing(a, b, v), inner = crossing(ai, bi, v);
    // Coverage integration across the edge, paper on the left.
    const int stop = static_cast<int>(std::lround((outer + inner) / 2));
    const int start = static_cast<int>(std::lround(outer)) - 3;
    double covered = 0;
    for (int u = start; u <= stop; ++u) {
      covered += (opt.paper_level - r.image.at<std::uint8_t>(v, u)) / (opt.paper_level - opt.ink_level);
    }
    const double measured = stop + 0.5 - covered;
    worst = std::max(worst, std::abs(measured - outer));
    // Distance of the true curve from the chord between the projected corners.
    const double t = (v - pa.y()) / (pb.y() - pa.y());
    bow = std::max(bow, std::abs(outer - (pa.x() + t * (pb.x() - pa.x()))));
    ++rows;
  }
  ASSERT_GT(rows, 100);
  EXPECT_GT(bow, 1.0);     // the edge is visibly curved...
  EXPECT_LT(worst, 0.05);  // ...and the render follows the curve
  std::cout << "[ figure ] distorted edge (k1 = -0.35): bows " << bow << " px from its chord; rendered edge "
            << "within " << worst << " px of the model over " << rows << " rows\n";
}

}  // namespace
}  // namespace qrl::imaging

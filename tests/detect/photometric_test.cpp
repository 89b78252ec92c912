// The photometric pose refinement (src/detect/photometric.cpp) on its own: from a pose near the
// truth, on rendered views whose blur and light it must model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <utility>

#include "../../src/detect/internal.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/pose.hpp"
#include "median.hpp"

namespace qrl::detect::internal {
namespace {

const char* kObject = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

struct View {
  camera::Camera cam = camera::paper_camera();
  marker::Geometry g{};
  marker::Pattern pattern{kObject};
  imaging::Rendered render(double dist, double yaw_deg, double roll_deg, const imaging::RenderOptions& opt) {
    imaging::SceneLandmark lm{&pattern, imaging::view_pose(dist, yaw_deg * M_PI / 180, 0.05, roll_deg * M_PI / 180, {0, 0}, &cam)};
    return imaging::render(cam, lm, opt);
  }
};

// The truth moved by 0.3 deg and 2 mm per metre of range: where the edge fit leaves it, roughly.
Eigen::Isometry3d nudged(const Eigen::Isometry3d& truth) {
  pose::Vector6d d;
  const double z = truth.translation().z();
  d << 0.002 * z, -0.0015 * z, 0.002 * z, 0.3 * M_PI / 180, -0.2 * M_PI / 180, 0.1 * M_PI / 180;
  return pose::perturbed(truth, d);
}

// Where the edge fit leaves a far pose, roughly: a quarter pixel across, 0.3% in range.
Eigen::Isometry3d far_start(const Eigen::Isometry3d& truth, const camera::Camera& cam) {
  pose::Vector6d d;
  const double z = truth.translation().z(), px = z / cam.fx();
  d << 0.25 * px, -0.2 * px, 0.003 * z, 0.2 * M_PI / 180, -0.15 * M_PI / 180, 0.1 * M_PI / 180;
  return pose::perturbed(truth, d);
}

double deg(double rad) { return rad * 180 / M_PI; }

// The detector's pixel budget for the fit.
const int kMaxPixels = Options{}.photometric_max_pixels;

// The fit's Jacobian moves each pixel's plane point with the pose analytically: against central
// differences through the perturbed pose's homography (the pixel's ray met again), at views near
// and far, head-on and at 70 deg, at the disc's centre and at two points off it, with a camera
// matrix that has skew and an off-centre principal point.
TEST(Photometric, APixelsPlanePointMovesWithThePoseAsTheHomographySays) {
  Eigen::Matrix3d K;
  K << 800, 1.5, 300, 0, 790, 260, 0, 0, 1;
  camera::Camera cam = camera::paper_camera();
  cam.K = K;
  // The plane point seen at `pixel` under T (d(plane)/d(pixel) below is its central difference).
  const auto plane_point = [&](const Eigen::Isometry3d& T, const Eigen::Vector2d& pixel) {
    Eigen::Matrix3d H;
    H << T.linear().leftCols<2>(), T.translation();
    const Eigen::Vector3d w = (K * H).inverse() * pixel.homogeneous();
    return Eigen::Vector2d(w.head<2>() / w.z());
  };
  int checked = 0;
  double worst = 0;
  for (const double dist : {0.4, 3.0, 15.0}) {
    for (const double yaw : {0.0, 35.0, 70.0}) {
      const Eigen::Isometry3d T = imaging::view_pose(dist, yaw * M_PI / 180, 0.2, 0.4, {25, -15}, &cam);
      for (const Eigen::Vector2d& at :
           {Eigen::Vector2d(0, 0), Eigen::Vector2d(0.06, -0.03), Eigen::Vector2d(-0.1, 0.09)}) {
        const Eigen::Vector3d c = K * (T * Eigen::Vector3d(at.x(), at.y(), 0));
        const Eigen::Vector2d pixel = c.head<2>() / c.z();
        const Eigen::Vector2d p = plane_point(T, pixel);
        ASSERT_LT((p - at).norm(), 1e-9);
        constexpr double e = 1e-3;  // (px)
        Eigen::Matrix2d Jp;
        for (int i = 0; i < 2; ++i) {
          Jp.col(i) = (plane_point(T, pixel + e * Eigen::Vector2d::Unit(i)) -
                       plane_point(T, pixel - e * Eigen::Vector2d::Unit(i))) /
                      (2 * e);
        }
        Eigen::Matrix<double, 2, 6> D;
        D.row(0) = plane_gradient_along_pose(K, T, pixel, p, Jp, Eigen::RowVector2d(1, 0));
        D.row(1) = plane_gradient_along_pose(K, T, pixel, p, Jp, Eigen::RowVector2d(0, 1));
        for (int j = 0; j < 6; ++j) {
          const double h = j < 3 ? 1e-5 * dist : 1e-5;
          const pose::Vector6d d = h * pose::Vector6d::Unit(j);
          const Eigen::Vector2d fd =
              (plane_point(pose::perturbed(T, d), pixel) - plane_point(pose::perturbed(T, -d), pixel)) /
              (2 * h);
          const double scale = std::max(1.0, fd.norm());
          worst = std::max(worst, (D.col(j) - fd).norm() / scale);
          EXPECT_LT((D.col(j) - fd).norm(), 1e-6 * scale)
              << "dist " << dist << " yaw " << yaw << " column " << j;
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 162);
  std::printf("plane point's Jacobian against differences: worst %.2e (relative)\n", worst);
}

// Near with uneven light (+-30% across the image): without the light gradient among the levels the
// model's single paper and ink levels are wrong by up to 15% at the disc's sides and the pose tilts
// to explain it; with it (`shading`, the detector's choice for rings of 40 px and more) the gradient
// is absorbed. Measured: median 0.020 deg with shading against 0.138 deg without.
TEST(Photometric, UnevenLightIsAbsorbedByTheShadingLevels) {
  View v;
  std::vector<double> with, without;
  int k = 0;
  for (double roll : {10.0, 100.0, 190.0, 280.0}) {
    imaging::RenderOptions opt;
    opt.defocus_sigma_px = 1.5;
    opt.noise_sigma = 1;
    opt.seed = static_cast<std::uint64_t>(++k);
    opt.illumination_gradient = Eigen::Vector2d(0.6, 0.3);
    const imaging::Rendered r = v.render(0.7, 30, roll, opt);
    const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
    const Eigen::Isometry3d start = nudged(truth);
    const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 1.5, kMaxPixels);
    for (bool shading : {true, false}) {
      const PhotometricResult p =
          refine_photometric(r.image, v.cam.K, v.g, pixels, 200, start, 1.5, {.shading = shading});
      ASSERT_TRUE(p.ok) << "roll " << roll;
      (shading ? with : without).push_back(deg(pose::rotation_error(p.cam_T_landmark, truth)));
    }
  }
  const double med_with = test::median_of(with), med_without = test::median_of(without);
  std::printf("uneven light: rotation median %.4f deg with shading, %.4f deg without\n", med_with, med_without);
  EXPECT_LT(med_with, 0.3 * med_without);
  EXPECT_LT(*std::max_element(with.begin(), with.end()), 0.05);
}

// The blur is a parameter of the fit: from a start 0.7 px off, it comes back to the renderer's
// Gaussian (the renderer's pixel box is the model's 1/12 px^2), and the pose with it. This
// exercises the analytic sigma column of the Jacobian. Measured: sigma 0.796 / 1.503 / 2.497 px for
// 0.8 / 1.5 / 2.5, rotation 0.022 / 0.030 / 0.043 deg, translation 0.5 / 1.3 / 3.0 mm at 2 m (the
// same with 20 iterations instead of 6: converged).
TEST(Photometric, FitsTheBlurItIsShown) {
  View v;
  for (double blur : {0.8, 1.5, 2.5}) {
    imaging::RenderOptions opt;
    opt.defocus_sigma_px = blur;
    opt.noise_sigma = 1;
    opt.seed = 7;
    const imaging::Rendered r = v.render(2.0, 35, 40, opt);
    const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
    const Eigen::Isometry3d start = nudged(truth);
    const double sigma0 = blur + 0.7;
    const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, sigma0, kMaxPixels);
    const PhotometricResult p =
        refine_photometric(r.image, v.cam.K, v.g, pixels, 200, start, sigma0, {.shading = true});
    ASSERT_TRUE(p.ok) << "blur " << blur;
    EXPECT_NEAR(p.sigma_px, blur, 0.1 * blur + 0.05) << "blur " << blur;
    EXPECT_LT(deg(pose::rotation_error(p.cam_T_landmark, truth)), 0.08) << "blur " << blur;
    EXPECT_LT((p.cam_T_landmark.translation() - truth.translation()).norm(), 0.0025 * truth.translation().norm()) << "blur " << blur;
  }
}

// Far away (8-12 m, the ring 10-15 px) the QR symbol's modules are finer than a pixel: modelled as
// one grey square (`qr_level`, the detector's choice under kPhotometricQrLevelRadiusPx), its pixels
// and the frame's join the fit, where without it they are left out and only the ring and the margin
// carry the pose. 24 sharp views at yaw 30-45 deg, refined each way from where the edge fit leaves a
// far pose. Measured: median rotation error 0.091 deg with, 0.125 deg without. (Its effect on the
// planar branch, 27 -> 12 wrong of 3601 sweep poses at yaw >= 15, is in docs/results.md.)
TEST(Photometric, FarCodeAsOneGreyAddsTheFrameToTheFit) {
  View v;
  std::vector<double> err_with, err_without;
  int k = 0;
  for (double dist : {8.0, 10.0, 12.0})
    for (double yaw : {30.0, 45.0})
      for (double roll : {15.0, 105.0, 195.0, 285.0}) {
        imaging::RenderOptions opt;
        opt.noise_sigma = 2;
        opt.seed = static_cast<std::uint64_t>(++k);
        const imaging::Rendered r = v.render(dist, yaw, roll, opt);
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        const Eigen::Isometry3d start = far_start(truth, v.cam);
        for (bool qr_level : {true, false}) {
          const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 0.5, kMaxPixels, qr_level);
          const PhotometricResult p =
              refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 0.5, {.qr_level = qr_level});
          ASSERT_TRUE(p.ok) << dist << " m, yaw " << yaw << ", roll " << roll;
          (qr_level ? err_with : err_without).push_back(deg(pose::rotation_error(p.cam_T_landmark, truth)));
        }
      }
  const double med_with = test::median_of(err_with), med_without = test::median_of(err_without);
  std::printf("far, code as one grey: rotation median %.3f deg with, %.3f deg without\n", med_with, med_without);
  EXPECT_LT(med_with, 0.85 * med_without);
  EXPECT_LT(*std::max_element(err_with.begin(), err_with.end()), 0.5);
}

// The pixel's footprint across an edge with the pixel's square (pixel_footprint_cdf) against the
// integral it stands for, P(a U1 + b U2 + s N <= d) = mean over the square of Phi((d - a u - b v) / s),
// by the midpoint rule on 400 x 400 nodes; its density and d/ds against central differences; and
// without blur (s small) the trapezoid's own CDF. Trapezoids, a box (b = 0, an edge along the
// pixel grid) and a triangle (a = b, 45 deg), blurs from a fiftieth of the square to twice it.
TEST(Photometric, PixelFootprintIsTheSquareBlurred) {
  const auto numeric = [](double d, double a, double b, double s) {
    constexpr int n = 400;
    double sum = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const double u = (i + 0.5) / n - 0.5, v = (j + 0.5) / n - 0.5;
        sum += 0.5 * std::erfc(-(d - a * u - b * v) / s * M_SQRT1_2);
      }
    return sum / (n * n);
  };
  double worst = 0, worst_density = 0, worst_ds = 0;
  for (const auto& [a, b] : std::vector<std::pair<double, double>>{{1.0, 0.0}, {0.8, 0.6}, {0.7071, 0.7071}, {1.3, 0.2}})
    for (double s : {0.05, 0.3, 1.0, 2.0})
      for (double d : {-1.5, -0.6, -0.3, -0.05, 0.0, 0.2, 0.45, 0.9}) {
        double density = 0, d_ds = 0;
        const double G = pixel_footprint_cdf(d, a, b, s, &density, &d_ds);
        worst = std::max(worst, std::abs(G - numeric(d, a, b, s)));
        const double h = 1e-4;
        const double fd = (pixel_footprint_cdf(d + h, a, b, s) - pixel_footprint_cdf(d - h, a, b, s)) / (2 * h);
        const double fs = (pixel_footprint_cdf(d, a, b, s + h) - pixel_footprint_cdf(d, a, b, s - h)) / (2 * h);
        worst_density = std::max(worst_density, std::abs(density - fd));
        worst_ds = std::max(worst_ds, std::abs(d_ds - fs));
      }
  std::printf("pixel footprint: CDF within %.2g of the integral, density %.2g, d/ds %.2g of the differences\n", worst,
              worst_density, worst_ds);
  EXPECT_LT(worst, 2e-5);
  EXPECT_LT(worst_density, 1e-4);
  EXPECT_LT(worst_ds, 1e-4);
  // No blur to speak of (its second-order term, s^2 / (2 a b) on the quadratic parts, is 1.4e-8
  // here): the trapezoid of bases a + b and a - b (a >= b) itself.
  const double a = 0.9, b = 0.4;
  for (double d = -0.7; d <= 0.7; d += 0.05) {
    const double lo = -(a + b) / 2, k0 = -(a - b) / 2;
    double want;
    if (d <= lo) want = 0;
    else if (d <= k0) want = (d - lo) * (d - lo) / (2 * a * b);
    else if (d <= -k0) want = b / (2 * a) + (d - k0) / a;
    else if (d <= -lo) want = 1 - (-lo - d) * (-lo - d) / (2 * a * b);
    else want = 1;
    EXPECT_NEAR(pixel_footprint_cdf(d, a, b, 1e-4), want, 1e-6) << "d " << d;
  }
}

// A sharp image's pixel is its square: far away (10-14 m, yaw 15-45 deg, sharp, noise 0 and 2), the
// fit with the pixel's square against the same fit with a Gaussian of the square's variance, both
// from where the edge fit leaves a far pose. Measured: rotation error median 0.095 deg with the
// square, 0.178 deg with the Gaussian (which also fits a blur of 0.1-0.2 px that is not there).
TEST(Photometric, ASharpImagesPixelsAreSquares) {
  View v;
  std::vector<double> err_box, err_gauss;
  int k = 0;
  for (double dist : {10.0, 12.0, 14.0})
    for (double yaw : {15.0, 30.0, 45.0})
      for (double roll : {20.0, 200.0}) {
        imaging::RenderOptions opt;
        opt.noise_sigma = 2.0 * (k % 2);
        opt.seed = static_cast<std::uint64_t>(500 + ++k);
        const imaging::Rendered r = v.render(dist, yaw, roll, opt);
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        const Eigen::Isometry3d start = far_start(truth, v.cam);
        const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 0.0, kMaxPixels, true);
        for (bool box : {true, false}) {
          const PhotometricResult p = refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 0.0,
                                                         {.qr_level = true, .pixel_box = box});
          ASSERT_TRUE(p.ok) << dist << " m, yaw " << yaw << ", roll " << roll;
          (box ? err_box : err_gauss).push_back(deg(pose::rotation_error(p.cam_T_landmark, truth)));
          if (box) {
            EXPECT_LT(p.sigma_px, 0.1) << dist << " m, yaw " << yaw << ": a sharp image's blur";
          }
        }
      }
  const double med_box = test::median_of(err_box), med_gauss = test::median_of(err_gauss);
  std::printf("far and sharp: rotation median %.3f deg with the pixel's square, %.3f deg with a Gaussian\n", med_box,
              med_gauss);
  EXPECT_LT(med_box, 0.7 * med_gauss);
}

// The fit stops when a step would move the pose by under a tenth of its standard deviation, and does
// not try such steps: 12 far views (6-12 m, yaw 20-45 deg, 1 px of blur, noise 4), fitted with up to
// 30 iterations from where the edge fit leaves a far pose, against the same fit run until no step
// decreases the cost (converged = 0). Measured: 2-4 iterations and no step refused; run to the end,
// 4-27 iterations and 12-62 steps tried, 8-35 of them refused (every fit's last iteration refused 8
// until session 20, when a gain under 1e-6 of the cost stopped it), for poses at most 0.071
// standard deviations (the fit's own covariance) from the converged ones.
TEST(Photometric, AConvergedFitTriesNoStepItCannotUse) {
  View v;
  int k = 0;
  for (double dist : {6.0, 9.0, 12.0})
    for (double yaw : {20.0, 45.0})
      for (double roll : {40.0, 250.0}) {
        imaging::RenderOptions opt;
        opt.defocus_sigma_px = 1;
        opt.noise_sigma = 4;
        opt.seed = static_cast<std::uint64_t>(300 + ++k);
        const imaging::Rendered r = v.render(dist, yaw, roll, opt);
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        const Eigen::Isometry3d start = far_start(truth, v.cam);
        const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 1, kMaxPixels, true);
        const PhotometricResult p = refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 1,
                                                       {.qr_level = true, .max_iterations = 30});
        const PhotometricResult full =
            refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 1,
                               {.qr_level = true, .max_iterations = 30, .converged = 0.0});
        ASSERT_TRUE(p.ok && full.ok) << dist << " m, yaw " << yaw << ", roll " << roll;
        EXPECT_LT(p.iterations, 30) << dist << " m, yaw " << yaw << ": did not converge";
        EXPECT_LE(p.tried_steps - p.iterations, 1) << dist << " m, yaw " << yaw << ", roll " << roll;
        // The two poses apart in the fit's standard deviations (Mahalanobis, in the covariance's
        // parameters: pose::perturbed's (dt, dtheta) with full = (t + dt, Exp(dtheta) R)).
        pose::Vector6d d;
        const Eigen::AngleAxisd aa(full.cam_T_landmark.linear() * p.cam_T_landmark.linear().transpose());
        d.head<3>() = full.cam_T_landmark.translation() - p.cam_T_landmark.translation();
        d.tail<3>() = aa.angle() * aa.axis();
        const double apart = std::sqrt(d.dot(p.covariance.ldlt().solve(d)));
        std::printf("%4.1f m, yaw %2.0f, roll %3.0f: %d iterations, %d steps tried; run to the end: %d, %d; %.4f sd apart\n",
                    dist, yaw, roll, p.iterations, p.tried_steps, full.iterations, full.tried_steps, apart);
        EXPECT_LT(apart, 0.15) << dist << " m, yaw " << yaw << ", roll " << roll;
      }
}

// Blurred, a circle's edge lies s_t^2 / (2 rho) inside it (the footprint's tangential spread s_t,
// the radius rho): far away a tenth of a pixel, which a model of straight edges takes for a smaller
// ring, so a range too long. 16 views at 5-10 m, yaw 20-40 deg, 2 px of blur, refined from where
// the edge fit leaves a far pose. Measured: range error median 0.11%, worst 1.0% (10 m, 40 deg)
// with the curvature in the model; 1.47%, worst 3.0% without it, every view 0.54% or more (the
// sweep's head-on blur-2 views at 4-8 m: 0.57% -> 0.02%, docs/results.md, session 18).
TEST(Photometric, AFarBlurredRingIsNotTakenForASmallerOne) {
  View v;
  std::vector<double> range_err;
  int k = 0;
  for (double dist : {5.0, 6.5, 8.0, 10.0})
    for (double yaw : {20.0, 40.0})
      for (double roll : {30.0, 210.0}) {
        imaging::RenderOptions opt;
        opt.defocus_sigma_px = 2;
        opt.noise_sigma = 1;
        opt.seed = static_cast<std::uint64_t>(100 + ++k);
        const imaging::Rendered r = v.render(dist, yaw, roll, opt);
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        const Eigen::Isometry3d start = far_start(truth, v.cam);
        const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 2, kMaxPixels, true);
        const PhotometricResult p = refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 2,
                                                       {.qr_level = true, .max_iterations = 20});
        ASSERT_TRUE(p.ok) << dist << " m, yaw " << yaw << ", roll " << roll;
        range_err.push_back(100 * std::abs(p.cam_T_landmark.translation().norm() / truth.translation().norm() - 1));
      }
  const double med = test::median_of(range_err), worst = *std::max_element(range_err.begin(), range_err.end());
  std::printf("far, 2 px of blur: range error median %.4f%%, worst %.4f%%\n", med, worst);
  EXPECT_LT(med, 0.3);
  EXPECT_LT(worst, 1.5);
}

// Over clutter the rim meets dark shapes on one side and light ones on the other: with one level
// for all the surroundings, the model's blurred rim is wrong on both sides, and the pose tilts to
// explain it, by up to degrees. With the surroundings as 8 levels around the rim (the detector's
// choice), and their pixels beyond the rim in the fit, it does not. 16 views at 5-7 m, yaw 30-45
// deg, 1 px of blur, the background dark (40) left of the disc's centre and light (200) right of it.
// Measured: rotation error worst 0.41 deg with 8 levels, 2.82 deg with one (views at 7 m, 0.7-2.8
// deg in 4 of 16 with one level). The medians are alike (0.21 and 0.18 deg): the noise's share at
// this range is of that size.
TEST(Photometric, BackgroundLevelsAroundTheRimFollowDarkAndLightSurroundings) {
  View v;
  std::vector<double> err8, err1;
  int k = 0;
  for (double dist : {5.0, 7.0})
    for (double yaw : {30.0, 45.0})
      for (double roll : {15.0, 105.0, 195.0, 285.0}) {
        imaging::RenderOptions opt;
        opt.defocus_sigma_px = 1.0;
        opt.noise_sigma = 2;
        opt.seed = static_cast<std::uint64_t>(++k);
        opt.background = imaging::Background::Image;
        opt.background_image = cv::Mat(v.cam.height, v.cam.width, CV_8UC1, cv::Scalar(200));
        opt.background_image.colRange(0, v.cam.width / 2).setTo(40);
        const imaging::Rendered r = v.render(dist, yaw, roll, opt);
        const Eigen::Isometry3d& truth = r.truth[0].cam_T_landmark;
        const Eigen::Isometry3d start = nudged(truth);
        // (Ring radius 17-24 px: the code as one grey, as the detector fits it there.)
        const auto pixels = photometric_pixels(r.image, v.cam.K, v.g, start, 1.0, kMaxPixels, true);
        for (int sectors : {8, 1}) {
          const PhotometricResult p = refine_photometric(r.image, v.cam.K, v.g, pixels, 190, start, 1.0,
                                                         {.qr_level = true, .background_sectors = sectors});
          ASSERT_TRUE(p.ok) << dist << " m, yaw " << yaw << ", roll " << roll << ", " << sectors << " levels";
          (sectors == 8 ? err8 : err1).push_back(deg(pose::rotation_error(p.cam_T_landmark, truth)));
        }
      }
  const double max8 = *std::max_element(err8.begin(), err8.end()), max1 = *std::max_element(err1.begin(), err1.end());
  std::printf("dark and light surroundings: rotation median %.3f / worst %.3f deg with 8 levels, %.3f / %.3f deg with one\n",
              test::median_of(err8), max8, test::median_of(err1), max1);
  EXPECT_LT(max8, 0.5 * max1);
  EXPECT_LT(max8, 0.6);
  const imaging::Rendered any = v.render(5.0, 30, 15, {});
  EXPECT_THROW(refine_photometric(
                   any.image, v.cam.K, v.g, std::vector<Eigen::Vector2i>(100, Eigen::Vector2i(320, 240)), 190,
                   any.truth[0].cam_T_landmark, 1.0, {.qr_level = true, .background_sectors = 9}),
               qrl::Error);
}

// The pixel set: a far disc's every pixel (outside the QR symbol, and a rim beyond it) when they are fewer than the cap;
// a near disc's capped set, all of them next to the pattern's edges, the same on every call.
TEST(Photometric, PixelsAreTheWholeFarDiscOrTheEdgesOfANearOne) {
  View v;
  imaging::RenderOptions opt;
  opt.defocus_sigma_px = 1.0;
  const auto inside_disc_outside_code = [&](const std::vector<Eigen::Vector2i>& px, const Eigen::Isometry3d& T) {
    Eigen::Matrix3d H;
    H << T.linear().col(0), T.linear().col(1), T.translation();
    const Eigen::Matrix3d Hinv = (v.cam.K * H).inverse();
    // Out to kPhotometricBeyondRimSigmas footprint sigmas beyond the rim: 2.1 px with 1 px of blur
    // (here 3 px in the plane, the coarsest footprint over a disc at 30 deg of yaw).
    const double beyond = 3.0 * T.translation().norm() / v.cam.fx();
    for (const auto& p : px) {
      const Eigen::Vector3d w = Hinv * Eigen::Vector3d(p.x(), p.y(), 1.0);
      const double x = w.x() / w.z(), y = w.y() / w.z();
      if (std::hypot(x, y) >= v.g.extent_radius() + beyond || std::max(std::abs(x), std::abs(y)) <= 0.5 * v.g.qr_side) return false;
    }
    return true;
  };
  {
    const imaging::Rendered r = v.render(6.0, 30, 20, opt);
    const Eigen::Isometry3d& T = r.truth[0].cam_T_landmark;
    const auto px = photometric_pixels(r.image, v.cam.K, v.g, T, 1.0, kMaxPixels);
    EXPECT_GT(px.size(), 300u);
    EXPECT_LT(px.size(), static_cast<std::size_t>(kMaxPixels));
    EXPECT_TRUE(inside_disc_outside_code(px, T));
    // Some of them beyond the rim: the surroundings' own pixels.
    EXPECT_GT(std::count_if(px.begin(), px.end(), [&](const Eigen::Vector2i& p) {
                return (p.cast<double>() - r.truth[0].ring_center_px).norm() > 1.02 * v.cam.fx() * v.g.extent_radius() / T.translation().norm();
              }), 30);
    // All of them: with a cap of 10 times more, the same set.
    EXPECT_EQ(photometric_pixels(r.image, v.cam.K, v.g, T, 1.0, 10 * kMaxPixels), px);
  }
  {
    const imaging::Rendered r = v.render(0.7, 30, 20, opt);
    const Eigen::Isometry3d& T = r.truth[0].cam_T_landmark;
    const auto px = photometric_pixels(r.image, v.cam.K, v.g, T, 1.0, kMaxPixels);
    EXPECT_GT(px.size(), static_cast<std::size_t>(0.9 * kMaxPixels));
    EXPECT_LE(px.size(), static_cast<std::size_t>(1.1 * kMaxPixels));
    EXPECT_TRUE(inside_disc_outside_code(px, T));
    EXPECT_EQ(photometric_pixels(r.image, v.cam.K, v.g, T, 1.0, kMaxPixels), px);
    // Next to the edges: each pixel's grey level differs from its 5x5 neighbourhood's extremes,
    // i.e. an edge passes within 2 px (the disc's flat parts are most of its 200 000 pixels).
    int near_edge = 0;
    for (const auto& p : px) {
      const cv::Rect box(std::max(0, p.x() - 2), std::max(0, p.y() - 2), 5, 5);
      double lo = 0, hi = 0;
      cv::minMaxLoc(r.image(box & cv::Rect(0, 0, r.image.cols, r.image.rows)), &lo, &hi);
      near_edge += hi - lo > 40;
    }
    EXPECT_GT(near_edge, 0.9 * static_cast<double>(px.size()));
  }
}

}  // namespace
}  // namespace qrl::detect::internal

// The camera model against OpenCV (projectPoints, undistortPoints) and against its own inverses.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <random>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::camera {
namespace {

// Realistic lenses: a webcam with mild barrel distortion, a wide lens with strong barrel and
// tangential terms, a pincushion tele lens.
std::vector<Camera> distorted_cameras() {
  Camera webcam = paper_camera();
  webcam.name = "webcam";
  webcam.dist = {-0.12, 0.08, 0.0008, -0.0005, -0.02};
  Camera wide;
  wide.name = "wide";
  wide.width = 1280;
  wide.height = 720;
  wide.K << 900.0, 0.0, 642.3, 0.0, 902.5, 355.8, 0.0, 0.0, 1.0;
  wide.dist = {-0.31, 0.11, 0.0015, -0.0012, -0.018};
  Camera tele = paper_camera();
  tele.name = "tele";
  tele.K << 1800.0, 0.0, 322.0, 0.0, 1795.0, 236.0, 0.0, 0.0, 1.0;
  tele.dist = {0.15, -0.3, 0.0, 0.0, 0.5};
  return {webcam, wide, tele};
}

cv::Mat cv_k(const Camera& c) {
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) k.at<double>(r, col) = c.K(r, col);
  }
  return k;
}
cv::Mat cv_d(const Camera& c) { return cv::Mat(1, 5, CV_64F, const_cast<double*>(c.dist.data())).clone(); }

// Points in front of the camera whose images cover the whole frame (and a little beyond).
std::vector<Eigen::Vector3d> points_in_view(const Camera& c, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.05, 1.05), depth(0.3, 12.0);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    // Ideal pixel -> normalised -> 3-D; distortion moves it somewhat, which is fine.
    const Eigen::Vector2d px(u(rng) * c.width, u(rng) * c.height);
    const Eigen::Vector2d xn = c.to_normalised(px);
    const double z = depth(rng);
    pts.emplace_back(xn.x() * z, xn.y() * z, z);
  }
  return pts;
}

TEST(CameraModel, PaperCameraIsTheOneOfThePaper) {
  const Camera c = paper_camera();
  EXPECT_EQ(c.name, "paper");
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_DOUBLE_EQ(c.fx(), 865.1114);
  EXPECT_DOUBLE_EQ(c.fy(), 857.872);
  EXPECT_DOUBLE_EQ(c.cx(), 319.5);  // the centre of a 640-wide image, pixel centres at integers
  EXPECT_DOUBLE_EQ(c.cy(), 239.5);
  EXPECT_FALSE(c.has_distortion());
  EXPECT_EQ(c.validate(), "");
  // The image spans [-0.5, 639.5]: 320 px either side of the principal point.
  EXPECT_NEAR(c.horizontal_fov(), 2.0 * std::atan(320.0 / 865.1114), 1e-12);
  EXPECT_NEAR(c.vertical_fov(), 2.0 * std::atan(240.0 / 857.872), 1e-12);
  EXPECT_NEAR(rad2deg(c.horizontal_fov()) / 2.0, 20.3, 0.05);  // FIELD.md's phi
}

TEST(CameraModel, ProjectMatchesOpenCvProjectPoints) {
  std::vector<Camera> cams = distorted_cameras();
  cams.push_back(paper_camera());
  for (const Camera& c : cams) {
    const auto pts = points_in_view(c, 500, 7);
    std::vector<cv::Point3d> obj;
    for (const auto& p : pts) obj.emplace_back(p.x(), p.y(), p.z());
    std::vector<cv::Point2d> img;
    cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv_k(c), cv_d(c), img);
    double worst = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector2d px = c.project(pts[i]);
      worst = std::max(worst, (px - Eigen::Vector2d(img[i].x, img[i].y)).norm());
    }
    EXPECT_LT(worst, 1e-6) << c.name;
    std::cout << "[ figure ] project vs cv::projectPoints, " << c.name << ": worst " << worst << " px\n";
  }
}

TEST(CameraModel, UndistortMatchesOpenCvUndistortPoints) {
  for (const Camera& c : distorted_cameras()) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<cv::Point2d> src;
    for (int i = 0; i < 500; ++i) src.emplace_back(u(rng) * (c.width - 1), u(rng) * (c.height - 1));
    std::vector<cv::Point2d> dst;
    // OpenCV's default is 5 fixed-point iterations; ask it to converge fully.
    cv::undistortPoints(src, dst, cv_k(c), cv_d(c), cv::noArray(), cv_k(c),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 1000, 1e-15));
    double worst = 0;
    for (std::size_t i = 0; i < src.size(); ++i) {
      const Undistorted ours = c.undistort_pixel({src[i].x, src[i].y});
      ASSERT_TRUE(ours.converged) << c.name << " at " << src[i];
      worst = std::max(worst, (ours.point - Eigen::Vector2d(dst[i].x, dst[i].y)).norm());
    }
    EXPECT_LT(worst, 1e-6) << c.name;
    std::cout << "[ figure ] undistort_pixel vs cv::undistortPoints, " << c.name << ": worst " << worst << " px\n";
  }
}

TEST(CameraModel, UndistortInvertsDistortAcrossTheImage) {
  for (const Camera& c : distorted_cameras()) {
    for (double fu : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      for (double fv : {0.0, 0.5, 1.0}) {
        const Eigen::Vector2d px(fu * c.width - 0.5, fv * c.height - 0.5);
        const Undistorted u = c.undistort(c.to_normalised(px));
        ASSERT_TRUE(u.converged) << c.name;
        EXPECT_LT(u.residual, 1e-12);
        EXPECT_LT((c.to_pixel(c.distort(u.point)) - px).norm(), 1e-9) << c.name;
        // unproject is the ray of that pixel.
        const Eigen::Vector3d ray = c.unproject(px);
        EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
        EXPECT_LT((c.project(ray * 3.0) - px).norm(), 1e-8);
      }
    }
  }
}

TEST(CameraModel, UndistortReportsNonConvergenceBeyondTheFold) {
  // Strong barrel distortion: r_d = r (1 - 0.4 r^2) peaks at r = 0.913 (r_d = 0.608); beyond that
  // no physical undistorted point exists (the cubic's only root for r_d = 0.7 is r = -1.86, on the
  // folded branch, which Newton's method may well find: it must not be reported as converged).
  Camera c = paper_camera();
  c.dist = {-0.4, 0.0, 0.0, 0.0, 0.0};
  EXPECT_TRUE(c.undistort({0.5, 0.0}).converged);
  const Undistorted u = c.undistort({0.7, 0.0});
  EXPECT_FALSE(u.converged);
  EXPECT_TRUE(u.residual > 1e-6 || u.point.norm() > 0.913) << u.point.transpose();
  // With k2 > 0 the polynomial peaks (0.583 at r = 0.93), dips and rises again: r_d = 0.9 is
  // reached at r = 2.17 only, far beyond the fold, and a root there is not the physical inverse.
  c.dist = {-0.5, 0.08, 0.0, 0.0, 0.0};
  const Undistorted w = c.undistort({0.9, 0.0});
  EXPECT_FALSE(w.converged);
  // A root on the folded branch is not reported as converged either: distort(1.2) = 0.5088 also has
  // the physical root r ~ 0.58; starting from there converges to the physical one.
  const Undistorted v = c.undistort(c.distort({1.2, 0.0}));
  EXPECT_TRUE(v.converged);
  EXPECT_LT(v.point.x(), 0.913);
}

TEST(CameraModel, JacobiansMatchFiniteDifferences) {
  for (const Camera& c : distorted_cameras()) {
    for (const Eigen::Vector3d& p : points_in_view(c, 20, 3)) {
      const Eigen::Matrix<double, 2, 3> j = c.project_jacobian(p);
      for (int k = 0; k < 3; ++k) {
        Eigen::Vector3d d = Eigen::Vector3d::Zero();
        d[k] = 1e-6 * p.z();
        const Eigen::Vector2d num = (c.project(p + d) - c.project(p - d)) / (2 * d[k]);
        EXPECT_LT((j.col(k) - num).norm(), 1e-5 * (1 + num.norm())) << c.name;
      }
      const Eigen::Vector2d n = p.head<2>() / p.z();
      const Eigen::Matrix2d jd = c.distort_jacobian(n);
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector2d d = Eigen::Vector2d::Zero();
        d[k] = 1e-7;
        const Eigen::Vector2d num = (c.distort(n + d) - c.distort(n - d)) / 2e-7;
        EXPECT_LT((jd.col(k) - num).norm(), 1e-7) << c.name;
      }
    }
  }
}

TEST(CameraModel, PointsBehindTheCameraDoNotProject) {
  const Camera c = paper_camera();
  EXPECT_FALSE(c.try_project({0.1, 0.0, -1.0}).has_value());
  EXPECT_FALSE(c.try_project({0.1, 0.0, 0.0}).has_value());
  EXPECT_TRUE(std::isnan(c.project({0.1, 0.0, -1.0}).x()));
  ASSERT_TRUE(c.try_project({0.0, 0.0, 2.0}).has_value());
  EXPECT_EQ(*c.try_project({0.0, 0.0, 2.0}), Eigen::Vector2d(319.5, 239.5));
}

TEST(CameraModel, IsInsideUsesPixelCentresAtIntegers) {
  const Camera c = paper_camera();
  EXPECT_TRUE(c.is_inside({-0.5, -0.5}));
  EXPECT_TRUE(c.is_inside({639.5, 479.5}));
  EXPECT_FALSE(c.is_inside({-0.51, 100}));
  EXPECT_FALSE(c.is_inside({639.51, 100}));
  EXPECT_FALSE(c.is_inside({100, 479.51}));
  EXPECT_TRUE(c.is_inside({10.0, 10.0}, 10.5));
  EXPECT_FALSE(c.is_inside({9.9, 10.0}, 10.5));
}

TEST(CameraModel, ScaledKeepsTheGeometryOfTheImage) {
  Camera c = distorted_cameras()[0];
  c.projection = Eigen::Matrix<double, 3, 4>::Zero();
  c.projection->leftCols<3>() = c.K;
  const Camera half = c.scaled(320, 240);
  EXPECT_EQ(half.width, 320);
  EXPECT_EQ(half.validate(), "");
  EXPECT_DOUBLE_EQ(half.cx(), 159.5);  // still the centre
  EXPECT_DOUBLE_EQ(half.fx(), c.fx() / 2);
  EXPECT_EQ(half.dist, c.dist);
  ASSERT_TRUE(half.projection.has_value());
  EXPECT_LT((half.projection->leftCols<3>() - half.K).norm(), 1e-12);
  for (const Eigen::Vector3d& p : points_in_view(c, 50, 5)) {
    const Eigen::Vector2d a = c.project(p), b = half.project(p);
    // Pixel (u, v) covers [u - 0.5, u + 0.5]: edges map to edges.
    EXPECT_LT((b - ((a.array() + 0.5) / 2.0 - 0.5).matrix()).norm(), 1e-9);
  }
  EXPECT_THROW(c.scaled(0, 10), Error);
}

TEST(CameraModel, ValidateNamesTheProblem) {
  const auto why = [](auto mutate) {
    Camera c = paper_camera();
    mutate(c);
    return c.validate();
  };
  EXPECT_NE(why([](Camera& c) { c.K(0, 0) = -865; }).find("focal length fx"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(1, 1) = 0; }).find("focal length fy"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(0, 2) = 700; }).find("principal point"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(1, 2) = -3; }).find("principal point"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(2, 2) = 2; }).find("K[2][2]"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(1, 0) = 0.1; }).find("upper triangular"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.K(0, 1) = std::nan(""); }).find("NaN"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.dist[2] = INFINITY; }).find("distortion coefficient 2"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.width = 0; }).find("not positive"), std::string::npos);
  EXPECT_NE(why([](Camera& c) { c.rectification(0, 0) = 2; }).find("rectification"), std::string::npos);
  EXPECT_NE(why([](Camera& c) {
              c.projection = Eigen::Matrix<double, 3, 4>::Zero();
              c.projection->leftCols<3>() = c.K;
              (*c.projection)(0, 0) = 900;
            }).find("[K | 0]"),
            std::string::npos);
}

}  // namespace
}  // namespace qrl::camera

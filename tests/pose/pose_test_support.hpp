// Shared fixtures of the pose tests: the paper's camera, synthetic views, noise, OpenCV adapters.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::pose::testing {

inline Eigen::Matrix3d paper_K() {
  Eigen::Matrix3d K;
  K << 865.1114, 0, 319.5, 0, 857.872, 239.5, 0, 0, 1;
  return K;
}

// The landmark at `distance` (m, camera centre to the landmark's origin) seen at the pixel offset from the
// principal point; head-on when the angles are 0 (x_o image up, y_o image left, z_o towards the camera),
// then turned by yaw about x_o, pitch about y_o, roll about z_o.
inline Eigen::Isometry3d view_pose(double distance, double yaw, double pitch = 0, double roll = 0,
                                   Eigen::Vector2d offset_px = Eigen::Vector2d::Zero(),
                                   const Eigen::Matrix3d& K = paper_K()) {
  Eigen::Matrix3d head_on;
  head_on << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = head_on * (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitX()) *
                          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                             .toRotationMatrix();
  const Eigen::Vector3d ray = K.inverse() * Eigen::Vector3d(K(0, 2) + offset_px.x(), K(1, 2) + offset_px.y(), 1);
  T.translation() = distance * ray.normalized();
  return T;
}

inline std::vector<Eigen::Vector2d> project_all(const Eigen::Matrix3d& K, const Eigen::Isometry3d& T,
                                                std::span<const Eigen::Vector3d> P) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : P) out.push_back(project(K, T, p));
  return out;
}

inline void add_noise(std::vector<Eigen::Vector2d>& px, double sigma, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, sigma);
  for (auto& p : px) p += Eigen::Vector2d(n(rng), n(rng));
}

// A random well-posed view: distance 0.3-6 m, yaw +-70 deg, pitch +-30 deg, any roll, all 4 corners inside
// the 640x480 image.
inline Eigen::Isometry3d random_view(std::mt19937& rng, double min_distance = 0.3, double max_distance = 6.0) {
  std::uniform_real_distribution<double> dist(min_distance, max_distance), yaw(-deg2rad(70), deg2rad(70)),
      pitch(-deg2rad(30), deg2rad(30)), roll(-kPi, kPi), ox(-250, 250), oy(-180, 180);
  const auto corners = square_corners();
  for (;;) {
    const Eigen::Isometry3d T =
        view_pose(dist(rng), yaw(rng), pitch(rng), roll(rng), Eigen::Vector2d(ox(rng), oy(rng)));
    bool inside = true;
    for (const auto& c : corners) {
      const Eigen::Vector2d p = project(paper_K(), T, c);
      inside = inside && p.x() > 1 && p.x() < 638 && p.y() > 1 && p.y() < 478;
    }
    if (inside) return T;
  }
}

// Random points on the landmark plane within the frame.
inline std::vector<Eigen::Vector3d> random_plane_points(std::mt19937& rng, int n, double half = 0.0715) {
  std::uniform_real_distribution<double> u(-half, half);
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i) out.emplace_back(u(rng), u(rng), 0.0);
  return out;
}

// delta = (t_a - t_b, Log(R_a R_b^T)): the perturbation taking b to a.
inline Vector6d pose_delta(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::AngleAxisd aa(a.linear() * b.linear().transpose());
  Vector6d d;
  d << a.translation() - b.translation(), aa.angle() * aa.axis();
  return d;
}

// ---------------------------------------------------------------- OpenCV adapters
inline cv::Mat cv_K(const Eigen::Matrix3d& K) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = K(r, c);
  return m;
}

inline Eigen::Isometry3d from_cv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = tvec.at<double>(r);
  }
  return T;
}

inline void to_cv(const Eigen::Isometry3d& T, cv::Mat& rvec, cv::Mat& tvec) {
  cv::Mat R(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = T.linear()(r, c);
  cv::Rodrigues(R, rvec);
  tvec = (cv::Mat_<double>(3, 1) << T.translation().x(), T.translation().y(), T.translation().z());
}

inline std::vector<cv::Point3d> cv_points(std::span<const Eigen::Vector3d> P) {
  std::vector<cv::Point3d> out;
  for (const auto& p : P) out.emplace_back(p.x(), p.y(), p.z());
  return out;
}
inline std::vector<cv::Point2d> cv_points(std::span<const Eigen::Vector2d> p) {
  std::vector<cv::Point2d> out;
  for (const auto& q : p) out.emplace_back(q.x(), q.y());
  return out;
}

// SOLVEPNP_IPPE_SQUARE wants the corners in the order (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2):
// our P2, P3, P4, P1. Both solutions, lower reprojection error first.
inline std::vector<Eigen::Isometry3d> opencv_ippe_square(const Eigen::Matrix3d& K,
                                                          std::span<const Eigen::Vector2d> px_p1234,
                                                          double side = kPaperFrameSide) {
  const double h = side / 2;
  const std::vector<cv::Point3d> obj{{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  const std::vector<cv::Point2d> img{{px_p1234[1].x(), px_p1234[1].y()},
                                     {px_p1234[2].x(), px_p1234[2].y()},
                                     {px_p1234[3].x(), px_p1234[3].y()},
                                     {px_p1234[0].x(), px_p1234[0].y()}};
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> errors;
  cv::solvePnPGeneric(obj, img, cv_K(K), cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE,
                      cv::noArray(), cv::noArray(), errors);
  std::vector<Eigen::Isometry3d> out;
  for (std::size_t i = 0; i < rvecs.size(); ++i) out.push_back(from_cv(rvecs[i], tvecs[i]));
  if (out.size() == 2 && errors.size() == 2 && errors[1] < errors[0]) std::swap(out[0], out[1]);
  return out;
}

}  // namespace qrl::pose::testing

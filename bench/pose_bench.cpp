// The pose stage against OpenCV on the same inputs, one thread: 64 noisy corner sets (sigma 0.3 px) of the
// 143 mm frame seen by the paper camera at 0.5-4 m and yaw 0-60 deg, cycled.
//
//   qrl_bench --benchmark_filter='Pose' --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// PoseClosedForm: the paper's closed form alone (section 2) as estimate() runs it (4 points: A's null vector
// by QR); PoseClosedFormSvd: the same with A's full SVD and the conditioning report. PoseEstimate: closed form + refinement with both
// branches, the ambiguity test and the covariance (what the detector calls). PoseIppe: our IPPE alone.
// PoseOpenCvIppeSquare / PoseOpenCvIterative: cv::solvePnP with SOLVEPNP_IPPE_SQUARE (the corners reordered
// as it needs) and SOLVEPNP_ITERATIVE (no initial guess).
#include <benchmark/benchmark.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace {

namespace pose = qrl::pose;

struct Inputs {
  Eigen::Matrix3d K;
  cv::Mat cvK;
  std::array<Eigen::Vector3d, 4> corners;
  std::vector<std::array<Eigen::Vector2d, 4>> px;
  std::vector<cv::Point3d> cv_obj, cv_obj_square;  // P1..P4, and IPPE_SQUARE's order
  std::vector<std::vector<cv::Point2d>> cv_px, cv_px_square;
};

const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs d;
    d.K << 865.1114, 0, 319.5, 0, 857.872, 239.5, 0, 0, 1;
    d.cvK = cv::Mat(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) d.cvK.at<double>(r, c) = d.K(r, c);
    d.corners = pose::square_corners();
    for (const auto& c : d.corners) d.cv_obj.emplace_back(c.x(), c.y(), c.z());
    d.cv_obj_square = {d.cv_obj[1], d.cv_obj[2], d.cv_obj[3], d.cv_obj[0]};
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> dist(0.5, 4.0), yaw(0, qrl::deg2rad(60)), jit(-0.1, 0.1);
    std::normal_distribution<double> noise(0, 0.3);
    Eigen::Matrix3d head_on;
    head_on << 0, -1, 0, -1, 0, 0, 0, 0, -1;
    while (d.px.size() < 64) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = head_on * (Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitX()) *
                              Eigen::AngleAxisd(jit(rng), Eigen::Vector3d::UnitY()))
                                 .toRotationMatrix();
      T.translation() = Eigen::Vector3d(jit(rng), jit(rng), 1).normalized() * dist(rng);
      std::array<Eigen::Vector2d, 4> p;
      for (int i = 0; i < 4; ++i) {
        p[static_cast<std::size_t>(i)] =
            pose::project(d.K, T, d.corners[static_cast<std::size_t>(i)]) + Eigen::Vector2d(noise(rng), noise(rng));
      }
      d.px.push_back(p);
      std::vector<cv::Point2d> q;
      for (const auto& x : p) q.emplace_back(x.x(), x.y());
      d.cv_px.push_back(q);
      d.cv_px_square.push_back({q[1], q[2], q[3], q[0]});
    }
    return d;
  }();
  return in;
}

// As estimate() runs it: A's null vector by QR (exact for 4 points), no conditioning report.
void PoseClosedForm(benchmark::State& state) {
  const Inputs& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& px = in.px[i++ % in.px.size()];
    auto r = pose::from_homography({.image_px = px, .landmark_points = in.corners, .K = in.K},
                                   {.report_conditioning = false});
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(PoseClosedForm);

// The paper as printed: the SVD of the stacked 12x9 A, with its singular values reported.
void PoseClosedFormSvd(benchmark::State& state) {
  const Inputs& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& px = in.px[i++ % in.px.size()];
    auto r = pose::from_homography({.image_px = px, .landmark_points = in.corners, .K = in.K});
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(PoseClosedFormSvd);

void PoseEstimate(benchmark::State& state) {
  const Inputs& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& px = in.px[i++ % in.px.size()];
    auto r = pose::estimate({.image_px = px, .landmark_points = in.corners, .K = in.K}, {.pixel_sigma = 0.3});
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(PoseEstimate);

void PoseIppe(benchmark::State& state) {
  const Inputs& in = inputs();
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& px = in.px[i++ % in.px.size()];
    auto r = pose::ippe({.image_px = px, .landmark_points = in.corners, .K = in.K});
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(PoseIppe);

void PoseOpenCvIppeSquare(benchmark::State& state) {
  const Inputs& in = inputs();
  cv::setNumThreads(1);
  std::size_t i = 0;
  cv::Mat rvec, tvec;
  for (auto _ : state) {
    cv::solvePnP(in.cv_obj_square, in.cv_px_square[i++ % in.px.size()], in.cvK, cv::noArray(), rvec, tvec, false,
                 cv::SOLVEPNP_IPPE_SQUARE);
    benchmark::DoNotOptimize(tvec.data);
  }
}
BENCHMARK(PoseOpenCvIppeSquare);

void PoseOpenCvIterative(benchmark::State& state) {
  const Inputs& in = inputs();
  cv::setNumThreads(1);
  std::size_t i = 0;
  cv::Mat rvec, tvec;
  for (auto _ : state) {
    cv::solvePnP(in.cv_obj, in.cv_px[i++ % in.px.size()], in.cvK, cv::noArray(), rvec, tvec, false,
                 cv::SOLVEPNP_ITERATIVE);
    benchmark::DoNotOptimize(tvec.data);
  }
}
BENCHMARK(PoseOpenCvIterative);

}  // namespace

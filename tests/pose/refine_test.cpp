// Refinement: the analytic Jacobian, convergence, agreement with OpenCV's LM, both planar branches, the
// ambiguity test, weights, and the covariance against Monte Carlo.
#include <gtest/gtest.h>

#include <random>

#include "pose_test_support.hpp"

namespace qrl::pose {
namespace {
using namespace qrl::pose::testing;

TEST(Refine, JacobianMatchesFiniteDifferences) {
  std::mt19937 rng(10);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Isometry3d T = random_view(rng);
    Eigen::Matrix3d K = paper_K();
    K(0, 1) = 0.7;  // a skewed K exercises the general formula
    const Eigen::Vector3d P = random_plane_points(rng, 1)[0];
    const Eigen::Matrix<double, 2, 6> J = projection_jacobian(K, T, P);
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      Vector6d d = Vector6d::Zero();
      d(k) = h;
      const Eigen::Vector2d fd = (project(K, perturbed(T, d), P) - project(K, perturbed(T, -d), P)) / (2 * h);
      EXPECT_LT((fd - J.col(k)).norm(), 1e-5 * (1 + J.col(k).norm())) << "column " << k;
    }
  }
}

TEST(Refine, PerturbationConvention) {
  const Eigen::Isometry3d T = view_pose(2.0, 0.4, 0.1, 0.2);
  Vector6d d;
  d << 0.01, -0.02, 0.03, 0.1, -0.05, 0.2;
  const Eigen::Isometry3d Tp = perturbed(T, d);
  EXPECT_LT((Tp.translation() - T.translation() - d.head<3>()).norm(), 1e-15);
  const Eigen::Matrix3d expected =
      Eigen::AngleAxisd(d.tail<3>().norm(), d.tail<3>().normalized()).toRotationMatrix() * T.linear();
  EXPECT_LT((Tp.linear() - expected).norm(), 1e-14);
  EXPECT_LT((pose_delta(Tp, T) - d).norm(), 1e-12);
}

TEST(Refine, NoiselessConvergesExactlyFromAPerturbedStart) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    const auto P = random_plane_points(rng, 8);
    const auto px = project_all(paper_K(), truth, P);
    Vector6d d;
    d << 0.02 * n(rng), 0.02 * n(rng), 0.05 * n(rng), 0.03 * n(rng), 0.03 * n(rng), 0.03 * n(rng);
    const PoseEstimate r = refine({.image_px = px, .landmark_points = P, .K = paper_K()}, perturbed(truth, d));
    ASSERT_TRUE(r.ok()) << r.failure;
    // The start may lie in the other branch's basin: the truth is then found from the mirror.
    EXPECT_LT(rotation_error(r.best.cam_T_landmark, truth), 1e-9) << "trial " << trial;
    EXPECT_LT(translation_error(r.best.cam_T_landmark, truth), 1e-9 * truth.translation().norm());
    EXPECT_LT(r.best.rms_error_px, 1e-7);
    EXPECT_NE(r.termination, Termination::Failed);
    EXPECT_NE(r.termination, Termination::MaxIterations);
  }
}

// Our LM and OpenCV's ITERATIVE (LM too) minimise the same cost: from the same start they reach the same
// minimum. OpenCV's IPPE_SQUARE branches, each refined by solvePnPRefineLM, are our two solutions.
TEST(Refine, MatchesOpenCvOnNoisyCorners) {
  std::mt19937 rng(12);
  const auto corners = square_corners();
  int alternatives = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Isometry3d truth = random_view(rng);
    auto px = project_all(paper_K(), truth, corners);
    add_noise(px, 0.5, rng);
    const PlaneObservations obs{.image_px = px, .landmark_points = corners, .K = paper_K()};
    const PoseEstimate ours = estimate(obs);
    ASSERT_TRUE(ours.ok()) << ours.failure;
    const auto obj = cv_points(std::span<const Eigen::Vector3d>(corners));
    const auto img = cv_points(std::span<const Eigen::Vector2d>(px));
    const auto cv_branches = opencv_ippe_square(paper_K(), px);
    std::vector<Eigen::Isometry3d> cv_refined;
    for (const auto& b : cv_branches) {
      cv::Mat rvec, tvec;
      to_cv(b, rvec, tvec);
      cv::solvePnPRefineLM(obj, img, cv_K(paper_K()), cv::noArray(), rvec, tvec,
                           cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-14));
      cv_refined.push_back(from_cv(rvec, tvec));
    }
    auto rms = [&](const Eigen::Isometry3d& T) { return rms_reprojection_error(obs, T); };
    const auto& cv_best = rms(cv_refined[0]) <= rms(cv_refined[1]) ? cv_refined[0] : cv_refined[1];
    const auto& cv_other = rms(cv_refined[0]) <= rms(cv_refined[1]) ? cv_refined[1] : cv_refined[0];
    // Same minimum: the difference is a negligible fraction of the estimate's own uncertainty.
    auto mahalanobis = [&](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
      const Vector6d d = pose_delta(a, b);
      return std::sqrt(d.dot(ours.covariance.ldlt().solve(d)));
    };
    EXPECT_LE(ours.best.rms_error_px, rms(cv_best) + 1e-9) << "trial " << trial;
    EXPECT_LT(mahalanobis(ours.best.cam_T_landmark, cv_best), 1e-3) << "trial " << trial;
    if (ours.alternative && rotation_error(cv_best, cv_other) > 1e-3) {
      ++alternatives;
      EXPECT_LT(mahalanobis(ours.alternative->cam_T_landmark, cv_other), 1e-2) << "trial " << trial;
      EXPECT_LE(ours.alternative->rms_error_px, rms(cv_other) + 1e-9);
    }
    // And OpenCV's ITERATIVE from our closed form's start reaches our best.
    const auto closed = from_homography(obs);
    cv::Mat rvec, tvec;
    to_cv(closed.cam_T_landmark, rvec, tvec);
    cv::solvePnP(obj, img, cv_K(paper_K()), cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
    const Eigen::Isometry3d iter = from_cv(rvec, tvec);
    EXPECT_LE(ours.best.rms_error_px, rms(iter) + 1e-6) << "trial " << trial;
  }
  EXPECT_GT(alternatives, 50);  // most random views have two minima with 4 corners
}

TEST(Refine, BothBranchesReported) {
  // Far and nearly frontal: the classic two-minimum case.
  std::mt19937 rng(13);
  const auto corners = square_corners();
  const Eigen::Isometry3d truth = view_pose(3.0, deg2rad(10), deg2rad(3));
  auto px = project_all(paper_K(), truth, corners);
  add_noise(px, 0.3, rng);
  const PoseEstimate r =
      estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.pixel_sigma = 0.3});
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r.alternative.has_value());
  EXPECT_LE(r.best.chi2, r.alternative->chi2);
  EXPECT_GT(rotation_error(r.best.cam_T_landmark, r.alternative->cam_T_landmark), deg2rad(5));
  EXPECT_NEAR(r.ambiguity_ratio, r.best.rms_error_px / r.alternative->rms_error_px, 1e-15);
  EXPECT_GT(r.ambiguity_ratio, 0);
  EXPECT_LE(r.ambiguity_ratio, 1);
  EXPECT_NEAR(r.alternative_probability, 1 / (1 + std::exp((r.alternative->chi2 - r.best.chi2) / 2)), 1e-12);
  EXPECT_EQ(r.ambiguous, r.alternative_probability > 0.01);
  EXPECT_GE(r.iterations, r.best.iterations + r.alternative->iterations);  // + the seeds that merged
  // chi2 is with the given sigma.
  EXPECT_NEAR(r.best.chi2, 4 * r.best.rms_error_px * r.best.rms_error_px / (0.3 * 0.3), 1e-9);
}

TEST(Refine, AlternativeOffFindsOneSolution) {
  const auto corners = square_corners();
  const Eigen::Isometry3d truth = view_pose(3.0, deg2rad(10));
  const auto px = project_all(paper_K(), truth, corners);
  const PoseEstimate r =
      estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.find_alternative = false});
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.alternative.has_value());
  EXPECT_FALSE(r.ambiguous);
  EXPECT_EQ(r.ambiguity_ratio, 0);
}

// Per-point sigmas: a corrupted point given a large sigma hardly moves the pose.
TEST(Refine, PerPointSigmasDownWeight) {
  const auto corners = square_corners();
  std::vector<Eigen::Vector3d> P(corners.begin(), corners.end());
  for (const auto& c : corners) P.push_back(0.5 * c);
  const Eigen::Isometry3d truth = view_pose(1.0, deg2rad(30), deg2rad(10));
  auto px = project_all(paper_K(), truth, P);
  px[5] += Eigen::Vector2d(6, -4);
  std::vector<double> sigmas(P.size(), 0.3);
  const PlaneObservations uniform{.image_px = px, .landmark_points = P, .K = paper_K()};
  PlaneObservations weighted = uniform;
  sigmas[5] = 300;
  weighted.sigma_px = sigmas;
  const auto ru = estimate(uniform), rw = estimate(weighted);
  ASSERT_TRUE(ru.ok() && rw.ok());
  EXPECT_GT(translation_error(ru.best.cam_T_landmark, truth), 1e-3);
  EXPECT_LT(translation_error(rw.best.cam_T_landmark, truth), 1e-3 * translation_error(ru.best.cam_T_landmark, truth));
  EXPECT_LT(rotation_error(rw.best.cam_T_landmark, truth), 1e-3 * rotation_error(ru.best.cam_T_landmark, truth));
  // The covariance follows the sigmas: the down-weighted point adds (almost) no information.
  const Matrix6d crb7 = [&] {
    std::vector<Eigen::Vector3d> rest(P);
    rest.erase(rest.begin() + 5);
    return cramer_rao_bound(truth, rest, paper_K(), 0.3);
  }();
  EXPECT_LT((rw.covariance.diagonal() - crb7.diagonal()).cwiseQuotient(crb7.diagonal()).cwiseAbs().maxCoeff(), 1e-2);
}

// The covariance predicts the scatter of the estimates (Monte Carlo, 2000 trials) in the documented
// perturbation convention, at a view with a single clear minimum.
TEST(Refine, CovarianceMatchesMonteCarlo) {
  std::mt19937 rng(14);
  const auto corners = square_corners();
  const Eigen::Isometry3d truth = view_pose(0.8, deg2rad(40), deg2rad(10), 0.3, {60, 40});
  const int trials = 2000;
  std::vector<Vector6d> deltas;
  Matrix6d predicted = Matrix6d::Zero();
  for (int i = 0; i < trials; ++i) {
    auto px = project_all(paper_K(), truth, corners);
    add_noise(px, 0.5, rng);
    const auto r = estimate({.image_px = px, .landmark_points = corners, .K = paper_K()});
    ASSERT_TRUE(r.ok());
    deltas.push_back(pose_delta(r.best.cam_T_landmark, truth));
    predicted += r.covariance / trials;
  }
  Vector6d mean = Vector6d::Zero();
  for (const auto& d : deltas) mean += d / trials;
  Matrix6d sample = Matrix6d::Zero();
  for (const auto& d : deltas) sample += (d - mean) * (d - mean).transpose() / (trials - 1);
  for (int k = 0; k < 6; ++k) {
    // Standard error of a variance from 2000 samples: ~3%; the linearisation adds a little.
    EXPECT_NEAR(sample(k, k) / predicted(k, k), 1.0, 0.12) << "component " << k;
    EXPECT_LT(std::abs(mean(k)), 4 * std::sqrt(predicted(k, k) / trials) + 0.1 * std::sqrt(predicted(k, k)));
  }
  // Correlations too (translation x with rotation y is the strong one).
  for (int a = 0; a < 6; ++a) {
    for (int b = a + 1; b < 6; ++b) {
      const double rs = sample(a, b) / std::sqrt(sample(a, a) * sample(b, b));
      const double rp = predicted(a, b) / std::sqrt(predicted(a, a) * predicted(b, b));
      EXPECT_NEAR(rs, rp, 0.08) << a << "," << b;
    }
  }
}

// The ambiguity test: raised for far frontal views where the branches cannot be told apart, silent at a
// clear oblique view.
TEST(Refine, AmbiguityFlagRaisedWhereExpected) {
  std::mt19937 rng(15);
  const auto corners = square_corners();
  auto run = [&](double distance, double yaw_deg, double sigma, int trials, int* ambiguous, int* wrong) {
    *ambiguous = 0;
    *wrong = 0;
    std::uniform_real_distribution<double> jitter(-deg2rad(3), deg2rad(3));
    for (int i = 0; i < trials; ++i) {
      const Eigen::Isometry3d truth = view_pose(distance, deg2rad(yaw_deg) + jitter(rng), jitter(rng));
      auto px = project_all(paper_K(), truth, corners);
      add_noise(px, sigma, rng);
      const auto r = estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.pixel_sigma = sigma});
      ASSERT_TRUE(r.ok());
      if (r.ambiguous) ++*ambiguous;
      const Eigen::Isometry3d mirror = mirror_about_line_of_sight(truth);
      if (rotation_error(r.best.cam_T_landmark, mirror) < rotation_error(r.best.cam_T_landmark, truth)) ++*wrong;
    }
  };
  int amb = 0, wrong = 0;
  run(4.0, 0, 0.5, 200, &amb, &wrong);
  EXPECT_GT(amb, 150);
  run(1.0, 45, 0.3, 200, &amb, &wrong);
  EXPECT_EQ(amb, 0);
  EXPECT_EQ(wrong, 0);
}

// The posterior probability of the alternative is calibrated: over random views with a prior symmetric in
// yaw, the rate of wrong branches matches the mean predicted probability, and stays below the threshold
// (1%) when the flag is not raised.
TEST(Refine, AlternativeProbabilityIsCalibrated) {
  std::mt19937 rng(16);
  const auto corners = square_corners();
  std::uniform_real_distribution<double> yaw(-deg2rad(70), deg2rad(70)), dist(0.5, 5), jit(-deg2rad(5), deg2rad(5));
  int confident = 0, confident_wrong = 0, mid = 0, mid_wrong = 0;
  double mid_p = 0;
  for (int i = 0; i < 4000; ++i) {
    const Eigen::Isometry3d truth = view_pose(dist(rng), yaw(rng), jit(rng), jit(rng));
    auto px = project_all(paper_K(), truth, corners);
    add_noise(px, 0.5, rng);
    const auto r = estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.pixel_sigma = 0.5});
    ASSERT_TRUE(r.ok());
    const bool wrong = rotation_error(r.best.cam_T_landmark, mirror_about_line_of_sight(truth)) <
                       rotation_error(r.best.cam_T_landmark, truth);
    if (!r.ambiguous) {
      ++confident;
      confident_wrong += wrong;
    } else if (r.alternative_probability >= 0.1) {
      ++mid;
      mid_wrong += wrong;
      mid_p += r.alternative_probability;
    }
  }
  ASSERT_GT(confident, 1000);
  ASSERT_GT(mid, 500);
  EXPECT_LE(confident_wrong, confident / 100);
  const double rate = static_cast<double>(mid_wrong) / mid, predicted = mid_p / mid;
  EXPECT_NEAR(rate, predicted, 0.05) << "wrong-branch rate " << rate << " vs mean P(alt) " << predicted;
}

TEST(Refine, OptionsValidateNameTheField) {
  EXPECT_EQ(RefineOptions{}.validate(), "");
  EXPECT_NE(RefineOptions{.max_iterations = -1}.validate().find("max_iterations"), std::string::npos);
  EXPECT_NE(RefineOptions{.pixel_sigma = 0}.validate().find("pixel_sigma"), std::string::npos);
  EXPECT_NE(RefineOptions{.initial_lambda = -1}.validate().find("initial_lambda"), std::string::npos);
  EXPECT_NE(RefineOptions{.max_alternative_probability = 2}.validate().find("max_alternative_probability"),
            std::string::npos);
  const auto corners = square_corners();
  const auto px = project_all(paper_K(), view_pose(1, 0.2), corners);
  EXPECT_THROW(estimate({.image_px = px, .landmark_points = corners, .K = paper_K()}, {.pixel_sigma = -1}), Error);
  EXPECT_THROW(refine({.image_px = px, .landmark_points = corners, .K = paper_K()}, view_pose(1, 0.2),
                      {.max_iterations = -3}),
               Error);
}

TEST(Refine, StartBehindTheCameraIsAValue) {
  const auto corners = square_corners();
  const Eigen::Isometry3d truth = view_pose(1, 0.2);
  const auto px = project_all(paper_K(), truth, corners);
  Eigen::Isometry3d behind = truth;
  behind.translation() *= -1;
  const PlaneObservations obs{.image_px = px, .landmark_points = corners, .K = paper_K()};
  const auto r = refine(obs, behind, {.find_alternative = false});
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.failure.find("behind the camera"), std::string::npos);
  // With the branch search on, IPPE's seeds still find the pose.
  const auto rescued = refine(obs, behind);
  ASSERT_TRUE(rescued.ok());
  EXPECT_LT(rotation_error(rescued.best.cam_T_landmark, truth), 1e-9);
}

TEST(Refine, MaxIterationsReported) {
  const auto corners = square_corners();
  const Eigen::Isometry3d truth = view_pose(1, 0.5);
  const auto px = project_all(paper_K(), truth, corners);
  Vector6d d;
  d << 0.05, 0.05, 0.1, 0.1, 0.1, 0.1;
  const auto r = refine({.image_px = px, .landmark_points = corners, .K = paper_K()}, perturbed(truth, d),
                        {.max_iterations = 1, .find_alternative = false});
  EXPECT_EQ(r.termination, Termination::MaxIterations);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_STREQ(to_string(Termination::MaxIterations), "maximum iterations");
}

}  // namespace
}  // namespace qrl::pose

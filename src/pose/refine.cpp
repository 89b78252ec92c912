// Refinement after the paper: Levenberg-Marquardt on the pixel reprojection error, the second planar
// branch, the ambiguity test, the covariance, and the Cramer-Rao bound.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "pose_internal.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::pose {
namespace {

double sigma_of(const PlaneObservations& obs, std::size_t i, double fallback) {
  return obs.sigma_px.empty() ? fallback : obs.sigma_px[i];
}

// chi2 = sum ||(project - p) / sigma||^2 at (R, t); +inf if a point is not in front of the camera.
// With JtJ/Jte given, also the normal equations of the whitened problem.
double evaluate(const PlaneObservations& obs, double fallback_sigma, const Eigen::Matrix3d& R,
                const Eigen::Vector3d& t, Matrix6d* JtJ, Vector6d* Jte) {
  double chi2 = 0;
  if (JtJ) {
    JtJ->setZero();
    Jte->setZero();
  }
  Eigen::Vector2d u;
  Eigen::Matrix<double, 2, 6> J;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (!detail::projection_jacobian(obs.K, R, t, obs.landmark_points[i], &u, JtJ ? &J : nullptr)) {
      return std::numeric_limits<double>::infinity();
    }
    const double w = 1.0 / sigma_of(obs, i, fallback_sigma);
    const Eigen::Vector2d e = (u - obs.image_px[i]) * w;
    chi2 += e.squaredNorm();
    if (JtJ) {
      J *= w;
      JtJ->noalias() += J.transpose() * J;
      Jte->noalias() += J.transpose() * e;
    }
  }
  return chi2;
}

Solution finish(const PlaneObservations& obs, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double chi2,
                int iterations, Termination termination) {
  Solution s;
  s.cam_T_landmark.linear() = R;
  s.cam_T_landmark.translation() = t;
  s.chi2 = chi2;
  s.rms_error_px = rms_reprojection_error(obs, s.cam_T_landmark);
  s.iterations = iterations;
  s.termination = termination;
  return s;
}

// Levenberg-Marquardt with Marquardt's diagonal scaling on delta = (dt, dtheta); with fix_rotation only
// dt is estimated.
Solution levenberg_marquardt(const PlaneObservations& obs, const Eigen::Isometry3d& initial, const RefineOptions& o,
                             bool fix_rotation = false) {
  Eigen::Matrix3d R = initial.linear();
  Eigen::Vector3d t = initial.translation();
  Matrix6d JtJ;
  Vector6d Jte;
  double chi2 = evaluate(obs, o.pixel_sigma, R, t, &JtJ, &Jte);
  if (!std::isfinite(chi2)) return finish(obs, R, t, chi2, 0, Termination::Failed);
  auto constrain = [&] {
    if (!fix_rotation) return;
    JtJ.bottomLeftCorner<3, 3>().setZero();
    JtJ.topRightCorner<3, 3>().setZero();
    JtJ.bottomRightCorner<3, 3>().setIdentity();
    Jte.tail<3>().setZero();
  };
  constrain();
  double lambda = o.initial_lambda;
  int it = 0;
  while (true) {
    if (Jte.cwiseAbs().maxCoeff() <= o.gradient_tolerance) return finish(obs, R, t, chi2, it, Termination::Gradient);
    if (it >= o.max_iterations) return finish(obs, R, t, chi2, it, Termination::MaxIterations);
    ++it;
    bool accepted = false;
    while (!accepted) {
      Matrix6d A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12 * JtJ.diagonal().maxCoeff());
      const Vector6d delta = A.ldlt().solve(-Jte);
      const double step = std::max(delta.head<3>().norm() / (t.norm() + 1e-10), delta.tail<3>().norm());
      if (!delta.allFinite()) return finish(obs, R, t, chi2, it, Termination::Failed);
      if (step <= o.step_tolerance) return finish(obs, R, t, chi2, it, Termination::Step);
      const Eigen::Matrix3d R_new = detail::so3_exp(delta.tail<3>()) * R;
      const Eigen::Vector3d t_new = t + delta.head<3>();
      // The normal equations at the trial point too: most steps are accepted, so this saves a pass.
      Matrix6d JtJ_new;
      Vector6d Jte_new;
      const double chi2_new = evaluate(obs, o.pixel_sigma, R_new, t_new, &JtJ_new, &Jte_new);
      if (chi2_new < chi2) {
        const double decrease = (chi2 - chi2_new) / std::max(chi2, std::numeric_limits<double>::min());
        R = R_new;
        t = t_new;
        chi2 = chi2_new;
        JtJ = JtJ_new;
        Jte = Jte_new;
        constrain();
        lambda = std::max(lambda / 10.0, 1e-12);
        accepted = true;
        if (decrease <= o.cost_tolerance) return finish(obs, R, t, chi2, it, Termination::Cost);
      } else {
        lambda *= 10.0;
        if (lambda > 1e12) return finish(obs, R, t, chi2, it, Termination::Failed);
      }
    }
  }
}

bool same_minimum(const Solution& a, const Solution& b, const RefineOptions& o) {
  return rotation_error(a.cam_T_landmark, b.cam_T_landmark) <= o.same_solution_angle &&
         translation_error(a.cam_T_landmark, b.cam_T_landmark) <=
             o.same_solution_angle * a.cam_T_landmark.translation().norm();
}

// (J^T W J)^-1, J the whitened stacked projection Jacobian at the pose. Empty optional if singular.
std::optional<Matrix6d> inverse_information(const Eigen::Isometry3d& cam_T_landmark,
                                            std::span<const Eigen::Vector3d> P, const Eigen::Matrix3d& K,
                                            std::span<const double> sigmas, double fallback_sigma) {
  Matrix6d info = Matrix6d::Zero();
  Eigen::Matrix<double, 2, 6> J;
  for (std::size_t i = 0; i < P.size(); ++i) {
    detail::projection_jacobian(K, cam_T_landmark.linear(), cam_T_landmark.translation(), P[i], nullptr, &J);
    const double s = sigmas.empty() ? fallback_sigma : sigmas[i];
    info.noalias() += J.transpose() * J / (s * s);
  }
  // Jacobi-scaled so that the rank test does not depend on the units (metres vs radians).
  const Vector6d d = info.diagonal();
  if (!(d.minCoeff() > 0) || !d.allFinite()) return std::nullopt;
  const Vector6d s = d.cwiseSqrt().cwiseInverse();
  const Matrix6d scaled = s.asDiagonal() * info * s.asDiagonal();
  const Eigen::LLT<Matrix6d> llt(scaled);
  if (llt.info() != Eigen::Success || !(llt.rcond() > 1e-13)) return std::nullopt;
  const Matrix6d cov = s.asDiagonal() * llt.solve(Matrix6d::Identity()) * s.asDiagonal();
  return Matrix6d((cov + cov.transpose()) / 2);
}

}  // namespace

const char* to_string(Termination termination) {
  switch (termination) {
    case Termination::NotRun: return "not run";
    case Termination::Gradient: return "converged (gradient)";
    case Termination::Step: return "converged (step)";
    case Termination::Cost: return "converged (cost)";
    case Termination::MaxIterations: return "maximum iterations";
    case Termination::Failed: return "failed";
  }
  return "unknown";
}

std::string RefineOptions::validate() const {
  if (max_iterations < 0) return "max_iterations must be >= 0";
  if (!(gradient_tolerance >= 0)) return "gradient_tolerance must be >= 0";
  if (!(step_tolerance >= 0)) return "step_tolerance must be >= 0";
  if (!(cost_tolerance >= 0)) return "cost_tolerance must be >= 0";
  if (!(initial_lambda > 0) || !std::isfinite(initial_lambda)) return "initial_lambda must be > 0 and finite";
  if (!(pixel_sigma > 0) || !std::isfinite(pixel_sigma)) return "pixel_sigma must be > 0 px and finite";
  if (!(same_solution_angle >= 0)) return "same_solution_angle must be >= 0 rad";
  if (!(max_alternative_probability >= 0 && max_alternative_probability <= 1)) {
    return "max_alternative_probability must be in [0, 1]";
  }
  return {};
}

namespace detail {

PoseEstimate refine_with_homography(const PlaneObservations& obs, const Eigen::Isometry3d& initial,
                                    const RefineOptions& options, const Eigen::Matrix3d* H) {
  obs.check();
  if (const std::string e = options.validate(); !e.empty()) throw Error("pose refine: invalid options: " + e);
  PoseEstimate out;
  std::vector<Solution> found;  // distinct end points of LM, one per basin reached
  auto add = [&](const Solution& s) {
    out.iterations += s.iterations;
    if (!std::isfinite(s.chi2)) return;
    for (Solution& f : found) {
      if (same_minimum(f, s, options)) {
        if (s.chi2 < f.chi2) f = s;
        return;
      }
    }
    found.push_back(s);
  };
  if (!options.find_alternative) {
    add(levenberg_marquardt(obs, initial, options));
  } else {
    // Seeds for both branches: IPPE's two closed-form solutions (accurate, so LM needs few iterations),
    // then `initial` unless it is close to one of them (it would reach the same minimum), then, if only
    // one minimum was reached, the mirror of the best about the line of sight.
    const Eigen::Matrix3d Kinv = obs.K.inverse();
    std::vector<Eigen::Vector2d> m(obs.size());
    for (std::size_t i = 0; i < obs.size(); ++i) {
      m[i] = (Kinv * Eigen::Vector3d(obs.image_px[i].x(), obs.image_px[i].y(), 1.0)).head<2>();
    }
    Eigen::Matrix3d Hd;
    const bool have_h = H != nullptr || dlt_homography(m, obs.landmark_points, true, &Hd, nullptr);
    std::vector<Eigen::Isometry3d> seeds;
    if (have_h) {
      const IppeResult ippe = ippe_from_homography(obs, m, H ? *H : Hd);
      if (ippe.ok()) {
        for (const Solution& s : ippe.solutions) seeds.push_back(s.cam_T_landmark);
      }
    }
    auto near = [&](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
      return rotation_error(a, b) < deg2rad(2.0) && translation_error(a, b) < 0.02 * b.translation().norm();
    };
    if (std::none_of(seeds.begin(), seeds.end(), [&](const auto& s) { return near(initial, s); })) {
      seeds.push_back(initial);
    }
    for (const auto& seed : seeds) add(levenberg_marquardt(obs, seed, options));
    if (found.size() == 1) {
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (const auto& P : obs.landmark_points) centroid += P;
      centroid /= static_cast<double>(obs.size());
      add(levenberg_marquardt(obs, mirror_about_line_of_sight(found[0].cam_T_landmark, centroid), options));
    }
  }
  if (found.empty()) {
    out.failure = "the initial pose puts landmark points behind the camera";
    return out;
  }
  std::sort(found.begin(), found.end(), [](const Solution& a, const Solution& b) { return a.chi2 < b.chi2; });
  out.best = found[0];
  out.termination = out.best.termination;
  // The alternative must be a local minimum: an LM run stopped by its iteration limit is not one.
  for (std::size_t i = 1; i < found.size(); ++i) {
    const Termination t = found[i].termination;
    if (t == Termination::Gradient || t == Termination::Step || t == Termination::Cost) {
      out.alternative = found[i];
      break;
    }
  }
  // The other branch to compare with: the alternative minimum or, when the two basins have merged into
  // one, the mirror of the best with its translation re-fitted (how plausible the mirrored tilt still is).
  std::optional<Solution> other = out.alternative;
  if (!other && options.find_alternative) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& P : obs.landmark_points) centroid += P;
    centroid /= static_cast<double>(obs.size());
    const Solution mirrored = levenberg_marquardt(
        obs, mirror_about_line_of_sight(out.best.cam_T_landmark, centroid), options, /*fix_rotation=*/true);
    out.iterations += mirrored.iterations;
    if (std::isfinite(mirrored.chi2) && rotation_error(mirrored.cam_T_landmark, out.best.cam_T_landmark) >
                                            options.same_solution_angle) {
      other = mirrored;
    }
  }
  if (other) {
    out.ambiguity_ratio = other->rms_error_px > 0 ? out.best.rms_error_px / other->rms_error_px : 1.0;
    // Posterior of the other branch with equal priors: likelihoods exp(-chi2 / 2).
    out.alternative_probability = 1.0 / (1.0 + std::exp(0.5 * (other->chi2 - out.best.chi2)));
    out.ambiguous = out.alternative_probability > options.max_alternative_probability;
  }
  if (auto cov = inverse_information(out.best.cam_T_landmark, obs.landmark_points, obs.K, obs.sigma_px,
                                     options.pixel_sigma)) {
    out.covariance = *cov;
  } else {
    out.covariance = Matrix6d::Identity() * std::numeric_limits<double>::infinity();
    out.failure = "the points do not determine the pose (singular information matrix)";
  }
  return out;
}

}  // namespace detail

PoseEstimate refine(const PlaneObservations& obs, const Eigen::Isometry3d& initial_cam_T_landmark,
                    const RefineOptions& options) {
  return detail::refine_with_homography(obs, initial_cam_T_landmark, options, nullptr);
}

PoseEstimate estimate(const PlaneObservations& obs, const RefineOptions& options,
                      const HomographyOptions& closed_form) {
  if (const std::string e = options.validate(); !e.empty()) throw Error("pose estimate: invalid options: " + e);
  HomographyOptions quick = closed_form;
  quick.report_conditioning = false;  // not returned here: skip A's full SVD
  const HomographyPose initial = from_homography(obs, quick);
  if (initial.ok()) return detail::refine_with_homography(obs, initial.cam_T_landmark, options, &initial.H);
  if (initial.alpha > 0) {
    // The homography exists but its pose put points behind the camera: start from IPPE instead.
    const IppeResult seeds = ippe(obs);
    if (seeds.ok()) return detail::refine_with_homography(obs, seeds.solutions[0].cam_T_landmark, options, nullptr);
  }
  PoseEstimate out;
  out.failure = "closed form: " + initial.failure;
  return out;
}

Matrix6d cramer_rao_bound(const Eigen::Isometry3d& cam_T_landmark, std::span<const Eigen::Vector3d> landmark_points,
                          const Eigen::Matrix3d& K, std::span<const double> sigma_px) {
  if (landmark_points.size() < 3) throw Error("cramer_rao_bound: at least 3 points are needed");
  if (sigma_px.size() != landmark_points.size()) {
    throw Error("cramer_rao_bound: " + std::to_string(sigma_px.size()) + " sigmas for " +
                std::to_string(landmark_points.size()) + " points");
  }
  for (std::size_t i = 0; i < sigma_px.size(); ++i) {
    if (!(sigma_px[i] > 0) || !std::isfinite(sigma_px[i])) {
      throw Error("cramer_rao_bound: sigma_px[" + std::to_string(i) + "] must be > 0 and finite");
    }
    if (!((cam_T_landmark * landmark_points[i]).z() > 0)) {
      throw Error("cramer_rao_bound: landmark point " + std::to_string(i) + " is behind the camera");
    }
  }
  auto cov = inverse_information(cam_T_landmark, landmark_points, K, sigma_px, 1.0);
  if (!cov) throw Error("cramer_rao_bound: the points do not determine the pose (singular information matrix)");
  return *cov;
}

Matrix6d cramer_rao_bound(const Eigen::Isometry3d& cam_T_landmark, std::span<const Eigen::Vector3d> landmark_points,
                          const Eigen::Matrix3d& K, double sigma_px) {
  std::vector<double> sigmas(landmark_points.size(), sigma_px);
  return cramer_rao_bound(cam_T_landmark, landmark_points, K, sigmas);
}

}  // namespace qrl::pose

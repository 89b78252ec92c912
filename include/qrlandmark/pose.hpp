// qrlandmark pose stage: the landmark's 6-DoF pose from image points of its plane. First the paper's
// closed form (section 2: decomposition of the world-plane homography), then, as separate steps,
// Levenberg-Marquardt refinement, both planar-ambiguity branches, an ambiguity test, the covariance and
// the Cramer-Rao lower bound. docs/pose.md has the equations and the measured figures.
//
// Conventions:
// - Image points are UNDISTORTED pixels of the pinhole K (OpenCV convention: pixel centres at integer
//   coordinates). This stage knows nothing of lens distortion: undistort first (camera stage). Passing
//   normalised coordinates with K = Identity works too; every "px" figure is then in normalised units.
// - Landmark points are in the landmark frame {o}, on its plane z = 0, in metres; any N >= 4 points
//   (the frame's 4 corners, or more), not all on one line.
// - cam_T_landmark: p_cam = cam_T_landmark * p_landmark, camera optical frame (z forward, x right,
//   y down).
// - Perturbation of a pose (LM steps, covariance, Cramer-Rao bound): delta = (dt, dtheta), with
//   t = t_est + dt and R = Exp(dtheta) * R_est, both expressed in the camera frame. The 6x6 covariance
//   is in REP-103 order (x, y, z, rot x, rot y, rot z): metres^2, radians^2.
// - Reprojection RMS (rms_error_px) = sqrt(mean_i ||p_i - project(P_i)||^2): per point, unweighted.
//
// Failures that depend on the data (degenerate points, a pose behind the camera) are values:
// `failure` says why and `ok()` is false. Misuse (size mismatch, fewer than 4 points, z != 0, invalid
// options) throws qrl::Error naming the problem.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <span>
#include <string>

namespace qrl::pose {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// The paper's frame: outer side l = 14.3 cm (paper 1.2).
inline constexpr double kPaperFrameSide = 0.143;

// The frame's outer corners P1..P4 (paper 1.2) of a square of side `side` (m), z = 0:
// P1 (-s/2, -s/2), P2 (-s/2, s/2), P3 (s/2, s/2), P4 (s/2, -s/2); the same as marker::Geometry::corners().
std::array<Eigen::Vector3d, 4> square_corners(double side = kPaperFrameSide);

// The input of every estimator: a non-owning view (the caller keeps the arrays alive).
struct PlaneObservations {
  std::span<const Eigen::Vector2d> image_px;         // p_i: undistorted pixels
  std::span<const Eigen::Vector3d> landmark_points;  // P_i in {o}, z = 0, metres
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();   // pinhole intrinsics (upper triangular, K22 = 1)
  std::span<const double> sigma_px = {};  // per-point noise std dev (px); empty: RefineOptions::pixel_sigma

  std::size_t size() const { return image_px.size(); }
  // Throws qrl::Error naming the problem: size mismatch, fewer than 4 points, |z| > 1e-9 m, non-finite
  // values, an invalid K, sigma_px of the wrong size or not > 0.
  void check() const;
};

// ------------------------------------------------------------------ helpers
// The pixel of landmark point P (K * (R P + t), dehomogenised).
Eigen::Vector2d project(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_T_landmark,
                        const Eigen::Vector3d& p_landmark);
// d project / d delta (2x6) in the perturbation convention above.
Eigen::Matrix<double, 2, 6> projection_jacobian(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_T_landmark,
                                                const Eigen::Vector3d& p_landmark);
// sqrt(mean_i ||p_i - project(P_i)||^2).
double rms_reprojection_error(const PlaneObservations& obs, const Eigen::Isometry3d& cam_T_landmark);
// cam_T_landmark with the perturbation applied: (t + dt, Exp(dtheta) R).
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& cam_T_landmark, const Vector6d& delta);
// Angle (rad) of R_a R_b^T, and ||t_a - t_b|| (m).
double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);
double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

// The planar-ambiguity mirror of a pose (the relation between IPPE's two solutions): the plane normal
// reflected about the line of sight d through the plane point `pivot` (in {o}), the in-plane axes
// reflected across the plane normal to d: R' = (I - 2 d d^T) R diag(1, 1, -1); the pivot keeps its
// position in the camera frame. Not a local minimum by itself: refine it.
Eigen::Isometry3d mirror_about_line_of_sight(const Eigen::Isometry3d& cam_T_landmark,
                                            const Eigen::Vector3d& pivot = Eigen::Vector3d::Zero());

// ------------------------------------------------------------------ (a) the paper's closed form
enum class Normalisation {
  None,     // the paper as printed: A built from m_i = K^-1 p_i and P^_i = (X_i, Y_i, 1) as they are
  Hartley,  // both point sets moved to their centroid and scaled to mean distance sqrt(2) before the
            // SVD, the homography mapped back after it; the rest of the paper's steps unchanged
};

struct HomographyOptions {
  Normalisation normalisation = Normalisation::None;
  // Fill singular_values, condition and null_residual (needs A's full SVD). When false, 4 points take
  // the same null vector from a QR of A's independent rows (exact: A has rank 8), which is ~10x faster;
  // estimate() does so since it does not return them.
  bool report_conditioning = true;
  std::string validate() const;  // empty when valid
};

struct HomographyPose {
  std::string failure;  // empty on success, else why (e.g. "points are collinear")
  bool ok() const { return failure.empty(); }

  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();  // R re-orthogonalised, t = c / alpha
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  // H = H' / alpha = [r1 r2 t] before re-orthogonalisation (12)
  double alpha = 0;                            // (||a|| + ||b||) / 2 of the unit-norm H' (11), sign by (13)
  // Only with report_conditioning (else 0):
  Eigen::Matrix<double, 9, 1> singular_values = Eigen::Matrix<double, 9, 1>::Zero();  // of A, descending
  double condition = 0;      // s1 / s8 of A: how well conditioned the null-space problem is
  double null_residual = 0;  // s9 / s8 of A: 0 for exact points, towards 1 when h' is ill-determined
  double orthogonality = 0;  // ||[r1 r2]^T [r1 r2] - I||_F before re-orthogonalisation (0 when exact)
  double rms_error_px = 0;   // reprojection RMS of cam_T_landmark
};

// Paper section 2, equations (1)-(13): m_i = K^-1 p_i; per point the 3 rows A_i of m_i x (H' P^_i) = 0;
// h' = the right singular vector of the stacked A (3N x 9) for its smallest singular value;
// H' = [a b c], alpha = (||a|| + ||b||) / 2, sign so that h'33 > 0; H = H' / alpha;
// R = [r1 r2 r1 x r2] projected onto SO(3) by SVD (U V^T, det +1); t = c / alpha.
HomographyPose from_homography(const PlaneObservations& obs, const HomographyOptions& options = {});

// ------------------------------------------------------------------ (b) refinement, both branches
enum class Termination {
  NotRun,         // no iteration was made
  Gradient,       // max |J^T W r| fell below gradient_tolerance
  Step,           // the step fell below step_tolerance
  Cost,           // the relative decrease of the cost fell below cost_tolerance
  MaxIterations,  // max_iterations reached
  Failed,         // no step could decrease the cost (lambda exhausted) or the pose went behind the camera
};
const char* to_string(Termination termination);

struct Solution {
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();
  double rms_error_px = 0;  // unweighted reprojection RMS (see the conventions)
  double chi2 = 0;          // sum_i ||p_i - project(P_i)||^2 / sigma_i^2
  int iterations = 0;       // LM iterations spent on this solution
  Termination termination = Termination::NotRun;
};

struct RefineOptions {
  int max_iterations = 50;           // per solution
  double gradient_tolerance = 1e-10;  // on max |J^T W r| (the whitened gradient, dimensionless)
  double step_tolerance = 1e-10;      // on max(||dt|| / ||t||, ||dtheta||): relative / rad
  double cost_tolerance = 1e-14;      // on the relative decrease of chi2 in one accepted step
  double initial_lambda = 1e-4;       // LM damping: (J^T W J + lambda diag(J^T W J)) delta = -J^T W r
  double pixel_sigma = 0.5;           // px: noise std dev of every point when obs.sigma_px is empty
  bool find_alternative = true;       // also find the other planar-ambiguity branch
  // Two refined poses closer than this in rotation (rad) and in translation (relative to the distance)
  // are the same minimum: the mirror converged back, there is no second branch.
  double same_solution_angle = 1e-4;
  // `ambiguous` is raised when the posterior probability of the other branch (equal priors, Gaussian
  // noise of the given sigma: P = 1 / (1 + exp((chi2_other - chi2_best) / 2))) exceeds this.
  double max_alternative_probability = 0.01;
  std::string validate() const;  // empty when valid, else names the bad field
};

struct PoseEstimate {
  std::string failure;  // empty on success
  bool ok() const { return failure.empty(); }

  Solution best;                        // the lower chi2 of the two branches
  std::optional<Solution> alternative;  // the other branch's local minimum, when it has one
  // The comparison with the other branch: its local minimum or, when the two basins have merged into one
  // (far, nearly frontal views), the mirror of the best (mirror_about_line_of_sight, rotation fixed,
  // translation re-fitted). 0 / false only when the branch search is off.
  double ambiguity_ratio = 0;           // best.rms_error_px / the other branch's rms_error_px, in [0, 1]
  double alternative_probability = 0;   // 1 / (1 + exp((chi2_other - chi2_best) / 2))
  bool ambiguous = false;               // alternative_probability > max_alternative_probability
  Matrix6d covariance = Matrix6d::Zero();  // of best: (J^T W J)^-1, W = diag(1 / sigma_i^2), at the optimum
  int iterations = 0;                   // total LM iterations (both branches)
  Termination termination = Termination::NotRun;  // of best
};

// Levenberg-Marquardt on the reprojection error in pixels (weights 1 / sigma_i^2) from `initial`, on
// the 6-parameter perturbation above with an analytic Jacobian. With find_alternative, also from IPPE's
// two closed-form branches (and, if they all reach one minimum, from the mirror of the best): the
// distinct minima found are ranked by chi2; the best two are `best` and `alternative`.
PoseEstimate refine(const PlaneObservations& obs, const Eigen::Isometry3d& initial_cam_T_landmark,
                    const RefineOptions& options = {});

// The whole chain: from_homography (with `closed_form` options), then refine.
PoseEstimate estimate(const PlaneObservations& obs, const RefineOptions& options = {},
                      const HomographyOptions& closed_form = {});

// IPPE (Collins and Bartoli, IJCV 2014): both planar-ambiguity solutions in closed form from the
// homography's Jacobian at the points' centroid, each with its translation by linear least squares.
// Sorted by reprojection RMS (solutions[0] the lower); iterations = 0; chi2 uses obs.sigma_px, or 1 px
// when it is empty.
struct IppeResult {
  std::string failure;
  bool ok() const { return failure.empty(); }
  std::array<Solution, 2> solutions;
};
IppeResult ippe(const PlaneObservations& obs);

// ------------------------------------------------------------------ (d) Cramer-Rao lower bound
// (J^T W J)^-1 with J the stacked projection Jacobian (2N x 6) at the true pose, W = diag(1 / sigma^2):
// the smallest covariance an unbiased estimator can reach with i.i.d. Gaussian pixel noise.
// Throws qrl::Error if the points do not determine the pose (J rank-deficient).
Matrix6d cramer_rao_bound(const Eigen::Isometry3d& cam_T_landmark, std::span<const Eigen::Vector3d> landmark_points,
                          const Eigen::Matrix3d& K, double sigma_px);
Matrix6d cramer_rao_bound(const Eigen::Isometry3d& cam_T_landmark, std::span<const Eigen::Vector3d> landmark_points,
                          const Eigen::Matrix3d& K, std::span<const double> sigma_px);

}  // namespace qrl::pose

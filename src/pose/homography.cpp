// Paper section 2: the landmark's pose by decomposition of the world-plane homography, equations (1)-(13).
#include <cmath>
#include <limits>
#include <vector>

#include "pose_internal.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::pose {
namespace detail {
namespace {

// Hartley's similarity: centroid to the origin, mean distance to sqrt(2). False if all points coincide.
bool hartley_transform(std::span<const Eigen::Vector2d> pts, Eigen::Matrix3d* T) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& p : pts) c += p;
  c /= static_cast<double>(pts.size());
  double mean = 0;
  for (const auto& p : pts) mean += (p - c).norm();
  mean /= static_cast<double>(pts.size());
  if (!(mean > 0)) return false;
  const double s = std::sqrt(2.0) / mean;
  *T << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
  return true;
}

}  // namespace

bool dlt_homography(std::span<const Eigen::Vector2d> m, std::span<const Eigen::Vector3d> P, bool normalised,
                    Eigen::Matrix3d* H, Eigen::Matrix<double, 9, 1>* singular_values) {
  const std::size_t n = m.size();
  Eigen::Matrix3d Tm = Eigen::Matrix3d::Identity(), TP = Eigen::Matrix3d::Identity();
  if (normalised) {
    std::vector<Eigen::Vector2d> plane(n);
    for (std::size_t i = 0; i < n; ++i) plane[i] = P[i].head<2>();
    if (!hartley_transform(m, &Tm) || !hartley_transform(plane, &TP)) return false;
  }
  // (9): A_i = [[0, -P^T, y P^T], [P^T, 0, -x P^T], [-y P^T, x P^T, 0]], all three rows per point.
  Eigen::Matrix<double, Eigen::Dynamic, 9> A(3 * n, 9);
  A.setZero();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d mi = Tm * Eigen::Vector3d(m[i].x(), m[i].y(), 1.0);
    const Eigen::RowVector3d Ph = (TP * Eigen::Vector3d(P[i].x(), P[i].y(), 1.0)).transpose();
    const double x = mi.x(), y = mi.y();  // mi.z() == 1: the transforms are affine
    const Eigen::Index r = static_cast<Eigen::Index>(3 * i);
    A.block<1, 3>(r, 3) = -Ph;
    A.block<1, 3>(r, 6) = y * Ph;
    A.block<1, 3>(r + 1, 0) = Ph;
    A.block<1, 3>(r + 1, 6) = -x * Ph;
    A.block<1, 3>(r + 2, 0) = -y * Ph;
    A.block<1, 3>(r + 2, 3) = x * Ph;
  }
  Eigen::Matrix<double, 9, 1> h;
  if (singular_values == nullptr && n == 4) {
    // 4 points: each A_i's third row is -(x row1 + y row2), so A's null space is that of its 8 first and
    // second rows, exactly: the orthogonal complement of their span, from a rank-revealing QR. The same
    // vector as the SVD's, without the cost of the 9x9 Jacobi sweeps.
    Eigen::Matrix<double, 9, 8> At;
    for (Eigen::Index i = 0; i < 4; ++i) {
      At.col(2 * i) = A.row(3 * i).transpose();
      At.col(2 * i + 1) = A.row(3 * i + 1).transpose();
    }
    const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 9, 8>> qr(At);
    const double r0 = std::abs(qr.matrixQR()(0, 0)), r7 = std::abs(qr.matrixQR()(7, 7));
    if (!(r7 > 1e-10 * r0)) return false;
    h = qr.householderQ() * Eigen::Matrix<double, 9, 1>::Unit(8);
  } else {
    Eigen::JacobiSVD<Eigen::Matrix<double, Eigen::Dynamic, 9>> svd(A, Eigen::ComputeFullV);
    const Eigen::Matrix<double, 9, 1> sv = svd.singularValues();
    if (singular_values) *singular_values = sv;
    // h' is defined only if A has rank 8: 4 points in general position or more.
    if (!(sv(7) > 1e-10 * sv(0))) return false;
    h = svd.matrixV().col(8);
  }
  Eigen::Matrix3d Hn;
  Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  *H = Tm.inverse() * Hn * TP;
  *H /= H->norm();  // ||H'||_F = 1 as in the paper (a no-op without normalisation)
  return true;
}

}  // namespace detail

std::string HomographyOptions::validate() const {
  if (normalisation != Normalisation::None && normalisation != Normalisation::Hartley) {
    return "normalisation: unknown value " + std::to_string(static_cast<int>(normalisation));
  }
  return {};
}

HomographyPose from_homography(const PlaneObservations& obs, const HomographyOptions& options) {
  obs.check();
  if (const std::string e = options.validate(); !e.empty()) throw Error("from_homography: invalid options: " + e);
  HomographyPose out;
  const std::size_t n = obs.size();

  // (1) normalised coordinates m_i = K^-1 p_i.
  const Eigen::Matrix3d Kinv = obs.K.inverse();
  std::vector<Eigen::Vector2d> m(n);
  for (std::size_t i = 0; i < n; ++i) {
    m[i] = (Kinv * Eigen::Vector3d(obs.image_px[i].x(), obs.image_px[i].y(), 1.0)).head<2>();
  }

  // (6)-(9) h' = last right singular vector of the stacked A.
  Eigen::Matrix3d Hp;
  const bool solved =
      detail::dlt_homography(m, obs.landmark_points, options.normalisation == Normalisation::Hartley, &Hp,
                             options.report_conditioning ? &out.singular_values : nullptr);
  if (options.report_conditioning) {
    const auto& s = out.singular_values;
    out.condition = s(7) > 0 ? s(0) / s(7) : std::numeric_limits<double>::infinity();
    out.null_residual = s(7) > 0 ? s(8) / s(7) : 1.0;
  }
  if (!solved) {
    out.failure = "degenerate points: the homography is not determined (collinear or repeated points)";
    return out;
  }

  // (13) the origin of {o} lies in front of the camera: sigma = h33 > 0.
  if (Hp(2, 2) == 0) {
    out.failure = "the landmark's origin projects to infinity (h'33 = 0)";
    return out;
  }
  if (Hp(2, 2) < 0) Hp = -Hp;

  // (10)-(12) H' = [a b c], alpha = (||a|| + ||b||) / 2, H = H' / alpha = [r1 r2 t].
  out.alpha = (Hp.col(0).norm() + Hp.col(1).norm()) / 2.0;
  out.H = Hp / out.alpha;
  const Eigen::Vector3d r1 = out.H.col(0), r2 = out.H.col(1);
  Eigen::Matrix<double, 3, 2> R12;
  R12 << r1, r2;
  out.orthogonality = (R12.transpose() * R12 - Eigen::Matrix2d::Identity()).norm();

  // Step 7: R = [r1 r2 r1 x r2], re-orthogonalised (nearest rotation); t = c / alpha.
  Eigen::Matrix3d R0;
  R0 << r1, r2, r1.cross(r2);
  out.cam_T_landmark.linear() = detail::nearest_rotation(R0);
  out.cam_T_landmark.translation() = out.H.col(2);

  for (std::size_t i = 0; i < n; ++i) {
    if (!((out.cam_T_landmark * obs.landmark_points[i]).z() > 0)) {
      out.failure = "landmark point " + std::to_string(i) + " lies behind the camera in the closed-form pose";
      return out;
    }
  }
  out.rms_error_px = rms_reprojection_error(obs, out.cam_T_landmark);
  return out;
}

}  // namespace qrl::pose

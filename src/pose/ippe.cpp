// IPPE, Infinitesimal Plane-based Pose Estimation (Collins and Bartoli, IJCV 2014), written from the paper:
// both rotations from the Jacobian of the plane homography at one plane point, then each translation by
// linear least squares.
#include <algorithm>
#include <cmath>
#include <vector>

#include "pose_internal.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::pose {
namespace {

// The rotation taking the z axis to the unit vector n (about the axis z x n).
Eigen::Matrix3d rotation_z_to(const Eigen::Vector3d& n) {
  const Eigen::Vector3d axis(-n.y(), n.x(), 0.0);  // e3 x n
  const double s = axis.norm(), c = n.z();
  if (s < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(std::atan2(s, c), axis / s).toRotationMatrix();
}

// Translation minimising the algebraic error sum_i ||m_i x (R P_i + t)||^2 restricted to its first two
// components (linear in t), as in IPPE.
Eigen::Vector3d translation_for(const Eigen::Matrix3d& R, std::span<const Eigen::Vector2d> m,
                                std::span<const Eigen::Vector3d> P) {
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < m.size(); ++i) {
    const Eigen::Vector3d q = R * P[i];
    const double x = m[i].x(), y = m[i].y();
    const Eigen::Vector3d a1(1, 0, -x), a2(0, 1, -y);
    AtA += a1 * a1.transpose() + a2 * a2.transpose();
    Atb += a1 * (x * q.z() - q.x()) + a2 * (y * q.z() - q.y());
  }
  return AtA.ldlt().solve(Atb);
}

}  // namespace

IppeResult ippe(const PlaneObservations& obs) {
  obs.check();
  const std::size_t n = obs.size();
  const Eigen::Matrix3d Kinv = obs.K.inverse();
  std::vector<Eigen::Vector2d> m(n);
  for (std::size_t i = 0; i < n; ++i) {
    m[i] = (Kinv * Eigen::Vector3d(obs.image_px[i].x(), obs.image_px[i].y(), 1.0)).head<2>();
  }
  Eigen::Matrix3d H;
  if (!detail::dlt_homography(m, obs.landmark_points, true, &H, nullptr)) {
    IppeResult out;
    out.failure = "degenerate points: the homography is not determined (collinear or repeated points)";
    return out;
  }
  return detail::ippe_from_homography(obs, m, H);
}

namespace detail {

IppeResult ippe_from_homography(const PlaneObservations& obs, std::span<const Eigen::Vector2d> m,
                                Eigen::Matrix3d H) {
  IppeResult out;
  const std::size_t n = obs.size();
  // The homography of the plane coordinates centred on the points' centroid c, scaled so H22 = 1.
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& P : obs.landmark_points) c += P.head<2>();
  c /= static_cast<double>(n);
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift.col(2).head<2>() = c;
  H = H * shift;
  if (std::abs(H(2, 2)) < 1e-14 * H.norm()) {
    out.failure = "the points' centroid projects to infinity";
    return out;
  }
  H /= H(2, 2);

  // The centroid's image v and the homography's Jacobian J there.
  const Eigen::Vector2d v(H(0, 2), H(1, 2));
  Eigen::Matrix2d J;
  J << H(0, 0) - H(2, 0) * H(0, 2), H(0, 1) - H(2, 1) * H(0, 2), H(1, 0) - H(2, 0) * H(1, 2),
      H(1, 1) - H(2, 1) * H(1, 2);

  // With R = Rv R' (Rv: z axis -> line of sight through v), J = gamma B R'_{2x2}, B = ([I | -v] Rv)_{2x2}:
  // the top-left 2x2 block of a rotation has largest singular value 1, which gives gamma.
  const Eigen::Matrix3d Rv = rotation_z_to(Eigen::Vector3d(v.x(), v.y(), 1.0).normalized());
  Eigen::Matrix<double, 2, 3> Iv;
  Iv << 1, 0, -v.x(), 0, 1, -v.y();
  const Eigen::Matrix2d B = (Iv * Rv).leftCols<2>();
  if (std::abs(B.determinant()) < 1e-14) {
    out.failure = "IPPE: singular line-of-sight frame";
    return out;
  }
  const Eigen::Matrix2d A = B.inverse() * J;
  const Eigen::Matrix2d AtA = A.transpose() * A;
  const double tr = AtA.trace(), det = AtA.determinant();
  const double gamma2 = 0.5 * (tr + std::sqrt(std::max(0.0, tr * tr - 4.0 * det)));
  if (!(gamma2 > 0)) {
    out.failure = "IPPE: the homography's Jacobian is singular (the plane is seen edge-on)";
    return out;
  }
  const Eigen::Matrix2d Rt = A / std::sqrt(gamma2);
  const double b0 = std::sqrt(std::max(0.0, 1.0 - Rt.col(0).squaredNorm()));
  double b1 = std::sqrt(std::max(0.0, 1.0 - Rt.col(1).squaredNorm()));
  if (Rt.col(0).dot(Rt.col(1)) > 0) b1 = -b1;  // the columns of R' are orthogonal: b0 b1 = -r1 . r2

  for (int k = 0; k < 2; ++k) {
    const double sign = k == 0 ? 1.0 : -1.0;  // the two branches: the z components flipped
    const Eigen::Vector3d c1(Rt(0, 0), Rt(1, 0), sign * b0), c2(Rt(0, 1), Rt(1, 1), sign * b1);
    Eigen::Matrix3d Rp;
    Rp << c1, c2, c1.cross(c2);
    Solution& s = out.solutions[static_cast<std::size_t>(k)];
    s.cam_T_landmark.linear() = detail::nearest_rotation(Rv * Rp);  // removes rounding only
    s.cam_T_landmark.translation() = translation_for(s.cam_T_landmark.linear(), m, obs.landmark_points);
    s.rms_error_px = rms_reprojection_error(obs, s.cam_T_landmark);
    double chi2 = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double sigma = obs.sigma_px.empty() ? 1.0 : obs.sigma_px[i];
      chi2 += (obs.image_px[i] - project(obs.K, s.cam_T_landmark, obs.landmark_points[i])).squaredNorm() /
              (sigma * sigma);
    }
    s.chi2 = chi2;
  }
  if (out.solutions[1].rms_error_px < out.solutions[0].rms_error_px) std::swap(out.solutions[0], out.solutions[1]);
  return out;
}

}  // namespace detail

}  // namespace qrl::pose

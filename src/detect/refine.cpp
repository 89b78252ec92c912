// Step 3's joint refinement: the pose that best explains the frame's corners AND the ring's edge
// points together. The ring is twice the frame's size and gives hundreds of sub-pixel edge points,
// so it pins down the tilt far better than 4 corners where the landmark is small or seen head-on,
// and its perspective breaks the planar ambiguity that 4 corners leave.
//
// Residuals (whitened): corners: (project(P_i) - c_i) / sigma_i; ring edge points: the image-space
// distance of the point to the projected circle, to first order (r_plane - R) * |d pixel / d r|,
// over the edge noise. Levenberg-Marquardt on pose::perturbed's 6 parameters, forward-difference
// Jacobian (the residuals are cheap; the analytic corner part lives in the pose stage).
#include <Eigen/Dense>
#include <cmath>

#include "internal.hpp"

namespace qrl::detect::internal {
namespace {

struct Problem {
  const JointInput& in;
  std::vector<Eigen::Vector3d> rays_outer, rays_inner;  // K^-1 (u, v, 1)
  int size() const { return 8 + static_cast<int>(rays_outer.size() + rays_inner.size()); }

  // Fills r (whitened); returns false if the pose is behind the camera.
  bool residuals(const Eigen::Isometry3d& T, Eigen::VectorXd& r) const {
    r.resize(size());
    const Eigen::Matrix3d& K = in.K;
    const Eigen::Matrix3d R = T.linear();
    const Eigen::Vector3d t = T.translation();
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d pc = R * in.landmark_corners[i] + t;
      if (pc.z() <= 0) return false;
      const Eigen::Vector3d px = K * pc;
      const Eigen::Vector2d e = px.head<2>() / px.z() - in.corners[i];
      r(2 * i) = e.x() / in.corner_sigma[i];
      r(2 * i + 1) = e.y() / in.corner_sigma[i];
    }
    const Eigen::Vector3d n = R.col(2);
    const double nt = n.dot(t);
    int k = 8;
    auto ring = [&](const std::vector<Eigen::Vector3d>& rays, double radius) {
      for (const auto& d : rays) {
        const double den = n.dot(d);
        double res = 0;
        if (std::abs(den) > 1e-12 && nt / den > 0) {
          const Eigen::Vector3d xc = (nt / den) * d;
          const Eigen::Vector3d xo = R.transpose() * (xc - t);
          const double rr = std::sqrt(xo.x() * xo.x() + xo.y() * xo.y());  // (metres: no overflow to guard)
          if (rr > 1e-9) {
            // d pixel / d X_c (pinhole), times the radial direction in the plane.
            const Eigen::Vector3d dir_c = R * Eigen::Vector3d(xo.x() / rr, xo.y() / rr, 0);
            const double z = xc.z();
            const Eigen::Vector2d dp(K(0, 0) * (dir_c.x() - xc.x() / z * dir_c.z()) / z,
                                     K(1, 1) * (dir_c.y() - xc.y() / z * dir_c.z()) / z);
            res = (rr - radius) * dp.norm();
          }
        } else {
          res = 1e3;  // the ray misses the plane: a huge, smooth penalty
        }
        r(k++) = res / in.edge_sigma;
      }
    };
    ring(rays_outer, in.outer_radius);
    ring(rays_inner, in.inner_radius);
    return true;
  }
};

}  // namespace

JointResult refine_joint(const JointInput& in, const Eigen::Isometry3d& initial) {
  Problem pb{in, {}, {}};
  const Eigen::Matrix3d Kinv = in.K.inverse();
  for (const auto& p : in.outer_edge) pb.rays_outer.push_back(Kinv * Eigen::Vector3d(p.x(), p.y(), 1));
  for (const auto& p : in.inner_edge) pb.rays_inner.push_back(Kinv * Eigen::Vector3d(p.x(), p.y(), 1));
  const int m = pb.size();
  JointResult out;
  Eigen::Isometry3d T = initial;
  Eigen::VectorXd r(m), r2(m);
  if (!pb.residuals(T, r)) return out;
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  Eigen::MatrixXd J(m, 6);
  for (int iter = 0; iter < 30; ++iter) {
    // Forward-difference Jacobian.
    const double ht = 1e-7 * std::max(0.1, T.translation().norm());
    for (int j = 0; j < 6; ++j) {
      pose::Vector6d d = pose::Vector6d::Zero();
      const double h = j < 3 ? ht : 1e-7;
      d(j) = h;
      if (!pb.residuals(pose::perturbed(T, d), r2)) return out;
      J.col(j) = (r2 - r) / h;
    }
    const Eigen::Matrix<double, 6, 6> A = J.transpose() * J;
    const pose::Vector6d g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10; ++tries) {
      Eigen::Matrix<double, 6, 6> Ad = A;
      Ad.diagonal() += lambda * A.diagonal().cwiseMax(1e-12);
      const pose::Vector6d step = -Ad.ldlt().solve(g);
      const Eigen::Isometry3d Tn = pose::perturbed(T, step);
      if (pb.residuals(Tn, r2) && r2.squaredNorm() < cost) {
        const double rel = (cost - r2.squaredNorm()) / std::max(cost, 1e-30);
        T = Tn;
        r = r2;
        cost = r2.squaredNorm();
        lambda = std::max(1e-9, lambda * 0.3);
        improved = true;
        out.iterations = iter + 1;
        if (rel < 1e-10 || step.norm() < 1e-12) iter = 1000;
        break;
      }
      lambda *= 10;
    }
    if (!improved) break;
  }
  // Covariance at the optimum.
  for (int j = 0; j < 6; ++j) {
    pose::Vector6d d = pose::Vector6d::Zero();
    const double h = j < 3 ? 1e-7 * std::max(0.1, T.translation().norm()) : 1e-7;
    d(j) = h;
    pb.residuals(pose::perturbed(T, d), r2);
    J.col(j) = (r2 - r) / h;
  }
  Eigen::Matrix<double, 6, 6> A = J.transpose() * J;
  Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(A);
  if (!lu.isInvertible()) return out;
  out.ok = true;
  out.cam_T_landmark = T;
  out.chi2 = cost;
  out.covariance = lu.inverse();
  double ring_ss = 0;
  for (int k = 8; k < m; ++k) ring_ss += r(k) * r(k);
  out.ring_rms_px = m > 8 ? std::sqrt(ring_ss / (m - 8)) * in.edge_sigma : 0;
  return out;
}

}  // namespace qrl::detect::internal

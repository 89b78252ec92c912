// Internals of the pose stage shared by its source files (not part of the public API).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <span>

#include "qrlandmark/pose.hpp"

namespace qrl::pose::detail {

// Exp of so(3) (Rodrigues), with the series near 0.
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w);
// The rotation nearest to M in the Frobenius norm: U V^T of its SVD, det forced to +1.
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M);

// Pixel of P under (R, t) and, if J is given, d pixel / d delta (delta = (dt, dtheta), R <- Exp(dtheta) R).
// Returns false when the point is not in front of the camera.
inline bool projection_jacobian(const Eigen::Matrix3d& K, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                const Eigen::Vector3d& P, Eigen::Vector2d* px, Eigen::Matrix<double, 2, 6>* J) {
  const Eigen::Vector3d RP = R * P;
  const Eigen::Vector3d p = RP + t;
  const double z = p.z();
  const Eigen::Vector3d q = K * p;  // q.z() == z since K's last row is (0, 0, 1)
  const Eigen::Vector2d u = q.head<2>() / z;
  if (px) *px = u;
  if (J) {
    // d u / d p = (K_{0:2} - u e3^T) / z;  d p / d dt = I;  d p / d dtheta = -[R P]x.
    Eigen::Matrix<double, 2, 3> du_dp = K.topRows<2>() / z;
    du_dp.col(2) -= u / z;
    J->leftCols<3>() = du_dp;
    Eigen::Matrix3d RPx;
    RPx << 0, -RP.z(), RP.y(), RP.z(), 0, -RP.x(), -RP.y(), RP.x(), 0;
    J->rightCols<3>() = -du_dp * RPx;
  }
  return z > 0;
}

// DLT of the plane homography H' (3x3, ||H'||_F = 1) with m_i ~ H' (X_i, Y_i, 1) from the stacked A of
// the paper's equation (9). `normalised` picks Hartley normalisation; `singular_values` (may be null)
// gets those of the A actually decomposed. Returns false for fewer than 8 independent rows (degenerate
// points).
bool dlt_homography(std::span<const Eigen::Vector2d> m, std::span<const Eigen::Vector3d> P, bool normalised,
                    Eigen::Matrix3d* H, Eigen::Matrix<double, 9, 1>* singular_values);

// IPPE from a plane homography H (m_i ~ H (X_i, Y_i, 1), any scale); m_i = K^-1 p_i.
IppeResult ippe_from_homography(const PlaneObservations& obs, std::span<const Eigen::Vector2d> m, Eigen::Matrix3d H);

// refine() with an optional homography already estimated (saves IPPE its own DLT).
PoseEstimate refine_with_homography(const PlaneObservations& obs, const Eigen::Isometry3d& initial,
                                    const RefineOptions& options, const Eigen::Matrix3d* H);

}  // namespace qrl::pose::detail

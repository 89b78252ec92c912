// Shared geometry of the pose stage: projection, its Jacobian, the perturbation, the mirror pose.
#include <cmath>
#include <sstream>

#include "pose_internal.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::pose {

std::array<Eigen::Vector3d, 4> square_corners(double side) {
  if (!(side > 0) || !std::isfinite(side)) throw Error("square_corners: side must be > 0 m");
  const double h = side / 2;
  return {Eigen::Vector3d(-h, -h, 0), Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0),
          Eigen::Vector3d(h, -h, 0)};
}

void PlaneObservations::check() const {
  auto fail = [](const std::string& what) { throw Error("pose: invalid observations: " + what); };
  if (image_px.size() != landmark_points.size()) {
    fail(std::to_string(image_px.size()) + " image points but " + std::to_string(landmark_points.size()) +
         " landmark points");
  }
  if (image_px.size() < 4) fail("at least 4 points are needed, got " + std::to_string(image_px.size()));
  if (!sigma_px.empty() && sigma_px.size() != image_px.size()) {
    fail("sigma_px has " + std::to_string(sigma_px.size()) + " entries for " + std::to_string(image_px.size()) +
         " points");
  }
  for (std::size_t i = 0; i < image_px.size(); ++i) {
    if (!image_px[i].allFinite()) fail("image_px[" + std::to_string(i) + "] is not finite");
    if (!landmark_points[i].allFinite()) fail("landmark_points[" + std::to_string(i) + "] is not finite");
    if (std::abs(landmark_points[i].z()) > 1e-9) {
      std::ostringstream s;
      s << "landmark_points[" << i << "] has z = " << landmark_points[i].z() << " m (the plane is z = 0)";
      fail(s.str());
    }
    if (!sigma_px.empty() && !(sigma_px[i] > 0 && std::isfinite(sigma_px[i]))) {
      fail("sigma_px[" + std::to_string(i) + "] must be > 0 and finite");
    }
  }
  if (!K.allFinite()) fail("K is not finite");
  if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1) {
    fail("K must be upper triangular with K(2,2) = 1");
  }
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) fail("K's focal lengths must be > 0");
}

Eigen::Vector2d project(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_T_landmark,
                        const Eigen::Vector3d& p_landmark) {
  const Eigen::Vector3d q = K * (cam_T_landmark * p_landmark);
  return q.head<2>() / q.z();
}

Eigen::Matrix<double, 2, 6> projection_jacobian(const Eigen::Matrix3d& K, const Eigen::Isometry3d& cam_T_landmark,
                                                const Eigen::Vector3d& p_landmark) {
  Eigen::Matrix<double, 2, 6> J;
  detail::projection_jacobian(K, cam_T_landmark.linear(), cam_T_landmark.translation(), p_landmark, nullptr, &J);
  return J;
}

double rms_reprojection_error(const PlaneObservations& obs, const Eigen::Isometry3d& cam_T_landmark) {
  double sum = 0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    sum += (obs.image_px[i] - project(obs.K, cam_T_landmark, obs.landmark_points[i])).squaredNorm();
  }
  return obs.size() == 0 ? 0.0 : std::sqrt(sum / static_cast<double>(obs.size()));
}

Eigen::Isometry3d perturbed(const Eigen::Isometry3d& cam_T_landmark, const Vector6d& delta) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = detail::so3_exp(delta.tail<3>()) * cam_T_landmark.linear();
  out.translation() = cam_T_landmark.translation() + delta.head<3>();
  return out;
}

double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear() * b.linear().transpose()).angle();
}

double translation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

Eigen::Isometry3d mirror_about_line_of_sight(const Eigen::Isometry3d& cam_T_landmark, const Eigen::Vector3d& pivot) {
  const Eigen::Vector3d pivot_cam = cam_T_landmark * pivot;
  const Eigen::Vector3d d = pivot_cam.normalized();
  // IPPE: in a frame whose z is the line of sight the two solutions' first two columns differ only in
  // the sign of their z components; the third column follows as their cross product.
  const Eigen::Matrix3d M = Eigen::Matrix3d::Identity() - 2.0 * d * d.transpose();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = M * cam_T_landmark.linear() * Eigen::Vector3d(1, 1, -1).asDiagonal();
  out.translation() = pivot_cam - out.linear() * pivot;
  return out;
}

namespace detail {

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  double a, b;  // sin(theta)/theta, (1 - cos(theta))/theta^2 with their series near 0
  if (theta2 < 1e-12) {
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * W + b * W * W;
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);
  return U * V.transpose();
}

}  // namespace detail
}  // namespace qrl::pose

// The per-image measurement of the extrinsic calibration: the target's pose from its 4 corners.
#include <string>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::calib {

TargetPose cam_T_target_from_corners(const camera::Camera& camera,
                                     const std::array<Eigen::Vector2d, 4>& corners_px, double target_side_m,
                                     double corner_sigma_px) {
  if (std::string e = camera.validate(); !e.empty()) throw Error("camera: " + e);
  if (!(target_side_m > 0.0)) throw Error("target side must be > 0 (m)");
  TargetPose out;
  std::array<Eigen::Vector2d, 4> ideal;
  for (size_t i = 0; i < 4; ++i) {
    if (!corners_px[i].allFinite()) throw Error("corner P" + std::to_string(i + 1) + " is not finite");
    if (!camera.is_inside(corners_px[i])) {
      out.failure = "corner P" + std::to_string(i + 1) + " (" + std::to_string(corners_px[i].x()) + ", " +
                    std::to_string(corners_px[i].y()) + ") is outside the " + std::to_string(camera.width) +
                    "x" + std::to_string(camera.height) + " image";
      return out;
    }
    const camera::Undistorted u = camera.undistort_pixel(corners_px[i]);
    if (!u.converged) {
      out.failure =
          "corner P" + std::to_string(i + 1) + " cannot be undistorted with this camera's distortion";
      return out;
    }
    ideal[i] = u.point;
  }
  const std::array<Eigen::Vector3d, 4> object = pose::square_corners(target_side_m);
  pose::PlaneObservations obs;
  obs.image_px = ideal;
  obs.landmark_points = object;
  obs.K = camera.K;
  pose::RefineOptions options;
  options.pixel_sigma = corner_sigma_px;
  const pose::PoseEstimate est = pose::estimate(obs, options);
  if (!est.ok()) {
    out.failure = "pose from the corners failed: " + est.failure;
    return out;
  }
  out.cam_T_target = est.best.cam_T_landmark;
  out.rms_px = est.best.rms_error_px;
  out.ambiguous = est.ambiguous;
  return out;
}

}  // namespace qrl::calib

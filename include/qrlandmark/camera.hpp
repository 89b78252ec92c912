// qrlandmark camera stage: pinhole camera with plumb_bob (Brown-Conrady) lens distortion, and the
// ROS camera_info YAML format.
//
// Conventions (docs/imaging.md):
// - Optical frame {c}: z forward along the optical axis, x right, y down (REP-103 optical frame).
// - Pixels: OpenCV's convention, pixel centres at integer coordinates; the image spans
//   [-0.5, width - 0.5] x [-0.5, height - 0.5]. The paper camera's cx = 319.5 is the centre of a
//   640-wide image.
// - Normalised coordinates: x_n = (X/Z, Y/Z). Distortion (plumb_bob, OpenCV / ROS), r^2 = x^2 + y^2:
//     x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
//     y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
//   and pixel = K (x_d, y_d, 1). Identical to cv::projectPoints with dist = (k1, k2, p1, p2, k3).
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace qrl::camera {

// Result of an iterative undistortion (Newton's method on the distortion model).
struct Undistorted {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();  // undistorted normalised point (or pixel, see below)
  bool converged = false;  // false: no solution within the iteration budget (e.g. a point beyond the
                           // radius where the distortion polynomial folds back); `point` is the best
                           // estimate found
  int iterations = 0;
  double residual = 0.0;  // |distort(point) - input| in normalised units at the end
};

struct Camera {
  std::string name = "paper";
  int width = 640;   // pixels
  int height = 480;  // pixels
  // Intrinsics [[fx, s, cx], [0, fy, cy], [0, 0, 1]], pixels. Default: the paper's camera (section 3.2).
  Eigen::Matrix3d K = (Eigen::Matrix3d() << 865.1114, 0, 319.5, 0, 857.872, 239.5, 0, 0, 1).finished();
  std::array<double, 5> dist{};  // plumb_bob (k1, k2, p1, p2, k3); all zero = no distortion
  // ROS camera_info extras, kept for a faithful round trip. rectification = identity for a monocular
  // camera. projection: the 3x4 P of camera_info; empty = [K | 0].
  Eigen::Matrix3d rectification = Eigen::Matrix3d::Identity();
  std::optional<Eigen::Matrix<double, 3, 4>> projection;

  double fx() const { return K(0, 0); }
  double fy() const { return K(1, 1); }
  double cx() const { return K(0, 2); }
  double cy() const { return K(1, 2); }
  double skew() const { return K(0, 1); }
  bool has_distortion() const;

  // Names the first problem (non-positive size or focal length, principal point outside the image,
  // NaN/inf, K[2][2] != 1, non-orthonormal rectification, ...); empty when the camera is usable.
  std::string validate() const;

  // --- normalised <-> pixel (no distortion involved)
  Eigen::Vector2d to_pixel(const Eigen::Vector2d& normalised) const;  // K * (x, y, 1)
  Eigen::Vector2d to_normalised(const Eigen::Vector2d& pixel) const;  // K^-1 * (u, v, 1)

  // --- lens model on normalised coordinates
  Eigen::Vector2d distort(const Eigen::Vector2d& normalised) const;
  // d distort / d normalised (2x2), analytic.
  Eigen::Matrix2d distort_jacobian(const Eigen::Vector2d& normalised) const;
  // Inverse of distort() by damped Newton's method, to a residual below 1e-12 (normalised, ~1e-9 px)
  // for realistic coefficients. Reports non-convergence (including a root beyond the radius where
  // the radial polynomial folds back, which is not the physical inverse) instead of a silent guess.
  Undistorted undistort(const Eigen::Vector2d& distorted_normalised) const;

  // --- 3-D <-> pixel
  // Pixel of a point in the optical frame, with distortion. Requires p_cam.z() > 0: for a point
  // on or behind the camera plane the result is NaN (use try_project to branch on it).
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam) const;
  std::optional<Eigen::Vector2d> try_project(const Eigen::Vector3d& p_cam) const;
  // d pixel / d p_cam (2x3), analytic, with distortion (for Gauss-Newton in pose and calibration).
  Eigen::Matrix<double, 2, 3> project_jacobian(const Eigen::Vector3d& p_cam) const;
  // The pixel an ideal (distortion-free) camera with the same K would see: K * undistort(K^-1 px).
  // `point` of the result is in pixels; `residual` stays in normalised units.
  Undistorted undistort_pixel(const Eigen::Vector2d& pixel) const;
  // Unit ray (optical frame, z > 0) through a pixel, with distortion removed (best estimate when
  // the undistortion does not converge; call undistort_pixel to know).
  Eigen::Vector3d unproject(const Eigen::Vector2d& pixel) const;

  // True when px lies inside the image shrunk by `margin` pixels on each side: the image is
  // [-0.5, width - 0.5] x [-0.5, height - 0.5] (pixel centres at integers).
  bool is_inside(const Eigen::Vector2d& px, double margin = 0.0) const;

  // Full field of view (radians) across the image's outer edges through the principal point's row
  // (horizontal) or column (vertical), with distortion. The paper camera: 2 atan(320 / 865.1114).
  double horizontal_fov() const;
  double vertical_fov() const;

  // The same camera at another resolution (e.g. a 2x downsampled stream): K scaled per axis about
  // the image corner (-0.5, -0.5), so the pixel-centre convention is kept; distortion unchanged.
  Camera scaled(int new_width, int new_height) const;
};

inline constexpr std::string_view kPaperCameraName = "paper";
// The paper's camera (640x480, f = 865.1114 / 857.872 px, centred, no distortion).
Camera paper_camera();

// "paper" (the built-in) or the path of a ROS camera_info YAML file. Throws qrl::Error naming the
// file and the problem.
Camera resolve_camera(std::string_view name_or_path);

// --- ROS camera_info YAML (image_width, image_height, camera_name, camera_matrix, distortion_model,
// distortion_coefficients, rectification_matrix, projection_matrix).
// Parses and validates; throws qrl::Error "<source>:<line>:<column>: key '<key>': <problem>" for a
// missing key, wrong rows/cols, wrong number of values, non-numeric value, unknown distortion model,
// K[2][2] != 1, or a projection matrix inconsistent with K when the image is not rectified (identity
// rectification and no distortion: P must be [K | 0]).
Camera parse_camera_info(std::string_view yaml_text, std::string_view source_name = "<camera_info>");
Camera read_camera_info(const std::filesystem::path& path);
std::string camera_info_yaml(const Camera& camera);
// Atomic (qrl::write_file_atomic). Throws qrl::Error for an invalid camera or a failed write.
void write_camera_info(const Camera& camera, const std::filesystem::path& path);

// --- image files (from users and cameras: untrusted)
// Decodes an encoded image with cv::imdecode(bytes, flags) (cv::IMREAD_*), after checks OpenCV does not
// make: an empty file, a truncated JPEG (which libjpeg would pad with grey and accept). Throws qrl::Error
// "cannot read image 'SOURCE': ..." for those, for undecodable bytes, and for an image over OpenCV's pixel
// limit (OPENCV_IO_MAX_IMAGE_PIXELS, which the CLI lowers to 10^8), refused before allocation.
cv::Mat decode_image(const std::string& bytes, int flags, const std::string& source);
// read_file + decode_image.
cv::Mat read_image(const std::filesystem::path& path, int flags);

}  // namespace qrl::camera

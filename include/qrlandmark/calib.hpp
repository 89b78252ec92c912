// qrlandmark calibration stage (paper section 3.2): camera intrinsics by Zhang's method (through
// OpenCV), and the camera-to-robot extrinsics by pure rotation of the robot in front of a target.
//
// Conventions (docs/calibration.md):
// - Robot frame {R}: REP-103 body frame (x forward, y left, z up), origin on the robot's vertical
//   rotation axis, on the FLOOR by default (RobotOrigin::kFloor, so that the planar poses of the robot
//   stage, z = 0, are floor poses), or on the robot's top surface (RobotOrigin::kTopSurface, height
//   H_R above the floor).
// - Camera frame {c}: the optical frame (z forward, x right, y down). robot_T_cam: p_R = robot_T_cam * p_c.
// - Target frame {o}: the plane z = 0, z out of the printed face; cam_T_target: p_c = cam_T_target * p_o.
// - Angles in radians, positive counter-clockwise about z_R seen from above (REP-103).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "qrlandmark/camera.hpp"

namespace qrl::calib {

// ============================================================================ intrinsics (Zhang)

struct Chessboard {
  int cols = 7;            // inner corners along a row
  int rows = 7;            // inner corners along a column
  double square = 0.0195;  // m, side of one square
  std::string validate() const;
  // The inner corners in the board frame (z = 0), in findChessboardCorners' order (row-major).
  std::vector<Eigen::Vector3d> object_points() const;
};

struct IntrinsicsOptions {
  // cv::cornerSubPix winSize, a HALF side in OpenCV's sense: the search window is (2 w + 1)^2 px.
  // 11 reproduces the reference of the shared chessboard set (its "11x11 window" is winSize (11, 11)).
  int subpix_win_size = 11;
  int subpix_max_iterations = 30;
  double subpix_epsilon = 0.001;  // px
  int min_views = 3;              // fewer usable views are refused
  int opencv_flags = 0;           // cv::CALIB_* flags for calibrateCamera; 0 = all 5 plumb_bob terms
  std::string camera_name = "camera";
  std::string validate() const;
};

struct ViewResult {
  std::string name;  // the image path (or the caller's label)
  bool board_found = false;
  std::vector<Eigen::Vector2d> corners_px;  // refined inner corners (empty when not found)
  double rms_px = 0.0;                      // reprojection RMS of this view after calibration
  Eigen::Isometry3d cam_T_board = Eigen::Isometry3d::Identity();
};

struct IntrinsicsResult {
  std::string failure;  // empty on success, else why (e.g. too few views with a board)
  bool ok() const { return failure.empty(); }

  camera::Camera camera;                         // K and plumb_bob distortion, image size, name
  double rms_px = 0.0;                           // calibrateCamera's RMS reprojection error over all corners
  std::vector<ViewResult> views;                 // one per input, same order
  std::vector<std::string> views_without_board;  // names of the views where no board was found
  int used_views = 0;
  // Standard deviations estimated by calibrateCamera: fx, fy, cx, cy (px), k1, k2, p1, p2, k3.
  std::array<double, 9> intrinsics_std{};
};

// Finds the board's inner corners in an 8-bit grey image (findChessboardCorners, then cornerSubPix).
std::optional<std::vector<Eigen::Vector2d>> find_chessboard(const cv::Mat& grey, const Chessboard& board,
                                                            const IntrinsicsOptions& options = {});

// Zhang's method on corners already found (views without corners are skipped and listed).
// Throws qrl::Error for invalid options, a bad image size or a view with the wrong number of corners.
IntrinsicsResult calibrate_from_corners(std::span<const ViewResult> views, int image_width, int image_height,
                                        const Chessboard& board, const IntrinsicsOptions& options = {});

// Reads every image, finds the board, calibrates. Throws qrl::Error naming the file for an unreadable
// image, and naming both files and sizes when the images differ in size. Too few views with a board
// is a value: failure set, views and views_without_board filled.
IntrinsicsResult calibrate_intrinsics(std::span<const std::filesystem::path> images, const Chessboard& board,
                                      const IntrinsicsOptions& options = {});

// ============================================================================ extrinsics (paper 3.2)

// RR_o of the paper's set-up: target on a wall, X_o vertical (pointing down), Z_o perpendicular to the
// wall towards the robot, robot facing the wall squarely: rot(Y, -90 deg) * rot(Z, 180 deg).
Eigen::Matrix3d paper_robot_R_target();
// The same wall set-up with a qrlandmark landmark printed upright (x_o to the top of the print, y_o to
// its left, z_o out of the face: docs/landmark.md): rot(Y, -90 deg).
Eigen::Matrix3d upright_landmark_robot_R_target();

enum class RobotOrigin {
  kFloor,       // origin on the floor under the rotation axis (default)
  kTopSurface,  // origin on the robot's top surface, H_R above the floor
};

// One image taken after the robot turned in place by `angle` (rad, about z_R) from the first pose.
struct RotatedView {
  double angle = 0.0;
  Eigen::Isometry3d cam_T_target = Eigen::Isometry3d::Identity();
};

struct ExtrinsicsInput {
  Eigen::Isometry3d cam_T_target_before = Eigen::Isometry3d::Identity();
  std::vector<RotatedView> after;                           // at least one, each |angle| >= min_angle
  Eigen::Matrix3d robot_R_target = paper_robot_R_target();  // RR_o at the first pose (set-up)
  std::optional<double> target_height;  // H_o: height of {o}'s origin above the floor (m), required
  std::optional<double> robot_height;  // H_R: height of the robot's top surface (m); required for kTopSurface
  RobotOrigin origin = RobotOrigin::kFloor;
  double min_angle = 0.0174532925199433;  // rad (1 deg): smaller rotations leave x, y undetermined
  // Names the first problem (no rotated view, an angle of 0 or below min_angle, a missing or
  // non-positive height, a non-rotation robot_R_target, non-finite poses); empty when usable.
  std::string validate() const;
};

struct ExtrinsicsResult {
  Eigen::Isometry3d robot_T_cam = Eigen::Isometry3d::Identity();
  // Rotation: each view's estimate of RR_c against the average (rad), first the 'before' view.
  std::vector<double> rotation_residuals;
  // Translation (16): per rotated view, the x, y residual of the stacked least squares (m); zero with
  // a single rotation (2 equations, 2 unknowns). z_residuals: the z row of (16), which a pure rotation
  // must satisfy (m), a consistency check of the data.
  std::vector<Eigen::Vector2d> xy_residuals;
  std::vector<double> z_residuals;
  double xy_condition = 0.0;  // condition number of the stacked (RR_R* - I) rows
  // 1 / smallest singular value of those rows: metres of x-y error per metre of error in the right-hand
  // side of (16); 1 / (2 sin(theta / 2)) for one rotation (5.7 at 10 deg, 2.4 at 25 deg).
  double xy_noise_gain = 0.0;
  // Height of the camera's centre above the floor and above the robot's top (when H_R is known).
  double camera_height_above_floor = 0.0;
  std::optional<double> camera_height_above_top;
  // Spread (max - min) of the per-view z estimates (m).
  double z_spread = 0.0;
};

// Rotation: RR_c = RR_o cR_o^T from the first view and Rz(theta_k)^T RR_o cR_o^(k)T from each rotated
// view, averaged and projected onto SO(3). Translation x, y: equation (16),
// (RR_R* - I) Rt_c = RR_c ct_o - RR_R* RR_c c*t_o, stacked over the rotations, least squares.
// z: the target's height in {R} minus its z in the camera expressed in {R}:
//   z = H_o - (RR_c ct_o)_z (floor origin),  z = H_o - H_R - (RR_c ct_o)_z (top-surface origin),
// averaged over all views. Throws qrl::Error with validate()'s message for an invalid input.
ExtrinsicsResult calibrate_extrinsics(const ExtrinsicsInput& input);

// URDF-style fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& R);
Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy);
// `<origin xyz="x y z" rpy="r p y"/>` (metres, radians).
std::string urdf_origin(const Eigen::Isometry3d& parent_T_child);

// The extrinsics file (YAML): parent/child frame names, robot_T_cam (translation, rotation rows,
// quaternion xyzw, rpy), the URDF line, the convention, and the residuals as a record. With a
// refinement, its robot_T_cam is the one written and the closed form is kept in the record.
struct ExtrinsicsRefinement;
std::string extrinsics_yaml(const ExtrinsicsResult& result, const ExtrinsicsInput& input,
                            const ExtrinsicsRefinement* refinement = nullptr);
// Atomic (qrl::write_file_atomic).
void write_extrinsics(const std::filesystem::path& path, const ExtrinsicsResult& result,
                      const ExtrinsicsInput& input, const ExtrinsicsRefinement* refinement = nullptr);
// Reads robot_T_cam back from an extrinsics file (translation + rotation). Throws qrl::Error naming the
// file, the key and the line for a missing key, a wrong count, or a rotation that is not orthonormal.
Eigen::Isometry3d read_extrinsics(const std::filesystem::path& path);
// The same from the file's text; errors name `source` instead of the file.
Eigen::Isometry3d parse_extrinsics(std::string_view yaml_text, const std::string& source = "extrinsics");

// ---------------------------------------------------------------------------- per-image measurement

// The pose of the calibration target from its 4 corner pixels P1..P4 (distorted image pixels, in the
// order of pose::square_corners: P1 (-s/2, -s/2), P2 (-s/2, s/2), P3 (s/2, s/2), P4 (s/2, -s/2) in {o}).
struct TargetPose {
  std::string failure;  // empty on success
  bool ok() const { return failure.empty(); }
  Eigen::Isometry3d cam_T_target = Eigen::Isometry3d::Identity();
  double rms_px = 0.0;     // reprojection RMS of the refined pose
  bool ambiguous = false;  // the planar-ambiguity branches could not be told apart (pose stage)
};

// Undistorts the corners with the camera, then the pose stage's closed form and refinement.
TargetPose cam_T_target_from_corners(const camera::Camera& camera,
                                     const std::array<Eigen::Vector2d, 4>& corners_px, double target_side_m,
                                     double corner_sigma_px = 0.5);

// ---------------------------------------------------------------------------- refinement (optional)

// One image of the target for the refinement: the robot's rotation since the first image (0 for the
// first one) and the target's corners P1..P4 (distorted image pixels).
struct CornerView {
  double angle = 0.0;
  std::array<Eigen::Vector2d, 4> corners_px{};
};

struct ExtrinsicsRefinement {
  Eigen::Isometry3d robot_T_cam = Eigen::Isometry3d::Identity();
  Eigen::Vector2d target_xy = Eigen::Vector2d::Zero();  // target origin in {R} at the first pose (m)
  double initial_rms_px = 0.0;                          // corner reprojection RMS of the closed-form solution
  double rms_px = 0.0;                                  // after refinement
  int iterations = 0;
  bool converged = false;
};

// Maximum-likelihood refinement after the closed form (a separate step): Levenberg-Marquardt on the
// corner reprojection error of every view at once, over robot_T_cam (6) and the target's x, y in {R}
// (2); the target's orientation (RR_o) and height (H_o, or H_o - H_R) stay as the set-up fixes them.
// The closed form averages single-view poses whose tilt is poorly determined by 4 corners; the joint
// fit uses all corners through one consistent model. `input` and `initial` are calibrate_extrinsics'
// input and result (the set-up RR_o, heights and origin; the first view's pose starts the target's
// x, y). views[0] is the first image (angle 0), then the rotated views.
ExtrinsicsRefinement refine_extrinsics(const camera::Camera& camera, std::span<const CornerView> views,
                                       double target_side_m, const ExtrinsicsInput& input,
                                       const ExtrinsicsResult& initial, int max_iterations = 50);

}  // namespace qrl::calib

// qrlandmark sim stage: the paper's closed-loop simulation (section 4.1) with its four modules as
// named components (Transformation, ControlLaw, RobotMotion, Imaging), the real detector on every
// rendered frame (never the ground truth), and the look-and-move final step with decoding.
//
// One run approaches landmark k of a scene: approach (closed loop on the detections), settle, look
// (the pose averaged over still frames), move (open loop on odometry to the reading pose, with an
// out-and-back leg when the view angle's residual is above tolerance), read (decode a still frame);
// recovery when reading fails: the out-and-back re-positioning, then a new look. It ends reached
// (decoded), lost (the landmark undetected for `lost_after_s` while approaching) or timeout.
//
// Frames: world {W} (floor, REP-103); each landmark has its floor frame {L} (servo.hpp) at
// world_T_floor. Poses in the result are in {W} unless named otherwise.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/robot.hpp"
#include "qrlandmark/servo.hpp"

namespace qrl::sim {

struct Landmark {
  std::string payload;                // printed text (must encode)
  robot::Pose2 world_T_floor;         // its floor frame {L} in the world
};

struct Scene {
  std::vector<Landmark> landmarks;
};

enum class Controller { EyeGaze, Ibvs };
enum class Status { Reached, Lost, Timeout };
const char* to_string(Status status);
const char* to_string(Controller controller);

struct Options {
  Controller controller = Controller::EyeGaze;
  servo::Setup setup;               // camera, mount, landmark height and geometry
  servo::ApproachOptions approach;  // the eye-gaze law
  servo::IbvsOptions ibvs;          // the baseline
  double reading_distance = 0.8;    // m, camera to landmark at the reading pose (docs/servo.md)
  double frame_rate = 15.0;         // Hz: images, detections and control steps
  double latency_s = 1.0 / 15.0;    // s from an image to its command reaching the wheels
  int motion_substeps = 4;          // integration steps of the robot per frame
  robot::OdometryNoise odometry{0.002, -0.002, 0.005, 0.01, 1e-5, 1e-5};  // scale, track, slip, variance
  imaging::RenderOptions render = default_render();
  double exposure_s = 0.01;         // s: motion blur from the camera's velocity over the exposure
  // true: the renderer's exact blur (render.motion_samples instants averaged; costly near the
  // landmark); false: a linear blur along the image motion of the nearest landmark's centre over the
  // exposure (first order in the camera's twist, from the point's interaction matrix; the zoom part of
  // forward motion, < 0.3 px at the reading pose, is left out). docs/servo.md.
  bool exact_motion_blur = false;
  // The pose estimate fuses each detection with the odometry's prediction by a scalar Kalman filter
  // on the view angle's variance: P <- P + q (q = fusion_sigma^2 per frame, the odometry's drift),
  // weight w = P / (P + var) for the detection, var = its rotation variance about the camera's
  // vertical axis (pose covariance), P <- (1 - w) P. sqrt(P) is the law's phi_sigma (dead band).
  double fusion_sigma = 0.002;      // rad per frame
  double max_time_s = 40.0;         // s of simulated time: timeout
  double lost_after_s = 1.0;        // s without a detection while approaching: lost
  double settle_speed = 0.005;      // m/s and rad/s below which the robot is at rest
  int look_frames = 5;              // still frames averaged by the look
  double phi_tolerance = 0.008;     // rad: view-angle residual tolerated without an out-and-back leg
  double read_bearing_tolerance = 0.003;  // rad: at the reading pose, turn on the image above this bearing
  double out_leg = 0.15;            // m: shortest out-and-back leg (longer for a larger residual, up to 4x)
  int max_recoveries = 3;
  double ibvs_stop_error = 0.002;   // normalised image error at which IBVS stops and reads
  bool keep_steps = true;           // fill Result::steps
  // Where the caller saw the target in the first frame (ring centre, px): picks it among several
  // landmarks in view (a tour's search chose it). None: the first landmark with a pose.
  std::optional<Eigen::Vector2d> target_hint_px;
  std::uint64_t seed = 1;           // odometry noise and image noise

  static imaging::RenderOptions default_render();
  std::string validate() const;
};

struct Step {
  double t = 0;                          // s
  std::string phase;                     // approach, settle, look, move, read, ibvs
  robot::Pose2 world_T_robot;            // ground truth
  robot::Pose2 estimate;                 // what the controller used, {L} of the target
  bool detected = false;                 // the target was detected with a pose in this frame
  double phi_sigma = 0;                  // rad, the view angle's standard deviation (the filter)
  robot::Twist2 command;                 // sent this step (reaches the wheels after the latency)
  robot::Twist2 applied;                 // acting on the wheels this step
  Eigen::Vector3d camera_world = Eigen::Vector3d::Zero();  // camera centre in {W}
  std::array<Eigen::Vector2d, 4> corners_px{};             // ground-truth corners of the target
  bool corner_outside = false;           // a corner of the target outside the image (ground truth)
};

struct Result {
  Status status = Status::Timeout;
  std::string decoded_payload;
  std::optional<Eigen::Isometry3d> last_cam_T_landmark;  // the last detected pose of the target
  Eigen::Matrix<double, 6, 6> last_covariance = Eigen::Matrix<double, 6, 6>::Zero();  // its covariance (pose stage)
  robot::Pose2 world_T_end;           // the true final pose (ground truth, for scoring)
  robot::Pose2 start_T_end_odometry;  // the final pose relative to the start as wheel odometry measured it
  robot::Pose2 goal_floor;                               // the desired pose in {L}
  robot::Pose2 goal_world;                               // and in {W}
  std::array<Eigen::Vector2d, 4> desired_corners_px{};   // the desired image's corners
  std::vector<Step> steps;
  double final_position_error_m = 0, final_heading_error_deg = 0;  // true pose against the goal
  double path_length_m = 0, straight_line_m = 0;
  int frames = 0, frames_corner_outside = 0, recoveries = 0;
  double sim_time_s = 0, wall_time_s = 0;
  double cpu_time_s = 0;  // this process's CPU time over the run (wall time includes other load)
  double time_to_decode_s = -1;  // sim time at decoding (-1: never)
  double render_wall_s = 0, detect_wall_s = 0;  // wall time spent in Imaging and in the detector
};

// ---------------------------------------------------------------- the four modules

// Transformation: products of poses between frames.
class Transformation {
 public:
  Transformation(const servo::Setup& setup, const Scene& scene) : setup_(setup), scene_(scene) {}
  // cam_T_o of landmark i for the robot at world_T_robot.
  Eigen::Isometry3d cam_T_landmark(std::size_t i, const robot::Pose2& world_T_robot) const;
  robot::Pose2 to_floor(std::size_t i, const robot::Pose2& world_T_robot) const;  // {W} -> {L_i}
  robot::Pose2 to_world(std::size_t i, const robot::Pose2& floor_T_robot) const;  // {L_i} -> {W}
  // The robot in {L_i} from a detected cam_T_o.
  robot::Pose2 from_detection(const Eigen::Isometry3d& cam_T_o) const;
  Eigen::Vector3d camera_world(const robot::Pose2& world_T_robot) const;

 private:
  const servo::Setup& setup_;
  const Scene& scene_;
};

// Imaging: the camera's image of the scene, with motion blur from the robot's twist.
class Imaging {
 public:
  Imaging(const servo::Setup& setup, const Scene& scene, const Options& options);
  // The frame at the robot's true pose, blurred by its motion, with the sensor noise of `seed`. A
  // robot at rest sees the same scene frame after frame: its exposure is rendered once and read out
  // with each frame's seed (the same image as a fresh render).
  imaging::Rendered render(const robot::Pose2& world_T_robot, const robot::Twist2& twist, std::uint64_t seed);

 private:
  const servo::Setup& setup_;
  const Options& options_;
  Transformation transform_;
  std::vector<marker::Pattern> patterns_;
  struct Still {
    robot::Pose2 world_T_robot;
    imaging::Exposure exposure;
  };
  std::optional<Still> still_;  // the last exposure rendered at rest
};

// RobotMotion: the differential drive with its odometry noise and slip, behind a command latency.
class RobotMotion {
 public:
  RobotMotion(const Options& options, const robot::Pose2& world_T_start);
  // Queues `command` and moves the robot for one frame with the command due now (limited by the drive).
  robot::Twist2 step(const robot::Twist2& command, double dt);
  const robot::Pose2& truth() const { return sim_.odom_T_base_true(); }
  const robot::Pose2& odometry() const { return sim_.odom_T_base(); }
  const robot::Twist2& current() const { return applied_; }

 private:
  robot::DiffDrive drive_;
  robot::DiffDriveSimulator sim_;
  std::deque<robot::Twist2> queue_;
  std::size_t delay_steps_;
  int substeps_;
  robot::Twist2 applied_;
};

// ControlLaw: the eye-gaze approach law or the IBVS baseline, one step.
class ControlLaw {
 public:
  explicit ControlLaw(const Options& options) : options_(options) {}
  servo::ApproachCommand eye_gaze(const robot::Pose2& floor_T_robot, const robot::Pose2& floor_T_goal,
                                  const robot::Twist2& current, double dt, double phi_sigma = 0.0) const;
  servo::IbvsCommand ibvs(const std::array<Eigen::Vector2d, 4>& corners_px, const Result& r,
                          const std::array<double, 4>& desired_depths, const robot::Twist2& current,
                          double dt) const;

 private:
  const Options& options_;
};

// ---------------------------------------------------------------- the run

// Approaches landmark `target` of `scene` from `world_T_start` (the true start pose; the controller
// only sees images and odometry). Throws qrl::Error for invalid options or a bad target index.
Result approach(const Scene& scene, std::size_t target, const robot::Pose2& world_T_start,
                const Options& options = {});

}  // namespace qrl::sim

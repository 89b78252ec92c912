// The closed-loop simulator (docs/servo.md): four modules and the run's phases.
#include "qrlandmark/sim.hpp"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <limits>

#include "qrlandmark/common.hpp"

namespace qrl::sim {

using robot::Pose2;
using robot::Twist2;
using robot::wrap_angle;
using robot::compose;
using robot::inverse;

const char* to_string(Status s) {
  switch (s) {
    case Status::Reached: return "reached";
    case Status::Lost: return "lost";
    case Status::Timeout: return "timeout";
  }
  return "?";
}

const char* to_string(Controller c) { return c == Controller::EyeGaze ? "eye-gaze" : "ibvs"; }

imaging::RenderOptions Options::default_render() {
  imaging::RenderOptions o;
  o.noise_sigma = 2.0;         // grey levels
  o.defocus_sigma_px = 0.4;
  o.min_samples_per_axis = 2;  // cheap anti-aliasing: the exact single-edge coverage does the rest
  o.max_samples_per_axis = 4;
  o.motion_samples = 2;
  return o;
}

std::string Options::validate() const {
  if (std::string w = setup.validate(); !w.empty()) return "setup." + w;
  if (std::string w = approach.validate(); !w.empty()) return "approach." + w;
  if (std::string w = ibvs.validate(); !w.empty()) return "ibvs." + w;
  if (std::string w = odometry.validate(); !w.empty()) return "odometry." + w;
  if (!(reading_distance >= 0.55 && reading_distance <= 1.6))
    return "reading_distance must be in [0.55, 1.6] m (the ring leaves the image below, the code is unreadable above)";
  if (!(frame_rate >= 1 && frame_rate <= 120)) return "frame_rate must be in [1, 120] Hz";
  if (!(latency_s >= 0 && latency_s <= 1)) return "latency_s must be in [0, 1] s";
  if (motion_substeps < 1) return "motion_substeps must be >= 1";
  if (!(exposure_s >= 0 && exposure_s < 1.0 / frame_rate)) return "exposure_s must be in [0, 1 / frame_rate)";
  if (!(max_time_s > 0)) return "max_time_s must be > 0";
  if (!(lost_after_s > 0)) return "lost_after_s must be > 0";
  if (look_frames < 1) return "look_frames must be >= 1";
  if (!(phi_tolerance > 0)) return "phi_tolerance must be > 0";
  if (!(out_leg > 0)) return "out_leg must be > 0";
  if (max_recoveries < 0) return "max_recoveries must be >= 0";
  if (std::string w = render.validate(); !w.empty()) return "render." + w;
  if (!(fusion_sigma > 0)) return "fusion_sigma must be > 0";
  if (!(read_bearing_tolerance > 0)) return "read_bearing_tolerance must be > 0";
  return {};
}

// ---------------------------------------------------------------- Transformation

Eigen::Isometry3d Transformation::cam_T_landmark(std::size_t i, const Pose2& world_T_robot) const {
  return servo::cam_T_landmark(setup_, to_floor(i, world_T_robot));
}

Pose2 Transformation::to_floor(std::size_t i, const Pose2& w) const {
  const Pose2& f = scene_.landmarks[i].world_T_floor;
  const double c = std::cos(f.yaw), s = std::sin(f.yaw), dx = w.x - f.x, dy = w.y - f.y;
  return {c * dx + s * dy, -s * dx + c * dy, wrap_angle(w.yaw - f.yaw)};
}

Pose2 Transformation::to_world(std::size_t i, const Pose2& l) const {
  const Pose2& f = scene_.landmarks[i].world_T_floor;
  const double c = std::cos(f.yaw), s = std::sin(f.yaw);
  return {f.x + c * l.x - s * l.y, f.y + s * l.x + c * l.y, wrap_angle(l.yaw + f.yaw)};
}

Pose2 Transformation::from_detection(const Eigen::Isometry3d& cam_T_o) const {
  return servo::robot_pose_from_detection(setup_, cam_T_o);
}

Eigen::Vector3d Transformation::camera_world(const Pose2& w) const {
  return w.to_isometry() * setup_.robot_T_cam.translation();
}

// ---------------------------------------------------------------- Imaging

Imaging::Imaging(const servo::Setup& setup, const Scene& scene, const Options& options)
    : setup_(setup), options_(options), transform_(setup, scene) {
  patterns_.reserve(scene.landmarks.size());
  for (const Landmark& l : scene.landmarks) patterns_.emplace_back(l.payload, setup.geometry);
}

imaging::Rendered Imaging::render(const Pose2& world_T_robot, const Twist2& twist, std::uint64_t seed) {
  std::vector<imaging::SceneLandmark> lms;
  for (std::size_t i = 0; i < patterns_.size(); ++i) lms.push_back({&patterns_[i], transform_.cam_T_landmark(i, world_T_robot)});
  imaging::RenderOptions o = options_.render;
  o.seed = seed;
  // The camera's own velocity in its optical frame from the robot's twist: v_c = R^T (v_R + w_R x t).
  const Eigen::Matrix3d Rt = setup_.robot_T_cam.linear().transpose();
  const Eigen::Vector3d w_R(0, 0, twist.omega), v_R(twist.v, 0, 0);
  const Eigen::Vector3d vc = Rt * (v_R + w_R.cross(setup_.robot_T_cam.translation())), wc = Rt * w_R;
  // At rest there is no motion blur: render the single instant.
  const bool moving = std::abs(twist.v) > 1e-9 || std::abs(twist.omega) > 1e-9;
  o.exposure_s = 0.0;
  if (moving && options_.exact_motion_blur) {
    o.exposure_s = options_.exposure_s;
    o.camera_velocity_mps = vc;
    o.camera_angular_velocity_radps = wc;
  } else if (moving) {
    // Linear blur along the image velocity of the nearest landmark centre in front of the camera:
    // (x', y') = L(x, y, Z) (v_c, w_c), L the point's interaction matrix.
    double best_z = std::numeric_limits<double>::infinity();
    Eigen::Vector2d vel = Eigen::Vector2d::Zero();
    for (const imaging::SceneLandmark& l : lms) {
      const Eigen::Vector3d p = l.cam_T_landmark.translation();
      // Landmarks in (or near) the field of view only: one beside the camera has no image to blur.
      if (p.z() <= 0.05 || p.z() >= best_z || std::abs(p.x()) > p.z() || std::abs(p.y()) > p.z()) continue;
      best_z = p.z();
      const double x = p.x() / p.z(), y = p.y() / p.z(), Z = p.z();
      Eigen::Matrix<double, 2, 6> L;
      L << -1 / Z, 0, x / Z, x * y, -(1 + x * x), y, 0, -1 / Z, y / Z, 1 + y * y, -x * y, -x;
      Eigen::Matrix<double, 6, 1> V;
      V << vc, wc;
      const Eigen::Vector2d n = L * V;
      vel = {setup_.camera.fx() * n.x(), setup_.camera.fy() * n.y()};
    }
    const double len = std::min(100.0, vel.norm() * options_.exposure_s);
    if (len > 0.05) {
      o.motion_blur_px = len;
      o.motion_blur_angle_rad = std::atan2(vel.y(), vel.x());
    }
  }
  if (moving) {
    still_.reset();
    return imaging::render(setup_.camera, lms, o);
  }
  if (!still_ || still_->world_T_robot.x != world_T_robot.x || still_->world_T_robot.y != world_T_robot.y ||
      still_->world_T_robot.yaw != world_T_robot.yaw) {
    still_ = Still{world_T_robot, imaging::expose(setup_.camera, lms, o)};
  }
  return imaging::read_out(still_->exposure, o);
}

// ---------------------------------------------------------------- RobotMotion

RobotMotion::RobotMotion(const Options& o, const Pose2& start)
    : drive_(o.approach.drive),
      sim_(drive_, o.odometry, o.seed * 7919 + 17, start),
      delay_steps_(static_cast<std::size_t>(std::lround(o.latency_s * o.frame_rate))),
      substeps_(o.motion_substeps) {}

Twist2 RobotMotion::step(const Twist2& command, double dt) {
  queue_.push_back(command);
  Twist2 due{};
  if (queue_.size() > delay_steps_) {
    due = queue_.front();
    queue_.pop_front();
  }
  applied_ = drive_.limit(due, applied_, dt);
  for (int i = 0; i < substeps_; ++i) sim_.step(applied_, dt / substeps_);
  return applied_;
}

// ---------------------------------------------------------------- ControlLaw

servo::ApproachCommand ControlLaw::eye_gaze(const Pose2& floor_T_robot, const Pose2& floor_T_goal,
                                            const Twist2& current, double dt, double phi_sigma) const {
  return servo::approach_law(options_.setup, floor_T_robot, floor_T_goal, current, dt, options_.approach, phi_sigma);
}

servo::IbvsCommand ControlLaw::ibvs(const std::array<Eigen::Vector2d, 4>& corners_px, const Result& r,
                                    const std::array<double, 4>& depths, const Twist2& current, double dt) const {
  return servo::ibvs_law(options_.setup, corners_px, r.desired_corners_px, depths, current, dt, options_.ibvs);
}

// ---------------------------------------------------------------- the run

namespace {

enum class Phase { Approach, Settle, Look, Move, Read, Ibvs };
const char* name(Phase p) {
  switch (p) {
    case Phase::Approach: return "approach";
    case Phase::Settle: return "settle";
    case Phase::Look: return "look";
    case Phase::Move: return "move";
    case Phase::Read: return "read";
    case Phase::Ibvs: return "ibvs";
  }
  return "?";
}

// The detection of the target: the landmark with a pose whose ring centre is nearest the predicted one.
const detect::Landmark* pick(const detect::Detections& d, const std::optional<Eigen::Vector2d>& predicted) {
  const detect::Landmark* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (const detect::Landmark& l : d.landmarks) {
    if (!l.pose || !l.pose->ok()) continue;
    const double dist = predicted ? (l.ring_center_px - *predicted).norm() : 0.0;
    if (dist < best_d) {
      best_d = dist;
      best = &l;
    }
  }
  // Far from the prediction (another landmark or a wrong branch): not the target.
  if (best && predicted && best_d > 80.0) return nullptr;
  return best;
}

// The detector where the prediction puts the ring: on a window of the image around it (a tracking
// window, as a camera's region of interest; the window's camera is the full camera with its
// principal point shifted, so poses are in the same optical frame and pixels shift back by the
// window's corner), and on the ring sizes near the predicted one. Falls back to the full frame and
// all sizes when there is no prediction or nothing is found where it says.
detect::Detections detect_tracked(const cv::Mat& image, const camera::Camera& cam, const detect::Options& o,
                                  const std::optional<Eigen::Vector2d>& centre, double radius_px) {
  const auto found = [](const detect::Detections& d) {
    return std::any_of(d.landmarks.begin(), d.landmarks.end(),
                       [](const detect::Landmark& l) { return l.pose && l.pose->ok(); });
  };
  if (centre && radius_px > 0) {
    // The ring's size is known too: only the pyramid levels of 0.6-1.6x the predicted outer
    // radius are searched (the semi-major axis of a tilted circle stays near f R / Z).
    detect::Options narrow = o;
    const double ring_px = radius_px * o.geometry.s(o.geometry.ring_outer_radius) / o.geometry.extent_radius();
    narrow.min_ring_radius_px = std::max(o.min_ring_radius_px, 0.6 * ring_px);
    narrow.max_ring_radius_px = std::max(narrow.min_ring_radius_px, 1.6 * ring_px);
    const double half = 1.5 * radius_px + 24.0;
    const int x0 = std::clamp(static_cast<int>(std::floor(centre->x() - half)), 0, cam.width - 1);
    const int y0 = std::clamp(static_cast<int>(std::floor(centre->y() - half)), 0, cam.height - 1);
    const int x1 = std::clamp(static_cast<int>(std::ceil(centre->x() + half)), 0, cam.width);
    const int y1 = std::clamp(static_cast<int>(std::ceil(centre->y() + half)), 0, cam.height);
    if (!cam.has_distortion() && x1 - x0 >= 32 && y1 - y0 >= 32 &&
        (x1 - x0) * (y1 - y0) < cam.width * cam.height * 3 / 4) {
      camera::Camera window = cam;
      window.width = x1 - x0;
      window.height = y1 - y0;
      window.K(0, 2) -= x0;
      window.K(1, 2) -= y0;
      window.projection.reset();
      detect::Detections d = detect::detect(image(cv::Rect(x0, y0, x1 - x0, y1 - y0)), window, narrow);
      const Eigen::Vector2d shift(x0, y0);
      for (detect::Landmark& l : d.landmarks) {
        l.ring_center_px += shift;
        l.outer.center += shift;
        l.inner.center += shift;
        for (auto& c : l.corners_px) c += shift;
      }
      if (found(d)) return d;
    } else if (detect::Detections d = detect::detect(image, cam, narrow); found(d)) {
      return d;  // close up: the landmark fills most of the image, the whole image is searched
    }
  }
  return detect::detect(image, cam, o);  // nothing predicted, or not found where predicted
}

}  // namespace

Result approach(const Scene& scene, std::size_t target, const Pose2& world_T_start, const Options& options) {
  if (std::string why = options.validate(); !why.empty()) throw Error("sim options: " + why);
  if (target >= scene.landmarks.size()) throw Error("sim: target landmark index out of range");
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  const servo::Setup& setup = options.setup;
  const double dt = 1.0 / options.frame_rate;

  // The four modules.
  const Transformation transform(setup, scene);
  Imaging imaging(setup, scene, options);
  RobotMotion motion(options, world_T_start);
  const ControlLaw law(options);

  detect::Options dop;
  dop.geometry = setup.geometry;
  dop.decode = false;  // decoding only at the reading pose
  // The photometric fit's pixel budget before session 11: the servo's final errors were the same with
  // the detector's default 4800 (eval servo, 100 starts, seed 11: 2.38 against 2.16 mm, 0.154 against
  // 0.156 deg median, 55 starts worse and 45 better; odometry and the look's edge fit limit them),
  // which cost 8-10% more wall time.
  dop.photometric_max_pixels = 1200;
  detect::Options read_options = dop;
  read_options.decode = true;

  Result res;
  Phase phase = options.controller == Controller::EyeGaze ? Phase::Approach : Phase::Ibvs;
  std::optional<Pose2> estimate;   // the target's {L} pose of the robot, as the controller knows it
  Pose2 odom_at_estimate;          // odometry when the estimate was made (dead reckoning after it)
  double last_seen = 0.0;
  double phi_var = 0.0;            // the view angle's variance (rad^2) of the estimate
  int align_frames = 0;            // frames of visual heading correction at the reading pose
  double goal_phi_var = std::numeric_limits<double>::infinity();  // phi_var when the goal was planned
  bool goal_set = false;
  std::array<double, 4> desired_depths{};
  std::vector<Pose2> look_samples;
  std::vector<Pose2> move_goals;
  std::size_t move_index = 0;
  double phase_start = 0.0, ibvs_best = 1e9, ibvs_best_t = 0.0;
  Twist2 command{};
  const Pose2 start_floor = transform.to_floor(target, world_T_start);
  Pose2 prev_world = world_T_start;

  auto set_goal = [&](const Pose2& floor_T_robot) {
    const servo::Bearing b0 = servo::landmark_bearing(setup, floor_T_robot);
    const Eigen::Vector3d c = floor_T_robot.to_isometry() * setup.robot_T_cam.translation();
    const double view = std::atan2(c.y(), c.x());
    const double phi_star =
        servo::feasible_view_angle(setup, view, b0.range, options.reading_distance, options.approach.fov);
    res.goal_floor = servo::reading_pose(setup, options.reading_distance, phi_star);
    res.goal_world = transform.to_world(target, res.goal_floor);
    const Eigen::Isometry3d cTo = servo::cam_T_landmark(setup, res.goal_floor);
    const std::array<Eigen::Vector3d, 4> P = setup.geometry.corners();
    for (int i = 0; i < 4; ++i) {
      res.desired_corners_px[i] = setup.camera.project(cTo * P[i]);
      desired_depths[i] = (cTo * P[i]).z();
    }
    goal_set = true;
  };
  auto out_pose = [&](const Pose2& goal, double extra) {  // the reading pose `extra` metres further out
    const Eigen::Vector3d c = goal.to_isometry() * setup.robot_T_cam.translation();
    return servo::reading_pose(setup, std::hypot(c.x(), c.y()) + extra, std::atan2(c.y(), c.x()));
  };
  // The out-and-back leg long enough for the view-angle residual phi: each leg moves phi by about
  // tan(B) ln((r* + L) / r*) (the reach); 70% of B as the bearing the law holds.
  auto out_leg_for = [&](double phi) {
    const double rs = options.reading_distance;
    const double B = servo::bearing_bound(setup, options.approach.fov, rs) - options.approach.gains.tracking_margin;
    const double per_leg = 2.0 * std::tan(std::max(0.01, 0.7 * B));
    return std::clamp(rs * (std::exp(std::abs(phi) / per_leg) - 1.0), options.out_leg, 4.0 * options.out_leg);
  };
  auto dead_reckoned = [&]() {
    return compose(*estimate, compose(inverse(odom_at_estimate), motion.odometry()));
  };
  auto enter = [&](Phase p, double t) {
    phase = p;
    phase_start = t;
  };
  auto plan_move = [&](const Pose2& from) {
    move_goals.clear();
    const servo::Polar s =
        servo::polar_state(setup, from, res.goal_floor, options.approach.gains, options.approach.fov);
    if (std::abs(s.phi) > options.phi_tolerance) move_goals.push_back(out_pose(res.goal_floor, out_leg_for(s.phi)));
    move_goals.push_back(res.goal_floor);
    move_index = 0;
  };

  for (int frame = 0;; ++frame) {
    const double t = frame * dt;
    if (t > options.max_time_s) {
      res.status = Status::Timeout;
      break;
    }
    // Imaging: the frame at the true pose, blurred by the motion acting now.
    const Pose2 truth = motion.truth();
    const auto tr0 = std::chrono::steady_clock::now();
    const imaging::Rendered img = imaging.render(truth, motion.current(), options.seed * 1000003 + frame);
    const auto tr1 = std::chrono::steady_clock::now();
    res.render_wall_s += std::chrono::duration<double>(tr1 - tr0).count();
    const imaging::LandmarkTruth& gt = img.truth[target];
    ++res.frames;
    if (!gt.in_view) ++res.frames_corner_outside;

    // Detection (the real detector) and the Transformation to the robot's pose in {L}.
    std::optional<Eigen::Vector2d> predicted;
    double predicted_radius = 0.0;
    if (!estimate && options.target_hint_px && frame == 0) {
      predicted = *options.target_hint_px;  // the first frame: where the caller saw the target
    } else if (estimate) {
      const Eigen::Isometry3d cTo = servo::cam_T_landmark(setup, dead_reckoned());
      if (cTo.translation().z() > 0) {
        predicted = setup.camera.project(cTo.translation());
        predicted_radius = setup.camera.fx() * setup.geometry.extent_radius() / cTo.translation().z();
      }
    }
    const bool reading = phase == Phase::Read;
    const detect::Detections det =
        detect_tracked(img.image, setup.camera, reading ? read_options : dop, predicted, predicted_radius);
    res.detect_wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - tr1).count();
    const detect::Landmark* lm = pick(det, predicted);
    std::optional<Pose2> measured;
    if (lm) {
      res.last_cam_T_landmark = lm->pose->best.cam_T_landmark;
      res.last_covariance = lm->pose->covariance;
      measured = transform.from_detection(lm->pose->best.cam_T_landmark);
      last_seen = t;
    }
    if (!goal_set) {
      // The goal from the first detection (the controller knows no more than it sees).
      if (!measured) {
        if (t > options.lost_after_s) {
          res.status = Status::Lost;
          break;
        }
      } else {
        set_goal(*measured);
      }
    }

    // ControlLaw: the phases.
    bool done = false;
    const bool at_rest = std::abs(motion.current().v) < options.settle_speed &&
                         std::abs(motion.current().omega) < options.settle_speed;
    switch (phase) {
      case Phase::Approach: {
        if (measured) {
          // The detection's variance of the view angle: the covariance's (noise), plus the planar
          // ambiguity's (far, head-on views: the other branch fits nearly as well), ratio^2 (d/2)^2
          // with d the two branches' difference in view angle.
          double var = std::max(1e-12, lm->pose->covariance(4, 4));
          if (lm->pose->alternative) {
            auto view = [&](const Eigen::Isometry3d& cTo) {
              const Eigen::Vector3d c = transform.from_detection(cTo).to_isometry() * setup.robot_T_cam.translation();
              return std::atan2(c.y(), c.x());
            };
            const double d = wrap_angle(view(lm->pose->alternative->cam_T_landmark) - view(lm->pose->best.cam_T_landmark));
            const double ratio = lm->pose->ambiguity_ratio;
            var += ratio * ratio * d * d / 4.0;
          }
          // Near-frontal views beyond ~1.1 m: the rotation error measured on rendered images
          // (docs/servo.md: mean 0.5 deg at 1.2 m, 1.6 at 1.4 m, 2.6 at 1.6 m, ~4 deg at 1.8-3 m
          // head-on, 0.1-0.4 deg at 20-40 deg) is far above the covariance's; model it.
          const Eigen::Vector3d tl = lm->pose->best.cam_T_landmark.translation();
          const Eigen::Vector3d n = lm->pose->best.cam_T_landmark.linear().col(2);
          const double obliquity = std::acos(std::clamp(-n.dot(tl.normalized()), -1.0, 1.0));
          if (obliquity < deg2rad(20)) {
            const double s_amb = 0.07 * std::clamp((tl.norm() - 1.0) / 0.8, 0.0, 1.0);
            var += s_amb * s_amb;
          }
          if (estimate) {
            // Fuse with the odometry's prediction (a scalar Kalman filter on the view angle's variance).
            const Pose2 pred = dead_reckoned();
            const double P = phi_var + options.fusion_sigma * options.fusion_sigma;
            const double w = P / (P + var);
            phi_var = (1.0 - w) * P;
            estimate = Pose2{pred.x + w * (measured->x - pred.x), pred.y + w * (measured->y - pred.y),
                             wrap_angle(pred.yaw + w * wrap_angle(measured->yaw - pred.yaw))};
          } else {
            estimate = measured;
            phi_var = var;
            goal_phi_var = var;  // the first plan (set_goal above) used this detection
          }
          odom_at_estimate = motion.odometry();
        }
        if (!estimate) break;
        // Re-plan the desired pose while the view angle firms up (far, near-frontal first poses are off by
        // degrees): each time its variance has fallen 4-fold since the last plan, with range to spare.
        if (phi_var < goal_phi_var / 4.0 && servo::landmark_bearing(setup, dead_reckoned()).range > 1.3) {
          set_goal(dead_reckoned());
          goal_phi_var = phi_var;
        }
        if (t - last_seen > options.lost_after_s) {
          res.status = Status::Lost;
          done = true;
          break;
        }
        const servo::ApproachCommand c =
            law.eye_gaze(dead_reckoned(), res.goal_floor, motion.current(), dt, std::sqrt(phi_var));
        command = c.twist;
        if (std::abs(c.state.rho) < 0.02) {
          command = {};
          enter(Phase::Settle, t);
        }
        break;
      }
      case Phase::Settle:
        command = {};
        // Rest reached and the latency's queued commands spent.
        if (at_rest && t - phase_start > options.latency_s + dt) {
          look_samples.clear();
          enter(Phase::Look, t);
        }
        break;
      case Phase::Look:
        command = {};
        if (measured) look_samples.push_back(*measured);
        if (static_cast<int>(look_samples.size()) >= options.look_frames) {
          // Average (positions, and angles about the first sample).
          Pose2 m{0, 0, 0};
          for (const Pose2& p : look_samples) {
            m.x += p.x;
            m.y += p.y;
            m.yaw += wrap_angle(p.yaw - look_samples[0].yaw);
          }
          const double n = static_cast<double>(look_samples.size());
          m = {m.x / n, m.y / n, wrap_angle(look_samples[0].yaw + m.yaw / n)};
          estimate = m;
          odom_at_estimate = motion.odometry();
          plan_move(m);
          enter(Phase::Move, t);
        } else if (t - phase_start > 2.0) {
          // Nothing seen at rest: step back along the way in (recovery).
          if (++res.recoveries > options.max_recoveries) {
            res.status = Status::Lost;
            done = true;
          }
          enter(Phase::Approach, t);
        }
        break;
      case Phase::Move: {
        // Open loop on odometry from the look's pose.
        const servo::ApproachCommand c = law.eye_gaze(dead_reckoned(), move_goals[move_index], motion.current(), dt);
        command = c.twist;
        const bool leg_done = std::abs(c.state.rho) < options.approach.stop_distance && std::abs(c.state.bearing) < 0.001;
        if (leg_done || t - phase_start > 12.0) {
          if (++move_index >= move_goals.size()) {
            command = {};
            enter(Phase::Read, t);
          } else {
            phase_start = t;
          }
        }
        break;
      }
      case Phase::Read:
        command = {};
        if (measured && options.controller == Controller::EyeGaze && align_frames < 150) {
          // The final heading closed on the image: odometry's yaw drift over the move (slip, track
          // error) leaves the landmark up to ~1 deg off the optical axis; turn in place on the
          // measured bearing, frame by frame (b' = -omega (1 + c_x / r), camera c_x ahead of the axis).
          const servo::Bearing b = servo::landmark_bearing(setup, *measured);
          if (std::abs(b.bearing) > options.read_bearing_tolerance) {
            const double cx = setup.robot_T_cam.translation().x();
            command = {0.0, options.approach.heading_gain * b.bearing / (1.0 + cx / std::max(0.1, b.range))};
            ++align_frames;
            phase_start = t;
            break;
          }
        }
        if (!at_rest || t - phase_start < options.latency_s + dt) break;
        if (lm && lm->stage == detect::Stage::Decoded) {
          // The view angle checked at the reading pose; re-move when it is off.
          const servo::Polar s = servo::polar_state(setup, *measured, res.goal_floor, options.approach.gains,
                                                    options.approach.fov);
          // (ours only: the baseline reads where IBVS stopped)
          if (options.controller == Controller::EyeGaze && std::abs(s.phi) > options.phi_tolerance &&
              res.recoveries < options.max_recoveries) {
            ++res.recoveries;
            estimate = measured;
            odom_at_estimate = motion.odometry();
            plan_move(*measured);
            enter(Phase::Move, t);
            break;
          }
          res.decoded_payload = lm->payload_text;
          res.time_to_decode_s = t;
          res.status = Status::Reached;
          done = true;
        } else if (t - phase_start > 1.0) {
          // The baseline has no recovery, and ours has spent its recoveries: the run ends undecoded
          // (status timeout: the time allowed for reading is over).
          if (options.controller == Controller::Ibvs || ++res.recoveries > options.max_recoveries) {
            res.status = Status::Timeout;
            done = true;
            break;
          }
          // Recovery: a small re-positioning (out and back) from the current pose, then a new read.
          if (measured) {
            estimate = measured;
            odom_at_estimate = motion.odometry();
          }
          if (estimate) {
            move_goals = {out_pose(res.goal_floor, options.out_leg), res.goal_floor};  // the shortest leg
            move_index = 0;
            enter(Phase::Move, t);
          }
        }
        break;
      case Phase::Ibvs: {
        if (t - last_seen > options.lost_after_s) {
          res.status = Status::Lost;
          done = true;
          break;
        }
        if (!lm) {
          command = {};
          break;
        }
        const servo::IbvsCommand c = law.ibvs(lm->corners_px, res, desired_depths, motion.current(), dt);
        command = c.twist;
        if (c.error_norm < ibvs_best * 0.98) {
          ibvs_best = c.error_norm;
          ibvs_best_t = t;
        }
        // Converged, or no progress for 2 s (the nonholonomic base cannot null the error): read.
        if (c.error_norm < options.ibvs_stop_error || t - ibvs_best_t > 2.0) {
          command = {};
          enter(Phase::Read, t);
        }
        break;
      }
    }

    if (options.keep_steps) {
      Step s;
      s.t = t;
      s.phase = name(phase);
      s.world_T_robot = truth;
      s.estimate = estimate ? dead_reckoned() : Pose2{};
      s.detected = lm != nullptr;
      s.phi_sigma = std::sqrt(phi_var);
      s.command = command;
      s.applied = motion.current();
      s.camera_world = transform.camera_world(truth);
      s.corners_px = gt.corners_px;
      s.corner_outside = !gt.in_view;
      res.steps.push_back(s);
    }
    if (done) break;

    // RobotMotion: the command reaches the wheels after the latency.
    motion.step(command, dt);
    const Pose2 now = motion.truth();
    res.path_length_m += std::hypot(now.x - prev_world.x, now.y - prev_world.y);
    prev_world = now;
    res.sim_time_s = t + dt;
  }

  res.world_T_end = motion.truth();
  res.start_T_end_odometry = compose(inverse(world_T_start), motion.odometry());
  // Errors of the true final pose against the desired pose.
  const Pose2 end_floor = transform.to_floor(target, motion.truth());
  if (goal_set) {
    res.final_position_error_m = std::hypot(end_floor.x - res.goal_floor.x, end_floor.y - res.goal_floor.y);
    res.final_heading_error_deg = std::abs(rad2deg(wrap_angle(end_floor.yaw - res.goal_floor.yaw)));
    res.straight_line_m = std::hypot(start_floor.x - res.goal_floor.x, start_floor.y - res.goal_floor.y);
  }
  res.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  res.cpu_time_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  return res;
}

}  // namespace qrl::sim

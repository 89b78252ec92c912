// Temporal filter for video input: branch choice by the predicted pose, a gate, alpha-beta smoothing.
#include <Eigen/Geometry>
#include <cmath>

#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"

namespace qrl::detect {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d log_so3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

// The pose stage's perturbation: t + dt, Exp(dtheta) R.
Eigen::Isometry3d apply(const Eigen::Isometry3d& T, const Vector6d& d) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = exp_so3(d.tail<3>()) * T.linear();
  out.translation() = T.translation() + d.head<3>();
  return out;
}

Vector6d difference(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {  // a (-) b
  Vector6d d;
  d.head<3>() = a.translation() - b.translation();
  d.tail<3>() = log_so3(a.linear() * b.linear().transpose());
  return d;
}

}  // namespace

std::string TemporalOptions::validate() const {
  if (!(alpha > 0 && alpha <= 1)) return "alpha must be in (0, 1]";
  if (!(beta >= 0 && beta < 1)) return "beta must be in [0, 1)";
  if (!(gate_translation_m > 0)) return "gate_translation_m must be > 0";
  if (!(gate_rotation_rad > 0 && gate_rotation_rad <= kPi)) return "gate_rotation_rad must be in (0, pi]";
  if (!(prior_min_alternative_probability >= 0 && prior_min_alternative_probability <= 0.5))
    return "prior_min_alternative_probability must be in [0, 0.5]";
  if (max_missed_frames < 0) return "max_missed_frames must be >= 0";
  if (switch_frames < 1) return "switch_frames must be >= 1";
  return {};
}

TemporalFilter::TemporalFilter(const TemporalOptions& options) : options_(options) {
  if (std::string why = options.validate(); !why.empty()) throw Error("temporal filter: " + why);
}

void TemporalFilter::reset() {
  tracking_ = false;
  velocity_.setZero();
  missed_ = frames_ = contradictions_ = 0;
}

std::optional<TemporalEstimate> TemporalFilter::update(const Landmark& landmark, double dt_s) {
  return update(landmark.pose && landmark.pose->ok() ? &*landmark.pose : nullptr, dt_s);
}

std::optional<TemporalEstimate> TemporalFilter::update(const pose::PoseEstimate* estimate, double dt_s) {
  if (!(dt_s > 0) || !std::isfinite(dt_s)) throw Error("temporal filter: dt must be > 0 s");
  // A missed frame: the track coasts on its velocity until it is dropped.
  if (estimate == nullptr || !estimate->ok()) {
    if (tracking_) {
      pose_ = apply(pose_, velocity_ * dt_s);
      if (++missed_ > options_.max_missed_frames) reset();
    }
    return std::nullopt;
  }

  TemporalEstimate out;
  const Eigen::Isometry3d& best = estimate->best.cam_T_landmark;
  if (tracking_) {
    const Eigen::Isometry3d predicted = apply(pose_, velocity_ * dt_s);
    // step 1: branch
    Eigen::Isometry3d measured = best;
    bool track_on_wrong_branch = false;
    if (estimate->alternative) {
      const Eigen::Isometry3d& alt = estimate->alternative->cam_T_landmark;
      if (pose::rotation_error(alt, predicted) < pose::rotation_error(best, predicted)) {
        // The image cannot tell, or it contradicts the track for fewer than switch_frames frames in a
        // row (the detector's branch evidence is overconfident at range): the prior's branch.
        const bool unsure = estimate->alternative_probability >= options_.prior_min_alternative_probability;
        contradictions_ = unsure ? 0 : contradictions_ + 1;
        if (contradictions_ >= options_.switch_frames) {
          track_on_wrong_branch = true;
        } else {
          measured = alt;
          out.took_alternative = true;
        }
      } else {
        contradictions_ = 0;
      }
    }
    // step 2: gate
    const Vector6d r = difference(measured, predicted);
    if (!track_on_wrong_branch && r.head<3>().norm() <= options_.gate_translation_m &&
        r.tail<3>().norm() <= options_.gate_rotation_rad) {
      // step 3: alpha-beta update
      pose_ = apply(predicted, options_.alpha * r);
      velocity_ += (options_.beta / dt_s) * r;
      missed_ = 0;
      ++frames_;
      out.cam_T_landmark = pose_;
      out.measured = measured;
      out.track_frames = frames_;
      return out;
    }
    out.took_alternative = false;
  }
  // A new track at the detector's own choice.
  tracking_ = true;
  pose_ = best;
  velocity_.setZero();
  missed_ = 0;
  contradictions_ = 0;
  frames_ = 1;
  out.cam_T_landmark = pose_;
  out.measured = best;
  out.new_track = true;
  out.track_frames = 1;
  return out;
}

}  // namespace qrl::detect

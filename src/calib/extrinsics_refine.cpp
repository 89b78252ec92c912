// Joint refinement of the pure-rotation extrinsics on the corners of every view (after section 3.2).
#include <Eigen/Dense>
#include <cmath>
#include <string>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::calib {
namespace {

using Vector8d = Eigen::Matrix<double, 8, 1>;

struct Params {
  Eigen::Isometry3d robot_T_cam;
  Eigen::Vector2d target_xy;
};

// robot_T_cam = (Exp(dtheta) R, t + dt), target_xy += dxy; delta = (dt, dtheta, dxy).
Params apply(const Params& p, const Vector8d& d) {
  Params q = p;
  const Eigen::Vector3d w = d.segment<3>(3);
  const double angle = w.norm();
  const Eigen::Matrix3d dR =
      angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  q.robot_T_cam.linear() = dR * p.robot_T_cam.linear();
  q.robot_T_cam.translation() = p.robot_T_cam.translation() + d.head<3>();
  q.target_xy = p.target_xy + d.tail<2>();
  return q;
}

class Problem {
 public:
  Problem(const camera::Camera& cam, std::span<const CornerView> views, double side,
          const ExtrinsicsInput& in)
      : cam_(cam), views_(views), corners_(pose::square_corners(side)), in_(in) {
    target_z_ = in.origin == RobotOrigin::kFloor ? *in.target_height : *in.target_height - *in.robot_height;
  }
  int size() const { return static_cast<int>(8 * views_.size()); }

  // Pixel residuals (projected - measured), all views stacked; false if a corner goes behind the camera.
  bool residuals(const Params& p, Eigen::VectorXd& r) const {
    r.resize(size());
    Eigen::Isometry3d robot_T_target = Eigen::Isometry3d::Identity();
    robot_T_target.linear() = in_.robot_R_target;
    robot_T_target.translation() << p.target_xy, target_z_;
    const Eigen::Isometry3d cam_T_robot = p.robot_T_cam.inverse();
    for (size_t k = 0; k < views_.size(); ++k) {
      const Eigen::Isometry3d turn(Eigen::AngleAxisd(views_[k].angle, Eigen::Vector3d::UnitZ()));
      const Eigen::Isometry3d cam_T_target = cam_T_robot * turn.inverse() * robot_T_target;
      for (size_t i = 0; i < 4; ++i) {
        const std::optional<Eigen::Vector2d> px = cam_.try_project(cam_T_target * corners_[i]);
        if (!px) return false;
        r.segment<2>(static_cast<Eigen::Index>(8 * k + 2 * i)) = *px - views_[k].corners_px[i];
      }
    }
    return r.allFinite();
  }

  // Central differences: 8 parameters, a few dozen residuals; exactness is not the bottleneck here.
  bool jacobian(const Params& p, Eigen::MatrixXd& J) const {
    J.resize(size(), 8);
    Eigen::VectorXd rp, rm;
    for (int j = 0; j < 8; ++j) {
      const double h = j < 3 || j >= 6 ? 1e-6 : 1e-7;  // m, rad
      Vector8d d = Vector8d::Zero();
      d[j] = h;
      if (!residuals(apply(p, d), rp) || !residuals(apply(p, -d), rm)) return false;
      J.col(j) = (rp - rm) / (2 * h);
    }
    return true;
  }

 private:
  const camera::Camera& cam_;
  std::span<const CornerView> views_;
  std::array<Eigen::Vector3d, 4> corners_;
  const ExtrinsicsInput& in_;
  double target_z_ = 0.0;
};

double rms(const Eigen::VectorXd& r) {
  return std::sqrt(r.squaredNorm() / (static_cast<double>(r.size()) / 2.0));
}

}  // namespace

ExtrinsicsRefinement refine_extrinsics(const camera::Camera& camera, std::span<const CornerView> views,
                                       double target_side_m, const ExtrinsicsInput& input,
                                       const ExtrinsicsResult& initial, int max_iterations) {
  if (std::string e = camera.validate(); !e.empty()) throw Error("refine_extrinsics: camera: " + e);
  if (views.size() < 2) throw Error("refine_extrinsics: needs the first view and at least one rotated view");
  if (views[0].angle != 0.0) throw Error("refine_extrinsics: views[0] must be the first image (angle 0)");
  if (!(target_side_m > 0)) throw Error("refine_extrinsics: target side must be > 0 (m)");
  if (!input.target_height || (input.origin == RobotOrigin::kTopSurface && !input.robot_height)) {
    throw Error("refine_extrinsics: the heights of the set-up are missing");
  }
  for (size_t k = 0; k < views.size(); ++k) {
    for (const Eigen::Vector2d& c : views[k].corners_px) {
      if (!c.allFinite())
        throw Error("refine_extrinsics: view " + std::to_string(k) + " has a non-finite corner");
    }
  }
  const Problem problem(camera, views, target_side_m, input);
  ExtrinsicsRefinement out;
  // Start: the closed form, and the target where the first view's pose puts it.
  const Params start{initial.robot_T_cam,
                     (initial.robot_T_cam * input.cam_T_target_before.translation()).head<2>()};
  Params p = start;
  Eigen::VectorXd r;
  if (!problem.residuals(p, r))
    throw Error("refine_extrinsics: the initial solution puts the target behind the camera");
  out.initial_rms_px = rms(r);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::MatrixXd J;
    if (!problem.jacobian(p, J)) break;
    const Eigen::Matrix<double, 8, 8> JtJ = J.transpose() * J;
    const Vector8d g = J.transpose() * r;
    bool accepted = false;
    while (lambda < 1e12) {
      Eigen::Matrix<double, 8, 8> A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12);
      const Vector8d d = A.ldlt().solve(-g);
      const Params q = apply(p, d);
      Eigen::VectorXd rq;
      if (problem.residuals(q, rq) && rq.squaredNorm() < cost) {
        const double rel = (cost - rq.squaredNorm()) / std::max(cost, 1e-300);
        p = q;
        r = rq;
        cost = rq.squaredNorm();
        lambda = std::max(lambda / 10, 1e-12);
        accepted = true;
        out.iterations = it + 1;
        if (rel < 1e-12 || d.norm() < 1e-12) out.converged = true;
        break;
      }
      lambda *= 10;
    }
    if (!accepted) {
      out.converged = true;  // no descent left: at the minimum to working precision
      break;
    }
    if (out.converged) break;
  }
  out.robot_T_cam = p.robot_T_cam;
  out.target_xy = p.target_xy;
  out.rms_px = rms(r);
  return out;
}

}  // namespace qrl::calib

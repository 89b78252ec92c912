// `qrlandmark eval extrinsics`: how the camera-to-robot calibration by pure rotation (paper 3.2)
// depends on the turning angle and on the corner noise, to tell users which angle to use.
//
// Scene (the paper's set-up with an upright landmark): the target squarely on a wall 1.2 m ahead of
// the turning axis, at the camera's height; the camera 12 cm ahead of the axis, 3 cm right, 42 cm
// up, pitched 5 deg, yawed 2 deg, rolled 1 deg; the paper's camera. Per trial: the target's 4
// corners in the first view and after one turn by the angle (split evenly about the target's
// direction, so it stays centred), Gaussian noise of sigma px on every corner, the closed form of
// calibrate_extrinsics and the refinement refine_extrinsics. Turns beyond the camera's field of view
// (+-20 deg less the target's half-width) are computed on a 1600x1200 sensor with the same
// focal length, and marked: a wider camera could make them.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>
#include <sstream>

#include "cli.hpp"
#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::cli {
namespace {
namespace fs = std::filesystem;
namespace cb = qrl::calib;

struct Flags {
  std::string output = "eval_extrinsics";
  int trials = 200;
  std::uint64_t seed = 1;
};

Eigen::Isometry3d rz_iso(double a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

Eigen::Isometry3d true_robot_T_cam() {
  Eigen::Matrix3d forward;
  forward << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg2rad(2), Eigen::Vector3d::UnitZ()) *
               Eigen::AngleAxisd(deg2rad(5), Eigen::Vector3d::UnitY()) *
               Eigen::AngleAxisd(deg2rad(1), Eigen::Vector3d::UnitX()) * forward;
  T.translation() << 0.12, -0.03, 0.42;
  return T;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : v[v.size() / 2];
}
double p95(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : v[std::min(v.size() - 1, static_cast<std::size_t>(0.95 * v.size()))];
}

void run(const Flags& f) {
  // The paper's camera, on a 1600x1200 sensor (same pixels and focal length about the centre), so
  // that turns beyond its +-20 deg still see the target; "in view" says whether the paper's 640x480
  // would.
  const camera::Camera paper = camera::paper_camera();
  camera::Camera cam = paper;
  cam.width = 1600;
  cam.height = 1200;
  cam.K(0, 2) = 799.5;
  cam.K(1, 2) = 599.5;
  const Eigen::Isometry3d robot_T_cam = true_robot_T_cam();
  const double side = 0.143, H_o = 0.42;
  const std::vector<double> angles = {5, 10, 15, 20, 25, 30, 40, 50, 60};
  const std::vector<double> sigmas = {0.1, 0.3, 0.5, 1.0};
  std::mt19937_64 rng(f.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::ostringstream csv, md;
  csv << "angle_deg,sigma_px,in_view,trials,closed_t_med_mm,closed_t_p95_mm,closed_r_med_deg,closed_r_p95_deg,"
         "refined_t_med_mm,refined_t_p95_mm,refined_r_med_deg,refined_r_p95_deg,xy_noise_gain\n";
  md << "| turn (deg) | sigma (px) | in view | closed form t median / p95 (mm) | closed form r median / p95 (deg) "
        "| refined t median / p95 (mm) | refined r median / p95 (deg) | x-y noise gain |\n|---|---|---|---|---|---|---|---|\n";
  for (double sigma : sigmas) {
    for (double a_deg : angles) {
      const double a = deg2rad(a_deg);
      // The target straight ahead of the turn's midpoint: at -a/2 before, +a/2 after, seen from the robot.
      Eigen::Isometry3d robot_T_target = Eigen::Isometry3d::Identity();
      robot_T_target.linear() = Eigen::AngleAxisd(a / 2, Eigen::Vector3d::UnitZ()) * cb::upright_landmark_robot_R_target();
      robot_T_target.translation() = Eigen::AngleAxisd(a / 2, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(1.2, 0, H_o);
      const auto cam_T_target = [&](double theta) { return robot_T_cam.inverse() * rz_iso(theta).inverse() * robot_T_target; };
      bool in_view = true;
      std::vector<double> ct, cr, rt, rr;
      double gain = 0;
      for (int k = 0; k < f.trials; ++k) {
        std::array<std::array<Eigen::Vector2d, 4>, 2> corners;
        for (int v = 0; v < 2; ++v) {
          const Eigen::Isometry3d T = cam_T_target(v == 0 ? 0.0 : a);
          const auto P = pose::square_corners(side);
          for (int i = 0; i < 4; ++i) {
            const Eigen::Vector2d px = cam.project(T * P[static_cast<std::size_t>(i)]);
            const Eigen::Vector2d px_paper = px - Eigen::Vector2d(cam.cx() - paper.cx(), cam.cy() - paper.cy());
            if (k == 0 && !paper.is_inside(px_paper, 0.0)) in_view = false;
            corners[static_cast<std::size_t>(v)][static_cast<std::size_t>(i)] = px + sigma * Eigen::Vector2d(gauss(rng), gauss(rng));
          }
        }
        cb::ExtrinsicsInput in;
        in.robot_R_target = robot_T_target.linear();
        in.target_height = H_o;
        const cb::TargetPose b = cb::cam_T_target_from_corners(cam, corners[0], side, sigma);
        const cb::TargetPose c = cb::cam_T_target_from_corners(cam, corners[1], side, sigma);
        if (!b.ok() || !c.ok()) {
          if (k == 0) warn("turn " + std::to_string(a_deg) + " deg: " + (b.ok() ? c.failure : b.failure));
          continue;
        }
        in.cam_T_target_before = b.cam_T_target;
        in.after.push_back({a, c.cam_T_target});
        const cb::ExtrinsicsResult r = cb::calibrate_extrinsics(in);
        gain = r.xy_noise_gain;
        const std::vector<cb::CornerView> views = {{0.0, corners[0]}, {a, corners[1]}};
        const cb::ExtrinsicsRefinement ref = cb::refine_extrinsics(cam, views, side, in, r);
        ct.push_back((r.robot_T_cam.translation() - robot_T_cam.translation()).norm() * 1e3);
        cr.push_back(rad2deg(pose::rotation_error(r.robot_T_cam, robot_T_cam)));
        rt.push_back((ref.robot_T_cam.translation() - robot_T_cam.translation()).norm() * 1e3);
        rr.push_back(rad2deg(pose::rotation_error(ref.robot_T_cam, robot_T_cam)));
      }
      char line[512];
      std::snprintf(line, sizeof line, "%g,%g,%d,%zu,%.3f,%.3f,%.4f,%.4f,%.3f,%.3f,%.4f,%.4f,%.3f\n", a_deg, sigma,
                    in_view ? 1 : 0, ct.size(), median(ct), p95(ct), median(cr), p95(cr), median(rt), p95(rt),
                    median(rr), p95(rr), gain);
      csv << line;
      std::snprintf(line, sizeof line, "| %g | %g | %s | %.1f / %.1f | %.3f / %.3f | %.1f / %.1f | %.3f / %.3f | %.2f |\n",
                    a_deg, sigma, in_view ? "yes" : "no", median(ct), p95(ct), median(cr), p95(cr), median(rt), p95(rt),
                    median(rr), p95(rr), gain);
      md << line;
    }
  }
  std::error_code ec;
  fs::create_directories(f.output, ec);
  if (ec) throw Error("cannot create '" + f.output + "': " + ec.message());
  write_file_atomic(fs::path(f.output) / "extrinsics.csv", csv.str());
  write_file_atomic(fs::path(f.output) / "extrinsics.md", md.str());
  std::cout << md.str() << "wrote " << (fs::path(f.output) / "extrinsics.csv").string() << " "
            << (fs::path(f.output) / "extrinsics.md").string() << "\n";
}

const Registrar registrar(72, [](CLI::App& root) {
  CLI::App& eval = group(root, "eval", "Evaluations writing CSV");
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = eval.add_subcommand(
      "extrinsics", "Camera-to-robot calibration by pure rotation: error against the turn angle and the corner noise");
  cmd->add_option("-o,--output", f->output, "Output folder (created if missing)")->capture_default_str();
  cmd->add_option("--trials", f->trials, "Trials per cell")->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--seed", f->seed, "Seed of the noise")->capture_default_str();
  cmd->callback([f] { run(*f); });
});

}  // namespace
}  // namespace qrl::cli

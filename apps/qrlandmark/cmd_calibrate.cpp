// `qrlandmark calibrate intrinsics|extrinsics`: camera calibration (paper 3.2, docs/calibration.md).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/calib.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/marker.hpp"

namespace {

namespace fs = std::filesystem;
using qrl::UsageError;

std::string fmt(const char* format, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, a);
  return buf;
}

double parse_number(const std::string& option, const std::string& text) {
  double v = 0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end || !std::isfinite(v)) {
    throw UsageError(option + ": '" + text + "' is not a number");
  }
  return v;
}

// "COLSxROWS" inner corners, e.g. 7x7 or 9x6.
qrl::calib::Chessboard parse_chessboard(const std::string& spec, double square) {
  const size_t x = spec.find_first_of("xX");
  auto parse_int = [&](const std::string& s) {
    int v = 0;
    auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty()) {
      throw UsageError("--chessboard: '" + spec + "' is not COLSxROWS (inner corners, e.g. 7x7)");
    }
    return v;
  };
  if (x == std::string::npos)
    throw UsageError("--chessboard: '" + spec + "' is not COLSxROWS (inner corners, e.g. 7x7)");
  qrl::calib::Chessboard b{parse_int(spec.substr(0, x)), parse_int(spec.substr(x + 1)), square};
  if (std::string e = b.validate(); !e.empty()) throw UsageError("--chessboard/--square: " + e);
  return b;
}

// "u1,v1,u2,v2,u3,v3,u4,v4": the target's corners P1..P4 in pixels.
std::array<Eigen::Vector2d, 4> parse_corners(const std::string& option, const std::string& text) {
  std::vector<double> v;
  size_t start = 0;
  while (true) {
    const size_t comma = text.find(',', start);
    v.push_back(parse_number(
        option, text.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (v.size() != 8) {
    throw UsageError(option + ": expected 8 numbers u1,v1,...,u4,v4 (the corners P1..P4 in pixels), found " +
                     std::to_string(v.size()));
  }
  std::array<Eigen::Vector2d, 4> c;
  for (size_t i = 0; i < 4; ++i) c[i] = {v[2 * i], v[2 * i + 1]};
  return c;
}

// ------------------------------------------------------------------------------------ intrinsics

struct IntrinsicsFlags {
  std::string chessboard;
  double square = 0;
  std::vector<std::string> images;
  std::string output;
  std::string name = "camera";
  int subpix_win = 11;
  int min_views = 3;
};

void run_intrinsics(const IntrinsicsFlags& f) {
  const qrl::calib::Chessboard board = parse_chessboard(f.chessboard, f.square);
  qrl::calib::IntrinsicsOptions opt;
  opt.subpix_win_size = f.subpix_win;
  opt.min_views = f.min_views;
  opt.camera_name = f.name;
  if (std::string e = opt.validate(); !e.empty()) throw UsageError(e);
  if (f.images.empty()) throw UsageError("no images given");
  const std::vector<fs::path> paths(f.images.begin(), f.images.end());
  const qrl::calib::IntrinsicsResult r = qrl::calib::calibrate_intrinsics(paths, board, opt);

  std::cout << "view  board  rms_px  image\n";
  for (size_t i = 0; i < r.views.size(); ++i) {
    const auto& v = r.views[i];
    std::printf("%4zu  %-5s  %6s  %s\n", i + 1, v.board_found ? "yes" : "NO",
                v.board_found && r.ok() ? fmt("%.4f", v.rms_px).c_str() : "-", v.name.c_str());
  }
  if (r.views_without_board.empty()) {
    std::cout << "views without a board: none\n";
  } else {
    std::cout << "views without a board (" << r.views_without_board.size() << "):";
    for (const std::string& n : r.views_without_board) std::cout << " " << n;
    std::cout << "\n";
  }
  std::cout << std::flush;
  if (!r.ok()) throw qrl::Error("calibration refused: " + r.failure);

  const qrl::camera::Camera& c = r.camera;
  const auto& sd = r.intrinsics_std;
  std::printf("RMS reprojection error: %.4f px (%d views, %d corners)\n", r.rms_px, r.used_views,
              r.used_views * board.cols * board.rows);
  std::printf("image %dx%d  fx %.2f (+-%.2f)  fy %.2f (+-%.2f)  cx %.2f (+-%.2f)  cy %.2f (+-%.2f) px\n",
              c.width, c.height, c.fx(), sd[0], c.fy(), sd[1], c.cx(), sd[2], c.cy(), sd[3]);
  std::printf("plumb_bob  k1 %.5f  k2 %.5f  p1 %.5f  p2 %.5f  k3 %.5f\n", c.dist[0], c.dist[1], c.dist[2],
              c.dist[3], c.dist[4]);
  qrl::camera::write_camera_info(c, f.output);
  std::cout << "wrote " << f.output << "\n";
}

// ------------------------------------------------------------------------------------ extrinsics

struct ExtrinsicsFlags {
  std::string camera;
  std::string before;
  std::vector<std::string> after;
  std::vector<double> angles_deg;
  std::string corners_before;
  std::vector<std::string> corners_after;
  std::optional<double> target_height, robot_height;
  std::string origin = "floor";
  std::string target = "paper";
  double target_side = 0.143;
  double corner_sigma = 0.5;
  bool no_refine = false;
  std::string output;
};

// One image of the target: the image file (checked against the camera, and later the input of the
// detector) and/or the target's corners given by hand.
struct ViewSpec {
  std::string label;  // "before", "after #2", for messages
  std::optional<fs::path> image;
  std::optional<std::array<Eigen::Vector2d, 4>> corners;
  cv::Mat gray;           // the image, read once (load_image) for the size check and the detector
  bool detected = false;  // corners and pose from the detector (which also fits the ring)
};

// The per-image measurement cam_T_target(image): from the target's 4 corner pixels, given by hand or,
// for an image without them, found by the landmark detector (the landmark's frame is the target; its
// corners are the projections of the detector's pose, which also fits the ring). A plain black
// rectangle (the paper's target) needs its corners given by hand.
qrl::calib::TargetPose measure_view(const qrl::camera::Camera& cam, ViewSpec& v, double side, double sigma) {
  if (!v.corners) {
    if (!v.image) {
      throw UsageError(v.label + ": give an image or the target's corners (" +
                       (v.label == "before" ? std::string("--corners-before") : std::string("--corners-after")) +
                       " u1,v1,...,u4,v4)");
    }
    qrl::detect::Options opt;
    opt.geometry.scale = side / qrl::marker::Geometry{}.frame_side;
    opt.decode = false;
    if (std::string why = opt.validate(); !why.empty()) throw UsageError("--target-side: " + why);
    const qrl::detect::Detections d = qrl::detect::detect(v.gray, cam, opt);
    std::vector<const qrl::detect::Landmark*> framed;
    for (const auto& lm : d.landmarks)
      if (lm.stage != qrl::detect::Stage::Rings && lm.pose) framed.push_back(&lm);
    if (framed.empty()) {
      throw qrl::Error(v.label + ": no landmark frame found in '" + v.image->string() +
                       "' (give the target's corners by hand if it is not a qrlandmark landmark)");
    }
    if (framed.size() > 1) {
      throw qrl::Error(v.label + ": " + std::to_string(framed.size()) + " landmarks in '" + v.image->string() +
                       "'; the target must be the only one (or give its corners by hand)");
    }
    v.corners = framed[0]->corners_px;
    v.detected = true;
    qrl::calib::TargetPose p;
    p.cam_T_target = framed[0]->pose->best.cam_T_landmark;
    p.rms_px = framed[0]->pose->best.rms_error_px;
    p.ambiguous = framed[0]->ambiguous;
    return p;
  }
  return qrl::calib::cam_T_target_from_corners(cam, *v.corners, side, sigma);
}

// Reads the view's image (grey) and checks its size against the camera.
void load_image(const qrl::camera::Camera& cam, const std::string& camera_arg, ViewSpec& v) {
  const fs::path& image = *v.image;
  std::error_code ec;
  if (!fs::is_regular_file(image, ec))
    throw qrl::Error("cannot read image '" + image.string() + "': no such file");
  const cv::Mat m = qrl::camera::read_image(image, cv::IMREAD_GRAYSCALE);
  v.gray = m;
  if (m.cols != cam.width || m.rows != cam.height) {
    throw qrl::Error("image '" + image.string() + "' is " + std::to_string(m.cols) + "x" +
                     std::to_string(m.rows) + " but the camera '" + camera_arg + "' is calibrated for " +
                     std::to_string(cam.width) + "x" + std::to_string(cam.height));
  }
}

void run_extrinsics(const ExtrinsicsFlags& f) {
  namespace cb = qrl::calib;
  // Step 1: the options alone (before reading any file).
  const size_t n_after = std::max(f.after.size(), f.corners_after.size());
  if (n_after == 0)
    throw UsageError("give at least one view after a rotation: --after IMG and/or --corners-after");
  if (!f.after.empty() && !f.corners_after.empty() && f.after.size() != f.corners_after.size()) {
    throw UsageError(std::to_string(f.after.size()) + " --after images but " +
                     std::to_string(f.corners_after.size()) +
                     " --corners-after: give one of each per rotated view");
  }
  if (f.angles_deg.size() != n_after) {
    throw UsageError(std::to_string(n_after) + " rotated views but " + std::to_string(f.angles_deg.size()) +
                     " --angle values: give one --angle (degrees) per rotated view, in the same order");
  }
  if (f.before.empty() && f.corners_before.empty())
    throw UsageError("give the first view: --before IMG and/or --corners-before");
  if (f.origin != "floor" && f.origin != "top")
    throw UsageError("--origin: '" + f.origin + "' is not floor or top");
  if (f.target != "paper" && f.target != "upright")
    throw UsageError("--target: '" + f.target + "' is not paper or upright");
  if (!(f.target_side > 0)) throw UsageError("--target-side must be > 0 (m)");
  if (!(f.corner_sigma > 0)) throw UsageError("--corner-sigma must be > 0 (px)");

  cb::ExtrinsicsInput in;
  in.robot_R_target =
      f.target == "paper" ? cb::paper_robot_R_target() : cb::upright_landmark_robot_R_target();
  in.target_height = f.target_height;
  in.robot_height = f.robot_height;
  in.origin = f.origin == "floor" ? cb::RobotOrigin::kFloor : cb::RobotOrigin::kTopSurface;
  {
    // Same checks as the calibration itself, on placeholder poses: angle 0, heights.
    cb::ExtrinsicsInput probe = in;
    probe.cam_T_target_before.translation() << 0, 0, 1;
    for (double a : f.angles_deg) probe.after.push_back({qrl::deg2rad(a), probe.cam_T_target_before});
    if (std::string e = probe.validate(); !e.empty()) throw UsageError(e);
  }
  std::vector<ViewSpec> views(n_after + 1);
  views[0].label = "before";
  if (!f.before.empty()) views[0].image = f.before;
  if (!f.corners_before.empty()) views[0].corners = parse_corners("--corners-before", f.corners_before);
  for (size_t k = 0; k < n_after; ++k) {
    ViewSpec& v = views[k + 1];
    v.label = "after #" + std::to_string(k + 1);
    if (k < f.after.size()) v.image = f.after[k];
    if (k < f.corners_after.size()) {
      v.corners = parse_corners("--corners-after #" + std::to_string(k + 1), f.corners_after[k]);
    }
  }

  // Step 2: the camera and the images.
  const qrl::camera::Camera cam = qrl::cli::camera_flag("--camera", f.camera);
  for (ViewSpec& v : views) {
    if (v.image) load_image(cam, f.camera, v);
  }

  // Step 3: the target's pose in every view.
  std::vector<cb::TargetPose> poses;
  std::cout << "view       angle_deg  rms_px  distance_m\n";
  for (size_t i = 0; i < views.size(); ++i) {
    const cb::TargetPose p = measure_view(cam, views[i], f.target_side, f.corner_sigma);
    if (!p.ok()) throw qrl::Error(views[i].label + ": " + p.failure);
    if (p.ambiguous) {
      qrl::cli::warn(views[i].label +
                     ": the target's pose is ambiguous (planar ambiguity): its tilt may be wrong; "
                     "take the image closer or at an angle");
    }
    std::printf("%-9s  %9.3f  %6.3f  %10.4f\n", views[i].label.c_str(), i == 0 ? 0.0 : f.angles_deg[i - 1],
                p.rms_px, p.cam_T_target.translation().norm());
    poses.push_back(p);
  }
  in.cam_T_target_before = poses[0].cam_T_target;
  for (size_t k = 0; k < n_after; ++k)
    in.after.push_back({qrl::deg2rad(f.angles_deg[k]), poses[k + 1].cam_T_target});

  // Step 4: the calibration.
  const cb::ExtrinsicsResult r = cb::calibrate_extrinsics(in);
  const Eigen::Vector3d t = r.robot_T_cam.translation();
  const Eigen::Vector3d rpy = cb::rpy_from_rotation(r.robot_T_cam.linear());
  std::printf("robot_T_cam (robot frame origin: %s)\n", f.origin == "floor" ? "floor" : "top surface");
  std::printf("  xyz %.4f %.4f %.4f m   rpy %.3f %.3f %.3f deg\n", t.x(), t.y(), t.z(), qrl::rad2deg(rpy.x()),
              qrl::rad2deg(rpy.y()), qrl::rad2deg(rpy.z()));
  std::printf("  camera height above the floor %.4f m", r.camera_height_above_floor);
  if (r.camera_height_above_top) std::printf(", above the robot's top %.4f m", *r.camera_height_above_top);
  std::printf("\n");
  double worst_rot = 0, worst_xy = 0;
  for (double e : r.rotation_residuals) worst_rot = std::max(worst_rot, e);
  for (const Eigen::Vector2d& e : r.xy_residuals) worst_xy = std::max(worst_xy, e.norm());
  std::printf("  residuals: rotation max %.3f deg, x-y max %.4f m, z spread %.4f m; x-y noise gain %.2f\n",
              qrl::rad2deg(worst_rot), worst_xy, r.z_spread, r.xy_noise_gain);
  std::cout << "  urdf: " << cb::urdf_origin(r.robot_T_cam) << "\n";

  // Step 5: the joint refinement on every view's corners (separate step; --no-refine skips it). Not
  // for views the detector measured: its poses also fit the ring's hundreds of edge points, and a
  // corners-only fit of them is worse (tests/calib/extrinsics_e2e_test.cpp: 2.9 mm against 0.15 mm).
  const bool detected = std::any_of(views.begin(), views.end(), [](const ViewSpec& v) { return v.detected; });
  if (detected && !f.no_refine) std::cout << "refinement skipped: the detector's poses use the ring as well as the corners\n";
  if (f.no_refine || detected) {
    cb::write_extrinsics(f.output, r, in);
  } else {
    std::vector<cb::CornerView> cv;
    for (size_t i = 0; i < views.size(); ++i)
      cv.push_back({i == 0 ? 0.0 : qrl::deg2rad(f.angles_deg[i - 1]), *views[i].corners});
    const cb::ExtrinsicsRefinement ref = cb::refine_extrinsics(cam, cv, f.target_side, in, r);
    const Eigen::Vector3d rt = ref.robot_T_cam.translation();
    const Eigen::Vector3d rr = cb::rpy_from_rotation(ref.robot_T_cam.linear());
    std::printf("refined on all corners: rms %.3f px (closed form %.3f px), %d iterations%s\n", ref.rms_px,
                ref.initial_rms_px, ref.iterations, ref.converged ? "" : " (not converged)");
    std::printf("  xyz %.4f %.4f %.4f m   rpy %.3f %.3f %.3f deg\n", rt.x(), rt.y(), rt.z(),
                qrl::rad2deg(rr.x()), qrl::rad2deg(rr.y()), qrl::rad2deg(rr.z()));
    std::cout << "  urdf: " << cb::urdf_origin(ref.robot_T_cam) << "\n";
    cb::write_extrinsics(f.output, r, in, &ref);
  }
  std::cout << "wrote " << f.output << "\n";
}

const qrl::cli::Registrar registrar(50, [](CLI::App& root) {
  CLI::App& calibrate = qrl::cli::group(root, "calibrate", "Camera calibration");

  auto fi = std::make_shared<IntrinsicsFlags>();
  CLI::App* intr = calibrate.add_subcommand(
      "intrinsics", "Intrinsics by Zhang's method from chessboard photographs; writes ROS camera_info YAML");
  intr->add_option("--chessboard", fi->chessboard, "Inner corners COLSxROWS, e.g. 7x7")->required();
  intr->add_option("--square", fi->square, "Square side (m), e.g. 0.0195")->required();
  intr->add_option("images", fi->images, "Chessboard images (all the same size)")->required();
  intr->add_option("--output,-o", fi->output, "camera_info YAML to write")->required();
  intr->add_option("--name", fi->name, "camera_name in the YAML")->capture_default_str();
  intr->add_option("--subpix-win", fi->subpix_win,
                   "cv::cornerSubPix winSize (half side, px: the window is 2w+1 wide)")
      ->capture_default_str();
  intr->add_option("--min-views", fi->min_views, "Refuse fewer usable views than this (>= 3)")
      ->capture_default_str();
  intr->callback([fi] { run_intrinsics(*fi); });

  auto fe = std::make_shared<ExtrinsicsFlags>();
  CLI::App* ext = calibrate.add_subcommand("extrinsics",
                                           "Camera pose on the robot by pure rotation in front of a wall "
                                           "target (paper 3.2); writes robot_T_cam YAML");
  ext->add_option("--camera", fe->camera, "camera_info YAML, or 'paper'")->required();
  ext->add_option("--before", fe->before, "Image before the rotation");
  ext->add_option("--after", fe->after, "Image after a rotation (repeatable; one --angle each)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  ext->add_option("--angle", fe->angles_deg,
                  "Rotation of the robot about its z axis since the first image, degrees, counter-clockwise "
                  "seen from above (repeatable, one per rotated view)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  ext->add_option("--corners-before", fe->corners_before,
                  "Target corners P1..P4 in the first image: u1,v1,u2,v2,u3,v3,u4,v4 (px)");
  ext->add_option("--corners-after", fe->corners_after,
                  "Target corners P1..P4 in a rotated image (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  ext->add_option("--target-height", fe->target_height,
                  "H_o: height of the target's origin above the floor (m)");
  ext->add_option("--robot-height", fe->robot_height,
                  "H_R: height of the robot's top surface above the floor (m); required with --origin top");
  ext->add_option("--origin", fe->origin,
                  "Robot frame origin: floor (under the rotation axis) or top (surface)")
      ->capture_default_str();
  ext->add_option(
         "--target", fe->target,
         "Target orientation on the wall: paper (X_o down, the paper's RR_o) or upright (a qrlandmark "
         "landmark, x_o up)")
      ->capture_default_str();
  ext->add_option("--target-side", fe->target_side, "Side of the target's square (m)")->capture_default_str();
  ext->add_option("--corner-sigma", fe->corner_sigma, "Corner noise (px), for the pose's ambiguity test")
      ->capture_default_str();
  ext->add_flag("--no-refine", fe->no_refine,
                "Keep the paper's closed form; skip the joint refinement on every view's corners");
  ext->add_option("--output,-o", fe->output, "Extrinsics YAML to write")->required();
  ext->callback([fe] { run_extrinsics(*fe); });
});

}  // namespace

// `qrlandmark render`: a camera image of one landmark (docs/imaging.md) with its ground truth.
//
// Writes the PNG and, next to it, a JSON file (same name, .json) with the camera, cam_T_landmark, the
// frame corners P1..P4 and the ring centre in pixels (distorted, pixel centres at integers).
// Exit codes: 0 written; 1 runtime failure (unreadable camera, background or payload file, a payload
// file that does not parse, a failed write); 2 usage error (a bad option value, a --payload that
// does not parse).
#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"

namespace {

namespace fs = std::filesystem;
using qrl::UsageError;
namespace im = qrl::imaging;

struct Flags {
  std::string payload, payload_file;
  double scale = 1.0;
  std::string ring_colour = "black";
  std::string camera = "paper";
  std::vector<double> view, pose, offset, motion, gradient;
  double blur = 0, noise = 0, shot = 0, gamma = 1, exposure = 1, vignette = 0;
  int optics_supersampling = 1;
  int jpeg = 0;
  std::string background = "flat";
  double background_level = 128;
  std::uint64_t seed = 0;
  bool color = false;
  std::string output;
  CLI::Option* seed_opt = nullptr;
};

void need_count(const std::vector<double>& v, const char* flag, std::initializer_list<std::size_t> counts,
                const char* form) {
  for (std::size_t c : counts) {
    if (v.size() == c) {
      for (double x : v) {
        if (!std::isfinite(x)) throw UsageError(std::string(flag) + ": values must be finite numbers");
      }
      return;
    }
  }
  throw UsageError(std::string(flag) + ": expected " + form + ", got " + std::to_string(v.size()) +
                   " value(s)");
}

// RenderOptions::validate names a field; the user knows the flag.
std::string flag_of(const std::string& why) {
  static const std::pair<const char*, const char*> kFlags[] = {{"noise_sigma", "--noise"},
                                                               {"shot_noise", "--shot-noise"},
                                                               {"gamma", "--gamma"},
                                                               {"exposure_gain", "--exposure"},
                                                               {"defocus_sigma_px", "--blur"},
                                                               {"motion_blur", "--motion-blur"},
                                                               {"optics_supersampling", "--optics-supersampling"},
                                                               {"jpeg_quality", "--jpeg"},
                                                               {"vignette", "--vignette"},
                                                               {"illumination_gradient", "--gradient"},
                                                               {"background_level", "--background-level"}};
  for (const auto& [field, flag] : kFlags) {
    if (why.find(field) != std::string::npos) return flag;
  }
  return "option";
}

nlohmann::json matrix_rows(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json point(const Eigen::Vector2d& p) { return nlohmann::json::array({p.x(), p.y()}); }

void run(const Flags& f) {
  // 1. Every option is checked before anything is rendered or written.
  fs::path out = f.output;
  std::string ext = out.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".png") throw UsageError("--output '" + f.output + "': the image is written as PNG (.png)");
  const fs::path json_path = fs::path(out).replace_extension(".json");

  std::string text;
  if (!f.payload_file.empty()) {
    text = qrl::read_file(f.payload_file);
    if (text.size() >= 2 && text.compare(text.size() - 2, 2, "\r\n") == 0) {
      text.resize(text.size() - 2);
    } else if (!text.empty() && text.back() == '\n') {
      text.pop_back();
    }
    const auto parsed = qrl::payload::parse(text);
    if (!parsed) throw qrl::Error("payload file '" + f.payload_file + "': " + parsed.error.to_string());
  } else {
    text = f.payload;
    const auto parsed = qrl::payload::parse(text);
    if (!parsed) throw UsageError("--payload: " + parsed.error.to_string());
  }

  qrl::marker::Geometry geometry;
  geometry.scale = f.scale;
  if (const std::string why = geometry.validate(); !why.empty()) throw UsageError("--scale: " + why);
  const qrl::marker::Rgb colour = qrl::marker::parse_colour(f.ring_colour);

  const qrl::camera::Camera cam = qrl::cli::camera_flag("--camera", f.camera);

  Eigen::Isometry3d cam_T_o;
  if (!f.view.empty() == !f.pose.empty()) throw UsageError("give exactly one of --view and --pose");
  if (!f.offset.empty() && f.view.empty()) throw UsageError("--offset applies to --view only");
  if (!f.view.empty()) {
    need_count(f.view, "--view", {2, 4}, "DIST,YAW_DEG[,PITCH_DEG,ROLL_DEG]");
    if (!(f.view[0] > 0)) throw UsageError("--view: the distance must be > 0 m");
    Eigen::Vector2d offset = Eigen::Vector2d::Zero();
    if (!f.offset.empty()) {
      need_count(f.offset, "--offset", {2}, "DU,DV (pixels)");
      offset = {f.offset[0], f.offset[1]};
    }
    const double pitch = f.view.size() == 4 ? f.view[2] : 0.0, roll = f.view.size() == 4 ? f.view[3] : 0.0;
    cam_T_o = im::view_pose(f.view[0], qrl::deg2rad(f.view[1]), qrl::deg2rad(pitch), qrl::deg2rad(roll),
                            offset, &cam);
  } else {
    need_count(f.pose, "--pose", {6}, "TX,TY,TZ,RX,RY,RZ (metres, rotation vector in radians)");
    const Eigen::Vector3d rv(f.pose[3], f.pose[4], f.pose[5]);
    cam_T_o = Eigen::Isometry3d::Identity();
    if (rv.norm() > 0) cam_T_o.linear() = Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix();
    cam_T_o.translation() = Eigen::Vector3d(f.pose[0], f.pose[1], f.pose[2]);
  }

  im::RenderOptions o;
  o.color = f.color;
  o.defocus_sigma_px = f.blur;
  o.optics_supersampling = f.optics_supersampling;
  if (!f.motion.empty()) {
    need_count(f.motion, "--motion-blur", {2}, "LENGTH_PX,ANGLE_DEG");
    o.motion_blur_px = f.motion[0];
    o.motion_blur_angle_rad = qrl::deg2rad(f.motion[1]);
  }
  o.noise_sigma = f.noise;
  o.shot_noise = f.shot;
  o.gamma = f.gamma;
  o.exposure_gain = f.exposure;
  o.vignette = f.vignette;
  if (!f.gradient.empty()) {
    need_count(f.gradient, "--gradient", {1, 2}, "GX[,GY]");
    o.illumination_gradient = {f.gradient[0], f.gradient.size() == 2 ? f.gradient[1] : 0.0};
  }
  o.jpeg_quality = f.jpeg;
  o.background_level = f.background_level;
  o.seed = f.seed;
  o.clutter_seed = f.seed_opt->count() > 0 ? f.seed : o.clutter_seed;
  if (f.background == "flat") {
    o.background = im::Background::Flat;
  } else if (f.background == "clutter") {
    o.background = im::Background::Clutter;
  } else {
    if (!fs::is_regular_file(f.background)) {
      throw UsageError("--background '" + f.background +
                       "': neither flat, clutter nor an existing image file");
    }
    o.background = im::Background::Image;
    o.background_image = qrl::camera::read_image(f.background, f.color ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  }
  if (const std::string why = o.validate(); !why.empty()) throw UsageError(flag_of(why) + ": " + why);

  // 2. Render.
  const qrl::marker::Pattern pattern(text, geometry, colour);  // qrl::Error when the payload is too large
  const im::Rendered r = im::render(cam, {&pattern, cam_T_o}, o);
  const im::LandmarkTruth& t = r.truth[0];

  // 3. Write the image, then the ground truth, each atomically.
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", r.image, png)) throw qrl::Error("cannot encode the image as PNG");
  qrl::write_file_atomic(out, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));

  nlohmann::json j;
  j["image"] = out.filename().string();
  j["conventions"] =
      "pixels: OpenCV (pixel centres at integer coordinates); camera optical frame: z forward, x right, "
      "y down; p_cam = R p_landmark + t (metres); corners P1..P4 of the frame (landmark frame x up, y left), "
      "distorted pixel coordinates";
  j["payload"] = text;
  j["scale"] = geometry.scale;
  j["ring_colour"] = qrl::marker::to_string(colour);
  j["camera"] = {{"name", cam.name},
                 {"width", cam.width},
                 {"height", cam.height},
                 {"K", matrix_rows(cam.K)},
                 {"distortion_model", "plumb_bob"},
                 {"D", std::vector<double>(cam.dist.begin(), cam.dist.end())}};
  j["cam_T_landmark"] = {{"R", matrix_rows(t.cam_T_landmark.linear())},
                         {"t",
                          {t.cam_T_landmark.translation().x(), t.cam_T_landmark.translation().y(),
                           t.cam_T_landmark.translation().z()}}};
  j["distance_m"] = t.cam_T_landmark.translation().norm();
  nlohmann::json corners = nlohmann::json::array();
  for (const auto& c : t.corners_px) corners.push_back(point(c));
  j["corners_px"] = corners;
  j["ring_center_px"] = point(t.ring_center_px);
  j["in_front"] = t.in_front;
  j["in_view"] = t.in_view;
  j["options"] = {{"blur_sigma_px", o.defocus_sigma_px},
                  {"motion_blur_px", o.motion_blur_px},
                  {"motion_blur_angle_deg", qrl::rad2deg(o.motion_blur_angle_rad)},
                  {"optics_supersampling", o.optics_supersampling},
                  {"noise_sigma", o.noise_sigma},
                  {"shot_noise", o.shot_noise},
                  {"gamma", o.gamma},
                  {"exposure_gain", o.exposure_gain},
                  {"gradient", {o.illumination_gradient.x(), o.illumination_gradient.y()}},
                  {"vignette", o.vignette},
                  {"jpeg_quality", o.jpeg_quality},
                  {"background", f.background},
                  {"ink_level", o.ink_level},
                  {"paper_level", o.paper_level},
                  {"background_level", o.background_level},
                  {"color", o.color},
                  {"seed", o.seed}};
  qrl::write_file_atomic(json_path, j.dump(2) + "\n");

  std::ostringstream msg;
  msg.precision(4);
  msg << "qrlandmark: wrote " << out.string() << " and " << json_path.string() << " (" << cam.width << "x"
      << cam.height << ", landmark at " << t.cam_T_landmark.translation().norm() << " m)";
  std::cerr << msg.str() << "\n";
  if (!t.in_view)
    qrl::cli::warn(t.in_front ? "the frame is not entirely inside the image"
                              : "the landmark is behind the camera");
}

const qrl::cli::Registrar registrar(40, [](CLI::App& root) {
  auto f = std::make_shared<Flags>();
  CLI::App* cmd =
      root.add_subcommand("render", "Render a camera image of a landmark, with ground truth (JSON)");
  auto* payload = cmd->add_option("--payload", f->payload, "Payload text (parsed strictly)");
  auto* payload_file = cmd->add_option("--payload-file", f->payload_file,
                                       "Payload text file; one trailing newline is ignored");
  payload->excludes(payload_file);
  payload_file->excludes(payload);
  cmd->add_option("--scale", f->scale, "Print scale of the landmark (1 = true scale, 0.7 = the A4 variant)")
      ->capture_default_str();
  cmd->add_option("--ring-color", f->ring_colour, "Ring colour: a name or #rrggbb (rendered with --color)")
      ->capture_default_str();
  cmd->add_option("--camera", f->camera,
                  "Camera: 'paper' (640x480, f = 865 px) or a ROS camera_info YAML file")
      ->capture_default_str();
  auto* view =
      cmd->add_option("--view", f->view,
                      "DIST,YAW_DEG[,PITCH_DEG,ROLL_DEG]: landmark at DIST metres on the optical axis, "
                      "head-on at 0 angles (docs/imaging.md)")
          ->delimiter(',');
  auto* pose =
      cmd->add_option("--pose", f->pose,
                      "TX,TY,TZ,RX,RY,RZ: cam_T_landmark, translation in metres and rotation vector in "
                      "radians")
          ->delimiter(',');
  view->excludes(pose);
  pose->excludes(view);
  cmd->add_option("--offset", f->offset,
                  "DU,DV: with --view, put the centre DU,DV pixels from the principal point")
      ->delimiter(',');
  cmd->add_option("--blur", f->blur, "Defocus: Gaussian sigma in pixels")->capture_default_str();
  cmd->add_option("--optics-supersampling", f->optics_supersampling,
                  "K: the blurs on a grid K times finer than the pixels, before they integrate (1..8; 1: on the "
                  "finished pixels)")
      ->capture_default_str();
  cmd->add_option("--motion-blur", f->motion,
                  "LENGTH_PX,ANGLE_DEG: linear motion blur (angle from +x towards +y)")
      ->delimiter(',');
  cmd->add_option("--noise", f->noise, "Gaussian read noise sigma in grey levels")->capture_default_str();
  cmd->add_option("--shot-noise", f->shot, "Shot noise: variance = K x signal (grey levels)")
      ->capture_default_str();
  cmd->add_option("--gamma", f->gamma, "Tone curve: out = 255 (in/255)^(1/gamma)")->capture_default_str();
  cmd->add_option("--exposure", f->exposure, "Exposure gain (1 = ink 30, paper 220)")->capture_default_str();
  cmd->add_option("--gradient", f->gradient,
                  "GX[,GY]: illumination changes by GX across the width (and GY the height)")
      ->delimiter(',');
  cmd->add_option("--vignette", f->vignette, "Brightness fall-off at the image corners (0..0.99)")
      ->capture_default_str();
  cmd->add_option("--jpeg", f->jpeg, "JPEG quality 1..100 (0 = no JPEG round trip)")->capture_default_str();
  cmd->add_option("--background", f->background, "flat, clutter, or an image file")->capture_default_str();
  cmd->add_option("--background-level", f->background_level, "Grey level of the flat background")
      ->capture_default_str();
  f->seed_opt =
      cmd->add_option("--seed", f->seed, "Seed of the noise and the clutter")->capture_default_str();
  cmd->add_flag("--color", f->color, "Colour (BGR) output; the rings in their colour");
  cmd->add_option("-o,--output", f->output, "Output PNG; the ground truth goes to the same name with .json")
      ->required();
  cmd->callback([f] {
    if (f->payload.empty() && f->payload_file.empty()) throw UsageError("give --payload or --payload-file");
    run(*f);
  });
});

}  // namespace

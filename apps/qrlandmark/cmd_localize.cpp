// `qrlandmark localize IMAGE --registry REG --camera CAM --extrinsics EXT`: the robot's pose in the
// map from the landmarks it sees (docs/maps.md, section 4).
//
// Per detected landmark with a pose: robot_T_landmark = robot_T_cam * cam_T_landmark (the detection's
// covariance carried through; the extrinsics are taken as exact), the registry entry it is, and
// map_T_robot = map_T_landmark * robot_T_landmark^-1 with its covariance (map::localize). Which entry:
// a decoded object landmark is the registry's object entry with the payload's id; any other landmark
// (a navigation landmark, or one too far to read) needs --id. The answer is the consistent estimate
// with the smallest floor covariance (trace of x, y); all are listed.
#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli.hpp"
#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::cli {
namespace {
using nlohmann::json;

struct LocalizeArgs {
  std::string image, registry, camera = "paper", extrinsics, output;
  int id = -1;
  double scale = 1.0;
  double robot_frame_height = 0.0;
};

template <int N>
json matrix_json(const Eigen::Matrix<double, N, N>& m) {
  json a = json::array();
  for (int r = 0; r < N; ++r)
    for (int c = 0; c < N; ++c) a.push_back(m(r, c));
  return a;
}

int run(const LocalizeArgs& a) {
  if (a.id < -1) throw UsageError("--id: expected an integer >= 0, got " + std::to_string(a.id));
  if (!std::isfinite(a.robot_frame_height)) throw UsageError("--robot-frame-height: not a finite number");
  const camera::Camera cam = camera::resolve_camera(a.camera);
  const map::Registry registry = map::read_registry(a.registry);
  const Eigen::Isometry3d robot_T_cam = calib::read_extrinsics(a.extrinsics);
  const cv::Mat img = camera::read_image(a.image, cv::IMREAD_GRAYSCALE);  // names the file and the problem
  if (img.cols != cam.width || img.rows != cam.height) {
    throw Error(a.image + ": the image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                " but the camera '" + a.camera + "' is " + std::to_string(cam.width) + "x" +
                std::to_string(cam.height));
  }
  detect::Options opt;
  opt.geometry.scale = a.scale;
  if (std::string why = opt.validate(); !why.empty()) throw UsageError("--scale: " + why);
  const detect::Detections dets = detect::detect(img, cam, opt);

  map::FloorCheckOptions check;
  check.robot_frame_height = a.robot_frame_height;
  json out = {{"image", a.image}, {"frame", registry.frame}, {"landmarks", json::array()}};
  std::optional<std::size_t> best;
  double best_trace = 0;
  for (const detect::Landmark& lm : dets.landmarks) {
    json j = {{"stage", detect::to_string(lm.stage)}, {"ring_center_px", {lm.ring_center_px.x(), lm.ring_center_px.y()}}};
    const map::RegistryEntry* entry = nullptr;
    if (lm.fields && std::holds_alternative<payload::ObjectLandmark>(*lm.fields)) {
      const int id = std::get<payload::ObjectLandmark>(*lm.fields).id;
      entry = registry.find(id);
      if (entry && entry->kind != map::LandmarkKind::Object) entry = nullptr;
      if (!entry) j["skipped"] = "object landmark " + std::to_string(id) + " is not in the registry";
    } else if (a.id >= 0) {
      entry = registry.find(a.id);
      if (!entry) throw Error(a.registry + ": --id " + std::to_string(a.id) + " is not in the registry");
    } else {
      j["skipped"] = lm.fields ? "a navigation landmark: say which registry entry it is with --id"
                               : "not read: say which registry entry it is with --id";
    }
    if (entry && !lm.pose) {
      j["skipped"] = "no pose (only the rings were found)";
      entry = nullptr;
    }
    if (entry) {
      map::PoseWithCovariance cam_T_o{lm.pose->best.cam_T_landmark, lm.pose->covariance};
      const map::PoseWithCovariance robot_T_o = map::compose({robot_T_cam, map::Matrix6d::Zero()}, cam_T_o);
      const map::Localization loc = map::localize(robot_T_o, *entry, check);
      j["registry_id"] = entry->id;
      j["ambiguous"] = lm.ambiguous;
      j["map_T_robot"] = map::pose_to_json(loc.map_T_robot.pose);  // the map files' pose form
      j["covariance"] = matrix_json<6>(loc.map_T_robot.covariance);
      j["floor"] = {{"x", loc.check.floor.x}, {"y", loc.check.floor.y}, {"yaw", loc.check.floor.yaw}};
      j["floor_covariance"] = matrix_json<3>(loc.floor_covariance);
      j["consistent"] = loc.check.consistent;
      if (!loc.check.consistent) j["inconsistent"] = loc.check.message;
      const double trace = loc.floor_covariance(0, 0) + loc.floor_covariance(1, 1);
      if (loc.check.consistent && !lm.ambiguous && (!best || trace < best_trace)) {
        best = out["landmarks"].size();
        best_trace = trace;
      }
    }
    out["landmarks"].push_back(j);
  }
  if (best) {
    const json& b = out["landmarks"][*best];
    out["map_T_robot"] = b["map_T_robot"];
    out["covariance"] = b["covariance"];
    out["floor"] = b["floor"];
    out["floor_covariance"] = b["floor_covariance"];
    out["from_registry_id"] = b["registry_id"];
  }
  const std::string text = out.dump(2) + "\n";
  if (a.output.empty()) {
    std::cout << text;
  } else {
    write_file_atomic(a.output, text);
  }
  if (!best) {
    std::cerr << "qrlandmark: error: " << a.image << ": no landmark gave a consistent, unambiguous pose in the map ("
              << dets.landmarks.size() << " landmark(s) detected)\n";
    return 1;
  }
  return 0;
}

const Registrar reg(32, [](CLI::App& root) {
  auto a = std::make_shared<LocalizeArgs>();
  CLI::App* sub = root.add_subcommand("localize", "The robot's pose in the map from a landmark registry (JSON)");
  sub->add_option("image", a->image, "Camera image")->required();
  sub->add_option("--registry", a->registry, "Landmark registry YAML (docs/maps.md)")->required();
  sub->add_option("--camera", a->camera, "Camera: 'paper' or a ROS camera_info YAML file")->capture_default_str();
  sub->add_option("--extrinsics", a->extrinsics, "robot_T_cam YAML (qrlandmark calibrate extrinsics)")->required();
  sub->add_option("--id", a->id, "Registry id of a landmark that is not a decoded object landmark");
  sub->add_option("--scale", a->scale, "Print scale of the landmarks")->capture_default_str();
  sub->add_option("--robot-frame-height", a->robot_frame_height,
                  "Height of the robot frame's origin above the floor (m), for the consistency check")
      ->capture_default_str();
  sub->add_option("-o,--output", a->output, "Write the JSON here (atomically) instead of stdout");
  sub->callback([a] {
    if (run(*a) != 0) throw Error("localization failed");
  });
});

}  // namespace
}  // namespace qrl::cli

// `qrlandmark demo`: the main job a new user runs first. Generates the example landmarks (printable
// PDF, SVG and PNG), renders what the paper's camera sees of each from a few metres, finds, localises
// and reads them with the detector, builds the room grid from the navigation landmark, and writes a
// short report with the errors against the renderer's ground truth. Output in out/demo/ by default.
#include <Eigen/Geometry>
#include <filesystem>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/map.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::cli {
namespace {
namespace fs = std::filesystem;

struct Example {
  std::string name;
  payload::Payload payload;
  double distance_m, yaw_deg;
};

std::vector<Example> examples() {
  payload::ObjectLandmark fridge;
  fridge.id = 1;
  fridge.name = "fridge";
  fridge.length_cm = 60;
  fridge.width_cm = 70;
  fridge.height_cm = 180;
  fridge.related = {"cup", "bottle", "milk"};
  fridge.room = "kitchen";
  fridge.attributes = {"cold", "white", "tall"};
  payload::ObjectLandmark sofa;
  sofa.id = 2;
  sofa.name = "sofa";
  sofa.length_cm = 200;
  sofa.width_cm = 90;
  sofa.height_cm = 85;
  sofa.related = {"cushion", "remote", ""};
  sofa.room = "living";
  sofa.attributes = {"soft", "grey", ""};
  payload::NavigationLandmark kitchen;
  kitchen.room_length_cm = 500;
  kitchen.room_width_cm = 400;
  kitchen.items = {{'w', 1, {0, 0, 500, 0}},   {'w', 2, {500, 0, 500, 400}}, {'w', 3, {500, 400, 0, 400}},
                   {'w', 4, {0, 400, 0, 0}},   {'d', 1, {250, 0, 90, 1}},    {'t', 1, {150, 200, 60, 40}},
                   {'b', 1, {400, 300, 50, 30}}, {'P', 1, {0, 200, 120, 0}}};
  return {{"fridge", fridge, 0.9, 20}, {"sofa", sofa, 3.0, 35}, {"kitchen", kitchen, 1.1, -15}};
}

void write_png_mat(const fs::path& path, const cv::Mat& img) {
  write_file_atomic_with(path, [&](const fs::path& tmp) {
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", img, bytes)) throw Error("PNG encoding failed");
    write_file_atomic(tmp, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  });
}

int run_demo(const std::string& out_dir) {
  fs::create_directories(out_dir);
  const camera::Camera cam = camera::paper_camera();
  std::ostringstream report;
  report << "# qrlandmark demo\n\nThe paper's camera (640x480, f = 865 px). Each landmark is generated as a "
            "printable PDF (A3, true scale), an SVG and a PNG, rendered as the camera sees it (defocus 0.7 px, "
            "noise 3 grey levels), then found, localised and read by the detector.\n\n"
         << "| landmark | distance (m) | yaw (deg) | stage | payload read | position error (mm) | rotation error "
            "(deg) | time (ms) |\n|---|---|---|---|---|---|---|---|\n";
  int index = 0;
  for (const Example& ex : examples()) {
    auto enc = payload::encode(ex.payload);
    if (!enc) throw Error("demo payload " + ex.name + ": " + enc.error.to_string());
    const std::string& text = enc.value->text;
    std::cerr << "demo: " << ex.name << ": payload \"" << text << "\"\n";
    std::cout << ex.name << ": " << text << "\n" << payload::to_json(ex.payload).dump(2) << "\n";
    marker::Pattern pattern(text);
    const fs::path stem = fs::path(out_dir) / ex.name;
    marker::write_pdf(pattern, stem.string() + ".pdf");
    marker::write_svg(pattern, stem.string() + ".svg");
    marker::write_png(pattern, stem.string() + ".png", 150);

    imaging::RenderOptions ro;
    ro.defocus_sigma_px = 0.7;
    ro.noise_sigma = 3;
    ro.background = imaging::Background::Clutter;
    ro.clutter_seed = 7 + index;
    ro.seed = 11 + index;
    imaging::SceneLandmark lm{&pattern, imaging::view_pose(ex.distance_m, deg2rad(ex.yaw_deg), deg2rad(4), deg2rad(8),
                                                           Eigen::Vector2d(20, -10), &cam)};
    imaging::Rendered r = imaging::render(cam, lm, ro);
    write_png_mat(stem.string() + "_view.png", r.image);
    detect::Detections d = detect::detect(r.image, cam);
    write_png_mat(stem.string() + "_located.png", detect::annotate(r.image, cam, d));
    std::string stage = "not found", read = "-", pos = "-", rot = "-";
    if (!d.landmarks.empty()) {
      const auto& L = d.landmarks.front();
      stage = detect::to_string(L.stage);
      read = L.payload_text == text ? "exact" : (L.payload_text.empty() ? "no" : "WRONG");
      if (L.pose) {
        const auto& T = L.pose->best.cam_T_landmark;
        pos = std::to_string(1000 * pose::translation_error(T, r.truth[0].cam_T_landmark)).substr(0, 5);
        rot = std::to_string(rad2deg(pose::rotation_error(T, r.truth[0].cam_T_landmark))).substr(0, 5);
      }
    }
    report << "| " << ex.name << " | " << ex.distance_m << " | " << ex.yaw_deg << " | " << stage << " | " << read
           << " | " << pos << " | " << rot << " | " << std::to_string(d.timing.total).substr(0, 5) << " |\n";
    std::cerr << "demo: " << ex.name << " at " << ex.distance_m << " m: " << stage << ", read " << read << "\n";

    if (const auto* nav = std::get_if<payload::NavigationLandmark>(&ex.payload)) {
      map::GridResult grid = map::build_grid(*nav);
      map::PreviewOptions po;
      po.map_T_landmark = grid.map_T_landmark;
      po.labels = grid.labels;
      map::write_map(grid.grid, fs::path(out_dir) / (ex.name + "_grid"), po);
      std::cerr << "demo: " << ex.name << ": occupancy grid written to " << ex.name << "_grid.{yaml,pgm,png}\n";
    }
    ++index;
  }
  report << "\nFiles: `NAME.pdf|svg|png` (printable landmark), `NAME_view.png` (rendered camera view), "
            "`NAME_located.png` (detections drawn), `kitchen_grid.yaml|pgm|png` (ROS map_server grid of the "
            "navigation landmark).\n";
  write_file_atomic(fs::path(out_dir) / "report.md", report.str());
  std::cerr << "demo: report in " << (fs::path(out_dir) / "report.md").string() << "\n";
  return 0;
}

const Registrar reg(0, [](CLI::App& root) {
  auto out = std::make_shared<std::string>("out/demo");
  CLI::App* sub = root.add_subcommand("demo", "Generate, render, locate and read the example landmarks");
  sub->add_option("-o,--out", *out, "Output folder")->capture_default_str();
  sub->callback([out] { run_demo(*out); });
});

}  // namespace
}  // namespace qrl::cli

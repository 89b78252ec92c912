// `qrlandmark locate IMAGES...`: find, localise and read landmarks in images, folders or videos.
#include <Eigen/Geometry>
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"

namespace qrl::cli {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

json pose_json(const Eigen::Isometry3d& T) {
  json R = json::array();
  for (int r = 0; r < 3; ++r) R.push_back({T.linear()(r, 0), T.linear()(r, 1), T.linear()(r, 2)});
  return {{"R", R}, {"t", {T.translation().x(), T.translation().y(), T.translation().z()}}};
}

json landmark_json(const detect::Landmark& lm) {
  json j;
  j["stage"] = detect::to_string(lm.stage);
  j["ring_center_px"] = {lm.ring_center_px.x(), lm.ring_center_px.y()};
  if (lm.stage == detect::Stage::Rings) {
    j["range_m"] = lm.range_m;
    return j;
  }
  json corners = json::array();
  for (const auto& c : lm.corners_px) corners.push_back({c.x(), c.y()});
  j["corners_px"] = corners;
  if (lm.pose) {
    const auto& T = lm.pose->best.cam_T_landmark;
    j["cam_T_landmark"] = pose_json(T);
    const Eigen::Vector3d cam_in_o = T.inverse().translation();
    j["camera_in_landmark"] = {cam_in_o.x(), cam_in_o.y(), cam_in_o.z()};
    j["reprojection_error_px"] = lm.pose->best.rms_error_px;
    j["ambiguous"] = lm.ambiguous;
    if (lm.pose->alternative) {
      j["alternative"] = {{"cam_T_landmark", pose_json(lm.pose->alternative->cam_T_landmark)},
                          {"reprojection_error_px", lm.pose->alternative->rms_error_px}};
    }
    json cov = json::array();
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) cov.push_back(lm.pose->covariance(r, c));
    j["covariance"] = cov;
  }
  if (!lm.payload_text.empty()) j["payload"] = lm.payload_text;
  if (lm.fields) j["fields"] = payload::to_json(*lm.fields);
  return j;
}

bool is_image_file(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".pgm" || e == ".ppm" || e == ".bmp" || e == ".tif" ||
         e == ".tiff";
}
bool is_video_file(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e == ".avi" || e == ".mp4" || e == ".mkv" || e == ".mov" || e == ".webm" || e == ".mjpg";
}

struct LocateArgs {
  std::vector<std::string> inputs;
  std::string camera = "paper";
  double scale = 1.0;
  bool json_lines = false;
  std::string annotate_dir;
  bool no_decode = false;
};

void process(const std::string& name, const cv::Mat& img, const camera::Camera& cam, const detect::Options& opt,
             const LocateArgs& a, int& index) {
  detect::Detections d = detect::detect(img, cam, opt);
  if (a.json_lines) {
    json j;
    j["image"] = name;
    j["width"] = img.cols;
    j["height"] = img.rows;
    j["time_ms"] = d.timing.total;
    j["landmarks"] = json::array();
    for (const auto& lm : d.landmarks) j["landmarks"].push_back(landmark_json(lm));
    std::cout << j.dump() << "\n";
  } else {
    std::cout << name << ": " << d.landmarks.size() << " landmark(s), " << d.timing.total << " ms\n";
    for (const auto& lm : d.landmarks) {
      std::cout << "  " << detect::to_string(lm.stage) << " at (" << lm.ring_center_px.x() << ", "
                << lm.ring_center_px.y() << ")";
      if (lm.pose) {
        const auto t = lm.pose->best.cam_T_landmark.translation();
        std::cout << " t = (" << t.x() << ", " << t.y() << ", " << t.z() << ") m"
                  << (lm.ambiguous ? " [ambiguous]" : "");
      } else {
        std::cout << " range ~" << lm.range_m << " m";
      }
      if (!lm.payload_text.empty()) std::cout << " payload \"" << lm.payload_text << "\"";
      else if (!lm.read_error.empty() && lm.stage != detect::Stage::Rings) std::cout << " (" << lm.read_error << ")";
      std::cout << "\n";
    }
  }
  if (!a.annotate_dir.empty()) {
    cv::Mat ann = detect::annotate(img, cam, d, opt);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%06d", index);
    std::error_code ec;
    fs::create_directories(a.annotate_dir, ec);
    if (ec) throw Error("cannot create --annotate folder '" + a.annotate_dir + "': " + ec.message());
    fs::path out = fs::path(a.annotate_dir) / (fs::path(name).stem().string() + "_" + buf + ".png");
    write_file_atomic_with(out, [&](const fs::path& tmp) {
      std::vector<uchar> bytes;
      if (!cv::imencode(".png", ann, bytes)) throw Error("PNG encoding failed");
      write_file_atomic(tmp, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
    });
  }
  ++index;
}

int run(const LocateArgs& a) {
  const camera::Camera cam = camera_flag("--camera", a.camera);
  detect::Options opt;
  opt.geometry.scale = a.scale;
  opt.decode = !a.no_decode;
  if (std::string why = opt.validate(); !why.empty()) throw UsageError("--scale: " + why);
  if (!a.annotate_dir.empty()) {  // checked now, created with the first annotated image
    std::error_code ec;
    if (fs::exists(a.annotate_dir, ec) && !fs::is_directory(a.annotate_dir, ec))
      throw Error("--annotate '" + a.annotate_dir + "' exists and is not a folder");
  }
  std::vector<std::string> files;
  for (const auto& in : a.inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<std::string> list;
      for (const auto& e : fs::directory_iterator(in))
        if (e.is_regular_file() && (is_image_file(e.path()) || is_video_file(e.path()))) list.push_back(e.path().string());
      std::sort(list.begin(), list.end());
      files.insert(files.end(), list.begin(), list.end());
    } else {
      files.push_back(in);
    }
  }
  int failures = 0, index = 0;
  for (const auto& f : files) {
    try {
      if (!fs::exists(f)) throw Error("no such file");
      if (is_video_file(f)) {
        cv::VideoCapture cap(f);
        if (!cap.isOpened()) throw Error("cannot open the video");
        cv::Mat frame;
        int n = 0;
        while (cap.read(frame)) {
          process(f + "#" + std::to_string(n), frame, cam, opt, a, index);
          ++n;
        }
        if (n == 0) throw Error("the video has no frames");
      } else {
        cv::Mat img = camera::read_image(f, cv::IMREAD_UNCHANGED);
        if (img.depth() != CV_8U) {
          double mx = img.depth() == CV_16U ? 1.0 / 257.0 : 1.0;
          img.convertTo(img, CV_8U, mx);
        }
        process(f, img, cam, opt, a, index);
      }
    } catch (const std::exception& e) {
      std::cerr << "qrlandmark: error: " << f << ": " << e.what() << "\n";
      ++failures;
    }
  }
  return failures ? 1 : 0;
}

const Registrar reg(30, [](CLI::App& root) {
  auto a = std::make_shared<LocateArgs>();
  CLI::App* sub = root.add_subcommand("locate", "Find, localise and read landmarks in images, folders or videos");
  sub->add_option("inputs", a->inputs, "Image files, folders of images, or video files")->required();
  sub->add_option("--camera", a->camera, "Camera: 'paper' or a ROS camera_info YAML file")->capture_default_str();
  sub->add_option("--scale", a->scale, "Print scale of the landmarks (1 = true scale, 0.7 = the A4 variant)")
      ->capture_default_str();
  sub->add_flag("--json", a->json_lines, "One JSON object per image on its own line");
  sub->add_option("--annotate", a->annotate_dir, "Write annotated images into this folder");
  sub->add_flag("--no-decode", a->no_decode, "Stop after the pose (do not read the QR code)");
  sub->callback([a] {
    const int rc = run(*a);
    if (rc != 0) throw Error("some inputs could not be processed (see above)");
  });
});

}  // namespace
}  // namespace qrl::cli

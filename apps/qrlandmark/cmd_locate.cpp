// `qrlandmark locate IMAGES...`: find, localise and read landmarks in images, folders, video files or a
// camera device; one JSON line per image or frame, the frame rate on stderr, an annotated video, and the
// detect stage's temporal filter for sequences (docs/video.md).
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <optional>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "video.hpp"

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
  std::string annotate_video;
  std::string video_codec = "MJPG";
  bool no_decode = false;
  int device = -1;
  int max_frames = 0;
  bool temporal = false;
  double temporal_alpha = detect::TemporalOptions{}.alpha;
  double temporal_beta = detect::TemporalOptions{}.beta;
};

// The state shared by every frame of one sequence (a video, a device, or the images of one run).
struct Sequence {
  std::optional<detect::TemporalFilter> filter;
  std::optional<Eigen::Vector3d> last_t;  // the filter's last position of the followed landmark
  std::unique_ptr<AtomicVideoWriter> video;
};

// The landmark the filter follows: with a track, the one nearest its pose; else the first with a pose.
const detect::Landmark* tracked_landmark(const detect::Detections& d, const detect::TemporalFilter& f,
                                         const std::optional<Eigen::Vector3d>& last_t) {
  const detect::Landmark* pick = nullptr;
  double best = 1e300;
  for (const auto& lm : d.landmarks) {
    if (!lm.pose || !lm.pose->ok()) continue;
    if (!f.tracking() || !last_t) return &lm;
    const double dist = (lm.pose->best.cam_T_landmark.translation() - *last_t).norm();
    if (dist < best) best = dist, pick = &lm;
  }
  return pick;
}

// Detects in one image or frame; returns the detection time (ms).
double process(const std::string& name, const cv::Mat& img, const camera::Camera& cam,
               const detect::Options& opt, const LocateArgs& a, int& index, Sequence& seq, double dt_s) {
  detect::Detections d = detect::detect(img, cam, opt);
  std::optional<detect::TemporalEstimate> filtered;
  const detect::Landmark* followed = nullptr;
  if (seq.filter) {
    followed = tracked_landmark(d, *seq.filter, seq.last_t);
    filtered = seq.filter->update(followed ? &*followed->pose : nullptr, dt_s);
    if (filtered) {
      seq.last_t = filtered->cam_T_landmark.translation();
    } else if (!seq.filter->tracking()) {
      seq.last_t.reset();
    }
  }
  if (a.json_lines) {
    json j;
    j["image"] = name;
    j["width"] = img.cols;
    j["height"] = img.rows;
    j["time_ms"] = d.timing.total;
    j["landmarks"] = json::array();
    for (const auto& lm : d.landmarks) {
      json l = landmark_json(lm);
      if (filtered && &lm == followed) {
        const Eigen::Vector3d cam_in_o = filtered->cam_T_landmark.inverse().translation();
        l["temporal"] = {{"cam_T_landmark", pose_json(filtered->cam_T_landmark)},
                         {"camera_in_landmark", {cam_in_o.x(), cam_in_o.y(), cam_in_o.z()}},
                         {"took_alternative", filtered->took_alternative},
                         {"new_track", filtered->new_track},
                         {"track_frames", filtered->track_frames}};
      }
      j["landmarks"].push_back(l);
    }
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
        if (filtered && &lm == followed) {
          const auto ft = filtered->cam_T_landmark.translation();
          std::cout << " filtered (" << ft.x() << ", " << ft.y() << ", " << ft.z() << ") m"
                    << (filtered->took_alternative ? " [branch from prior]" : "");
        }
      } else {
        std::cout << " range ~" << lm.range_m << " m";
      }
      if (!lm.payload_text.empty()) std::cout << " payload \"" << lm.payload_text << "\"";
      else if (!lm.read_error.empty() && lm.stage != detect::Stage::Rings) std::cout << " (" << lm.read_error << ")";
      std::cout << "\n";
    }
  }
  if (!a.annotate_dir.empty() || seq.video) {
    cv::Mat ann = detect::annotate(img, cam, d, opt);
    if (seq.video) seq.video->write(ann);
    if (!a.annotate_dir.empty()) {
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
  }
  ++index;
  return d.timing.total;
}

// Every frame of an open capture; the frame rate on stderr (every 5 s for a device, and at the end).
void process_capture(cv::VideoCapture& cap, const std::string& name, const camera::Camera& cam,
                     const detect::Options& opt, const LocateArgs& a, int& index, Sequence& seq, bool live) {
  using Clock = std::chrono::steady_clock;
  double fps = cap.get(cv::CAP_PROP_FPS);
  if (!(fps > 0 && fps < 1000)) fps = 30.0;
  if (seq.video) seq.video->set_fps(fps);
  cv::Mat frame;
  int n = 0;
  double detect_ms = 0;
  const auto t0 = Clock::now();
  auto last_report = t0;
  auto report = [&](const char* what) {
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    char buf[256];
    std::snprintf(buf, sizeof buf, "%s: %s %d frames in %.2f s: %.1f frames/s (detection %.2f ms/frame)",
                  name.c_str(), what, n, s, n / std::max(s, 1e-9), n ? detect_ms / n : 0.0);
    std::cerr << "qrlandmark: " << buf << "\n";
  };
  while ((a.max_frames == 0 || n < a.max_frames) && cap.read(frame)) {
    if (frame.empty()) break;
    if (frame.size() != cv::Size(cam.width, cam.height))
      throw Error("frame " + std::to_string(n) + " is " + std::to_string(frame.cols) + "x" +
                  std::to_string(frame.rows) + " but the camera is " + std::to_string(cam.width) + "x" +
                  std::to_string(cam.height) + " (give --camera with the stream's camera_info)");
    detect_ms += process(name + "#" + std::to_string(n), frame, cam, opt, a, index, seq, 1.0 / fps);
    ++n;
    if (live && Clock::now() - last_report > std::chrono::seconds(5)) {
      report("so far");
      last_report = Clock::now();
    }
  }
  if (n == 0) throw Error(live ? "the device gave no frame" : "the video has no frames");
  report("processed");
}

int run(const LocateArgs& a) {
  const camera::Camera cam = camera_flag("--camera", a.camera);
  detect::Options opt;
  opt.geometry.scale = a.scale;
  opt.decode = !a.no_decode;
  if (std::string why = opt.validate(); !why.empty()) throw UsageError("--scale: " + why);
  if (a.inputs.empty() && a.device < 0) throw UsageError("give input files or folders, or --device N");
  if (!a.inputs.empty() && a.device >= 0) throw UsageError("--device and input files exclude each other");
  if (a.max_frames < 0) throw UsageError("--max-frames must be >= 0");
  detect::TemporalOptions topt;
  topt.alpha = a.temporal_alpha;
  topt.beta = a.temporal_beta;
  if (std::string why = topt.validate(); !why.empty())
    throw UsageError("--temporal-alpha/--temporal-beta: " + why);
  if (!a.annotate_dir.empty()) {  // checked now, created with the first annotated image
    std::error_code ec;
    if (fs::exists(a.annotate_dir, ec) && !fs::is_directory(a.annotate_dir, ec))
      throw Error("--annotate '" + a.annotate_dir + "' exists and is not a folder");
  }
  Sequence seq;
  if (a.temporal) seq.filter.emplace(topt);
  if (!a.annotate_video.empty()) {
    const fs::path out(a.annotate_video);
    std::error_code ec;
    if (!out.parent_path().empty() && !fs::is_directory(out.parent_path(), ec))
      throw Error("--annotate-video: folder '" + out.parent_path().string() + "' does not exist");
    seq.video = std::make_unique<AtomicVideoWriter>(out, 30.0, a.video_codec);
  }
  int failures = 0, index = 0;
  if (a.device >= 0) {
    // V4L2, the Linux camera interface: CAP_ANY would also probe gphoto2, whose USB scan leaks.
    cv::VideoCapture cap(a.device, cv::CAP_V4L2);
    if (!cap.isOpened()) throw Error("cannot open camera device " + std::to_string(a.device));
    process_capture(cap, "device " + std::to_string(a.device), cam, opt, a, index, seq, /*live=*/true);
    if (seq.video) seq.video->commit();
    return 0;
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
  for (const auto& f : files) {
    try {
      if (!fs::exists(f)) throw Error("no such file");
      if (is_video_file(f)) {
        cv::VideoCapture cap(f);
        if (!cap.isOpened()) throw Error("cannot open the video");
        if (seq.filter) {  // a new sequence
          seq.filter->reset();
          seq.last_t.reset();
        }
        process_capture(cap, f, cam, opt, a, index, seq, /*live=*/false);
      } else {
        cv::Mat img = camera::read_image(f, cv::IMREAD_UNCHANGED);
        if (img.depth() != CV_8U) {
          double mx = img.depth() == CV_16U ? 1.0 / 257.0 : 1.0;
          img.convertTo(img, CV_8U, mx);
        }
        process(f, img, cam, opt, a, index, seq, 1.0 / 30.0);
      }
    } catch (const std::exception& e) {
      std::cerr << "qrlandmark: error: " << f << ": " << e.what() << "\n";
      ++failures;
    }
  }
  if (seq.video && seq.video->frames() > 0) seq.video->commit();
  return failures ? 1 : 0;
}

const Registrar reg(30, [](CLI::App& root) {
  auto a = std::make_shared<LocateArgs>();
  CLI::App* sub = root.add_subcommand(
      "locate", "Find, localise and read landmarks in images, folders, video files or a camera device");
  sub->add_option("inputs", a->inputs,
                  "Image files, folders of images, or video files (.avi, .mp4, .mkv, ...)");
  sub->add_option("--device", a->device,
                  "Read frames from camera device N (OpenCV videoio) instead of files");
  sub->add_option("--max-frames", a->max_frames, "Stop each video or the device after N frames (0 = all)");
  sub->add_option("--camera", a->camera, "Camera: 'paper' or a ROS camera_info YAML file")->capture_default_str();
  sub->add_option("--scale", a->scale, "Print scale of the landmarks (1 = true scale, 0.7 = the A4 variant)")
      ->capture_default_str();
  sub->add_flag("--json", a->json_lines, "One JSON object per image or frame on its own line");
  sub->add_option("--annotate", a->annotate_dir, "Write annotated images into this folder");
  sub->add_option(
      "--annotate-video", a->annotate_video,
      "Write the annotated frames as a video (e.g. out.avi; the input's frame rate, 30 fps for images)");
  sub->add_option("--video-codec", a->video_codec,
                  "FourCC of --annotate-video (MJPG; FFV1 where OpenCV has it)")
      ->capture_default_str();
  sub->add_flag("--no-decode", a->no_decode, "Stop after the pose (do not read the QR code)");
  sub->add_flag("--temporal", a->temporal,
                "Temporal filter over the frames: the previous pose picks the ambiguity branch, alpha-beta "
                "smoothing (docs/video.md); adds \"temporal\" to the followed landmark's JSON");
  sub->add_option("--temporal-alpha", a->temporal_alpha, "Position gain of the filter, (0, 1]")
      ->capture_default_str();
  sub->add_option("--temporal-beta", a->temporal_beta, "Velocity gain of the filter, [0, 1)")
      ->capture_default_str();
  sub->callback([a] {
    const int rc = run(*a);
    if (rc != 0) throw Error("some inputs could not be processed (see above)");
  });
});

}  // namespace
}  // namespace qrl::cli

// The whole detector (qrl::detect::detect) against AprilTag 3 and zxing-cpp on the same scenes, one
// thread: 640x480 (the paper camera) and 1280x720 (the same horizontal field of view), one landmark
// at 1, 3 or 8 m (yaw 20 deg) over procedural clutter or none (the clutter alone), clean or with
// Gaussian noise sigma 4. AprilTag runs on the same scene with a tag36h11 of the same 143 mm black
// square at the same pose (rendered like the evaluation's, apps/qrlandmark/eval_detect_apriltag.hpp).
//
//   qrl_bench --benchmark_filter='Detect|AprilTag|Zxing' --benchmark_repetitions=5
//             --benchmark_report_aggregates_only=true
//
// Arguments: width (640 or 1280), dist_dm (landmark distance in decimetres; 0 = no landmark),
// noise (grey levels).
#define ZX_USE_UTF8 1
#include <ZXing/ReadBarcode.h>
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <mutex>
#include <opencv2/core.hpp>
#include <span>
#include <tuple>

#include "../apps/qrlandmark/eval_detect_apriltag.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"

namespace {

const char* kPayload = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

qrl::camera::Camera bench_camera(int width) {
  qrl::camera::Camera cam = qrl::camera::paper_camera();
  if (width == 640) return cam;
  // 1280x720 with the paper camera's horizontal field of view and pixel aspect (not camera.scaled(),
  // which would stretch the 4:3 view to 16:9).
  const double s = 1280.0 / 640.0;
  cam.name = "paper-1280x720";
  cam.width = 1280;
  cam.height = 720;
  cam.K(0, 0) *= s;
  cam.K(1, 1) *= s;
  cam.K(0, 2) = 639.5;
  cam.K(1, 2) = 359.5;
  return cam;
}

struct Frames {
  qrl::camera::Camera cam;
  cv::Mat landmark;  // our landmark over clutter (or the clutter alone)
  cv::Mat tag;       // the tag at the same pose over the same clutter (or the clutter alone)
};

const Frames& frames(int width, int dist_dm, int noise) {
  static std::mutex m;
  static std::map<std::tuple<int, int, int>, Frames> cache;
  std::lock_guard lock(m);
  auto key = std::make_tuple(width, dist_dm, noise);
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  static const qrl::marker::Pattern pattern(kPayload);
  Frames f;
  f.cam = bench_camera(width);
  qrl::imaging::RenderOptions o;
  o.background = qrl::imaging::Background::Clutter;
  o.clutter_seed = 7;
  o.noise_sigma = noise;
  o.seed = 11;
  const Eigen::Isometry3d pose = qrl::imaging::view_pose(std::max(0.1, dist_dm / 10.0), qrl::deg2rad(20), qrl::deg2rad(5),
                                                         qrl::deg2rad(10), Eigen::Vector2d(40, -20), &f.cam);
  std::vector<qrl::imaging::SceneLandmark> scene;
  if (dist_dm > 0) scene.push_back({&pattern, pose});
  f.landmark = qrl::imaging::render(f.cam, scene, o).image;
#ifdef QRL_HAVE_APRILTAG
  if (dist_dm > 0) {
    static qrl::evaldetect::AprilTagDetector family_owner(1.0f);
    const qrl::evaldetect::TagPattern tag(family_owner.family(), 42, pattern.geometry().side());
    qrl::imaging::RenderOptions t = o;
    t.background = qrl::imaging::Background::Image;
    t.background_image = qrl::evaldetect::render_tag(
        f.cam, tag, pose, qrl::imaging::make_clutter(f.cam.width, f.cam.height, o.clutter_seed, o.clutter_shapes),
        o.ink_level, o.paper_level);
    f.tag = qrl::imaging::render(f.cam, std::span<const qrl::imaging::SceneLandmark>{}, t).image;
  } else {
    f.tag = f.landmark;
  }
#endif
  return cache.emplace(key, std::move(f)).first->second;
}

void label(benchmark::State& state, const Frames& f, int found, const char* what) {
  state.SetLabel(std::to_string(f.cam.width) + "x" + std::to_string(f.cam.height) + " " +
                 (state.range(1) ? std::to_string(state.range(1) / 10.0).substr(0, 3) + " m" : std::string("none")) +
                 " noise " + std::to_string(state.range(2)) + ": " + what + " " + std::to_string(found));
}

void BM_Detect(benchmark::State& state) {
  cv::setNumThreads(1);
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                           static_cast<int>(state.range(2)));
  int stage = 0;
  for (auto _ : state) {
    const qrl::detect::Detections d = qrl::detect::detect(f.landmark, f.cam);
    stage = d.landmarks.empty() ? 0 : 1 + static_cast<int>(d.landmarks[0].stage);
    benchmark::DoNotOptimize(d.landmarks.data());
  }
  label(state, f, stage, "stage (0 none, 1 rings, 2 frame, 3 decoded)");
}

void BM_Zxing(benchmark::State& state) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                           static_cast<int>(state.range(2)));
  ZXing::DecodeHints hints;
  hints.setFormats(ZXing::BarcodeFormat::QRCode).setTryHarder(true);
  const ZXing::ImageView view(f.landmark.data, f.landmark.cols, f.landmark.rows, ZXing::ImageFormat::Lum,
                              static_cast<int>(f.landmark.step));
  int ok = 0;
  for (auto _ : state) {
    const ZXing::Result r = ZXing::ReadBarcode(view, hints);
    ok = r.isValid() ? 1 : 0;
    benchmark::DoNotOptimize(ok);
  }
  label(state, f, ok, "read");
}

#ifdef QRL_HAVE_APRILTAG
void apriltag(benchmark::State& state, float decimate) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                           static_cast<int>(state.range(2)));
  qrl::evaldetect::AprilTagDetector det(decimate, 1);
  int found = 0;
  for (auto _ : state) {
    const auto d = det.detect(f.tag);
    found = static_cast<int>(d.size());
    benchmark::DoNotOptimize(d.data());
  }
  label(state, f, found, "tags");
}
void BM_AprilTag_d2(benchmark::State& state) { apriltag(state, 2.0f); }
void BM_AprilTag_d1(benchmark::State& state) { apriltag(state, 1.0f); }
#endif

void scenes(benchmark::internal::Benchmark* b) {
  b->ArgNames({"width", "dist_dm", "noise"});
  for (int w : {640, 1280})
    for (int d : {10, 30, 80, 0})
      for (int n : {0, 4}) b->Args({w, d, n});
  b->Unit(benchmark::kMillisecond);
}

BENCHMARK(BM_Detect)->Apply(scenes);
BENCHMARK(BM_Zxing)->Apply(scenes);
#ifdef QRL_HAVE_APRILTAG
BENCHMARK(BM_AprilTag_d2)->Apply(scenes);
BENCHMARK(BM_AprilTag_d1)->Apply(scenes);
#endif

}  // namespace

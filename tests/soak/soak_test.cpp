// Soak test (issue 9): a 30 fps video rendered live (imaging::render, a camera moving in distance, yaw,
// pitch, roll and image position) through the detector, as `qrlandmark locate` runs it on each frame.
// The motion and the noise repeat every kCycle frames, so every cycle makes the same allocations: after
// the first cycle (the warm-up, where allocator pools and caches reach their working set) memory must
// stay flat. Checks that no frame raises an error or reads a wrong payload, that the landmark is found
// in (nearly) every frame, and that VmRSS and VmHWM (peak RSS, /proc/self/status) at the end of the
// warm-up and at the end (both at a cycle boundary) differ by less than kMaxGrowthKiB.
//
// Duration: QRL_SOAK_SECONDS (default 20, what CI runs); the record run is QRL_SOAK_SECONDS=600. Labelled
// no_sanitize: under ASan the allocator's quarantine makes RSS meaningless (leaks are LSan's job there).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"

namespace {

const char* kObject = "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";
constexpr double kFps = 30.0;
constexpr int kCycle = 150;  // frames: 5 s of video
constexpr long kMaxGrowthKiB = 4 * 1024;

long status_kib(const std::string& key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::strtol(line.c_str() + key.size() + 1, nullptr, 10);
  }
  return -1;
}

double soak_seconds() {
  const char* s = std::getenv("QRL_SOAK_SECONDS");
  const double v = s ? std::strtod(s, nullptr) : 20.0;
  return v > 0 ? v : 20.0;
}

}  // namespace

#if defined(__SANITIZE_ADDRESS__)
#define QRL_SOAK_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define QRL_SOAK_UNDER_ASAN 1
#endif
#endif

TEST(Soak, RenderedVideoThroughTheDetectorKeepsMemoryFlat) {
#ifdef QRL_SOAK_UNDER_ASAN
  // AddressSanitizer keeps freed memory in its quarantine (hundreds of MB), so resident memory grows
  // without a leak: the flat-memory check means nothing there; LeakSanitizer checks leaks instead.
  GTEST_SKIP() << "resident memory is not a leak signal under AddressSanitizer";
#endif
  const qrl::camera::Camera cam = qrl::camera::paper_camera();
  const qrl::marker::Pattern pattern{kObject};
  const double seconds = soak_seconds();
  constexpr int kWarmupFrames = kCycle;

  long frames = 0, found = 0, decoded = 0, errors = 0, wrong = 0;
  long rss_start = 0, hwm_start = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto warm = t0;
  for (;; ++frames) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (frames >= 2 * kCycle && frames % kCycle == 0 && elapsed > seconds) break;
    if (frames == kWarmupFrames) {
      rss_start = status_kib("VmRSS");
      hwm_start = status_kib("VmHWM");
      warm = std::chrono::steady_clock::now();
    }
    if (frames % kCycle == 0) {
      std::cout << "soak: frame " << frames << " at " << elapsed << " s: VmRSS " << status_kib("VmRSS") << " KiB, VmHWM "
                << status_kib("VmHWM") << " KiB\n";
    }
    const double phase = 2 * qrl::kPi * (frames % kCycle) / kCycle;  // video time, one cycle = 2 pi
    const double distance = 1.1 + 0.5 * std::sin(phase);
    const double yaw = qrl::deg2rad(35.0) * std::sin(2 * phase);
    const double pitch = qrl::deg2rad(12.0) * std::sin(3 * phase);
    const double roll = qrl::deg2rad(20.0) * std::sin(5 * phase);
    const Eigen::Vector2d offset(80.0 * std::sin(phase), 50.0 * std::cos(2 * phase));
    qrl::imaging::RenderOptions options;
    options.noise_sigma = 2.0;
    options.seed = static_cast<std::uint64_t>(frames % kCycle) + 1;
    try {
      const qrl::imaging::SceneLandmark lm{&pattern, qrl::imaging::view_pose(distance, yaw, pitch, roll, offset, &cam)};
      const qrl::imaging::Rendered frame = qrl::imaging::render(cam, lm, options);
      const qrl::detect::Detections d = qrl::detect::detect(frame.image, cam);
      if (!d.landmarks.empty() && d.landmarks.front().stage != qrl::detect::Stage::Rings) ++found;
      for (const auto& l : d.landmarks) {
        if (l.payload_text.empty()) continue;
        if (l.payload_text == kObject) ++decoded;
        else ++wrong;
      }
    } catch (const std::exception& e) {
      ++errors;
      ADD_FAILURE() << "frame " << frames << ": " << e.what();
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - warm).count();
  const long rss_end = status_kib("VmRSS"), hwm_end = status_kib("VmHWM");
  std::cout << "soak: " << frames << " frames (" << frames / kFps << " s of 30 fps video), " << frames - kWarmupFrames
            << " after the warm-up in " << wall << " s, " << found << " with the frame found, " << decoded << " decoded, " << wrong
            << " wrong payloads, " << errors << " errors; VmRSS " << rss_start << " -> " << rss_end
            << " KiB, VmHWM " << hwm_start << " -> " << hwm_end << " KiB\n";
  RecordProperty("frames", static_cast<int>(frames));
  RecordProperty("vmhwm_start_kib", static_cast<int>(hwm_start));
  RecordProperty("vmhwm_end_kib", static_cast<int>(hwm_end));

  ASSERT_GT(rss_start, 0) << "no /proc/self/status";
  EXPECT_EQ(errors, 0);
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(found, frames * 95 / 100) << "the landmark is in view in every frame";
  EXPECT_GE(decoded, frames * 80 / 100);
  EXPECT_LT(rss_end - rss_start, kMaxGrowthKiB);
  EXPECT_LT(hwm_end - hwm_start, kMaxGrowthKiB);
}

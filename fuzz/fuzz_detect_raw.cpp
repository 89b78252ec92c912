// libFuzzer target: the detector on raw 8-bit buffers of a fuzzer-chosen size. Input layout: byte 0-1
// width - 1, byte 2-3 height - 1 (little endian, each taken modulo kMaxSide), byte 4 bit 0 = BGR instead
// of grey, then the pixels (tiled when shorter than the image, so that short inputs still cover large
// images). The camera is the paper camera scaled to the image. Property: detect() does not throw on a
// valid image of any size, and what it reports is finite.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "fuzz_check.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/detect.hpp"

namespace {
constexpr int kMaxSide = 640;
constexpr std::size_t kHeader = 5;
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  cv::setNumThreads(0);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < kHeader + 1) return 0;
  const int width = 1 + (data[0] | data[1] << 8) % kMaxSide;
  const int height = 1 + (data[2] | data[3] << 8) % kMaxSide;
  const bool bgr = (data[4] & 1) != 0;
  cv::Mat image(height, width, bgr ? CV_8UC3 : CV_8UC1);
  const std::size_t n = image.total() * image.elemSize();
  const std::uint8_t* pixels = data + kHeader;
  const std::size_t available = size - kHeader;
  for (std::size_t i = 0; i < n; i += available) {
    std::copy_n(pixels, std::min(available, n - i), image.data + i);
  }
  const qrl::camera::Camera camera = qrl::camera::paper_camera().scaled(width, height);
  const qrl::detect::Detections found = qrl::detect::detect(image, camera);
  for (const auto& landmark : found.landmarks) {
    QRL_FUZZ_CHECK(landmark.ring_center_px.allFinite(), "a reported ring centre must be finite");
    QRL_FUZZ_CHECK(std::isfinite(landmark.range_m), "a reported range must be finite");
    if (landmark.pose) {
      QRL_FUZZ_CHECK(landmark.pose->best.cam_T_landmark.matrix().allFinite(), "a reported pose must be finite");
    }
  }
  return 0;
}

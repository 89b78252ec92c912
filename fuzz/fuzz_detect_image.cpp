// libFuzzer target: the image loader and the detector on arbitrary encoded image bytes (PNG, JPEG, BMP,
// PNM, TIFF ...), decoded by camera::decode_image as `qrlandmark locate` does (16-bit scaled to 8-bit),
// with the paper camera scaled to the image. OpenCV's decoder is capped at kMaxPixels
// (OPENCV_IO_MAX_IMAGE_PIXELS) so that a header claiming a huge image is refused before allocation.
// Property: only qrl::Error escapes the loader and detect().
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "fuzz_check.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"

namespace {
constexpr int kMaxPixels = 640 * 480;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Read by OpenCV once, at the first decode.
  setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "307200", 1);
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  cv::setNumThreads(0);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  cv::Mat image;
  try {
    image = qrl::camera::decode_image(std::string(reinterpret_cast<const char*>(data), size), cv::IMREAD_UNCHANGED,
                                      "fuzz");
  } catch (const qrl::Error&) {
    return 0;  // refused: empty, truncated, undecodable, over the pixel cap
  }
  QRL_FUZZ_CHECK(!image.empty(), "the loader returns an image or throws");
  QRL_FUZZ_CHECK(image.total() <= static_cast<std::size_t>(kMaxPixels), "the pixel cap holds");
  if (image.depth() != CV_8U) image.convertTo(image, CV_8U, image.depth() == CV_16U ? 1.0 / 257.0 : 1.0);
  const qrl::camera::Camera camera = qrl::camera::paper_camera().scaled(image.cols, image.rows);
  try {
    const qrl::detect::Detections found = qrl::detect::detect(image, camera);
    for (const auto& landmark : found.landmarks) {
      QRL_FUZZ_CHECK(landmark.ring_center_px.allFinite(), "a reported ring centre must be finite");
    }
  } catch (const qrl::Error&) {
    // documented: an unsupported channel count (e.g. grey + alpha)
  }
  return 0;
}

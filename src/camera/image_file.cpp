// Image files from users and cameras: decoded with OpenCV after checks OpenCV does not make.
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::camera {
namespace {

bool is_jpeg(const std::string& b) {
  return b.size() >= 3 && static_cast<unsigned char>(b[0]) == 0xFF && static_cast<unsigned char>(b[1]) == 0xD8 &&
         static_cast<unsigned char>(b[2]) == 0xFF;
}

// libjpeg decodes a truncated JPEG into a grey-padded image with only a warning on stderr; a complete
// file ends with the end-of-image marker FF D9 (possibly followed by a little padding).
bool has_jpeg_end(const std::string& b) {
  const std::size_t from = b.size() > 1024 ? b.size() - 1024 : 2;
  for (std::size_t i = b.size() - 1; i > from; --i) {
    if (static_cast<unsigned char>(b[i - 1]) == 0xFF && static_cast<unsigned char>(b[i]) == 0xD9) return true;
  }
  return false;
}

// The first line of an OpenCV error, without the source location.
std::string short_what(const cv::Exception& e) {
  return e.err.empty() ? std::string(e.what()) : e.err;
}

}  // namespace

cv::Mat decode_image(const std::string& bytes, int flags, const std::string& source) {
  const std::string where = "cannot read image '" + source + "': ";
  if (bytes.empty()) throw Error(where + "the file is empty");
  if (is_jpeg(bytes) && !has_jpeg_end(bytes)) throw Error(where + "truncated JPEG (no end-of-image marker)");
  cv::Mat image;
  try {
    image = cv::imdecode(std::vector<uchar>(bytes.begin(), bytes.end()), flags);
  } catch (const cv::Exception& e) {
    // OpenCV refuses headers announcing more than OPENCV_IO_MAX_IMAGE_PIXELS before allocating.
    throw Error(where + "refused by the decoder (" + short_what(e) + "; a corrupt or too large image)");
  }
  if (image.empty()) throw Error(where + "not a readable image (unsupported format, truncated or corrupt)");
  return image;
}

cv::Mat read_image(const std::filesystem::path& path, int flags) {
  return decode_image(read_file(path), flags, path.string());
}

}  // namespace qrl::camera

// Video output for the CLI: an OpenCV VideoWriter that writes atomically (a temporary sibling with the
// same extension, so that OpenCV picks the container, renamed over the target on commit()).
#pragma once

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace qrl::cli {

class AtomicVideoWriter {
 public:
  // fourcc as 4 characters ("MJPG", "FFV1"). Nothing is opened until the first frame (its size and
  // channel count fix the stream's). Throws qrl::UsageError for a bad fourcc.
  AtomicVideoWriter(std::filesystem::path path, double fps, const std::string& fourcc);
  ~AtomicVideoWriter();  // removes the temporary file unless committed
  AtomicVideoWriter(const AtomicVideoWriter&) = delete;
  AtomicVideoWriter& operator=(const AtomicVideoWriter&) = delete;

  // Throws qrl::Error when OpenCV cannot open a writer for the codec and container, or the frame's
  // size differs from the first frame's.
  void write(const cv::Mat& frame);
  // Closes the stream and renames it to the target. Throws qrl::Error when no frame was written.
  void commit();
  int frames() const { return frames_; }
  // The stream's frame rate, until the first frame is written (a video input's own rate).
  void set_fps(double fps) {
    if (frames_ == 0 && fps > 0) fps_ = fps;
  }

 private:
  std::filesystem::path path_, tmp_;
  double fps_;
  int fourcc_;
  std::string fourcc_name_;
  cv::VideoWriter writer_;
  cv::Size size_;
  int frames_ = 0;
  bool committed_ = false;
};

// Whether this OpenCV build can write `fourcc` into a file with `extension` (".avi"): tries a tiny file.
bool can_write_video(const std::string& fourcc, const std::string& extension);

}  // namespace qrl::cli

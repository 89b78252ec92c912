#include "video.hpp"

#include <unistd.h>

#include <random>

#include "qrlandmark/common.hpp"

namespace qrl::cli {
namespace fs = std::filesystem;

namespace {
int parse_fourcc(const std::string& s) {
  if (s.size() != 4) throw UsageError("video codec '" + s + "': need 4 characters, e.g. MJPG or FFV1");
  return cv::VideoWriter::fourcc(s[0], s[1], s[2], s[3]);
}

fs::path temp_sibling(const fs::path& path) {
  std::random_device rd;
  const std::string stem =
      "." + path.stem().string() + ".tmp" + std::to_string(::getpid()) + "_" + std::to_string(rd());
  return path.parent_path() / (stem + path.extension().string());
}
}  // namespace

AtomicVideoWriter::AtomicVideoWriter(fs::path path, double fps, const std::string& fourcc)
    : path_(std::move(path)), fps_(fps), fourcc_(parse_fourcc(fourcc)), fourcc_name_(fourcc) {
  if (!(fps_ > 0)) throw UsageError("video frame rate must be > 0");
  if (path_.extension().empty())
    throw UsageError("video output '" + path_.string() + "' needs an extension (.avi)");
  tmp_ = temp_sibling(path_);
}

AtomicVideoWriter::~AtomicVideoWriter() {
  if (writer_.isOpened()) writer_.release();
  if (!committed_) {
    std::error_code ec;
    fs::remove(tmp_, ec);
  }
}

void AtomicVideoWriter::write(const cv::Mat& frame) {
  if (!writer_.isOpened()) {
    size_ = frame.size();
    if (!writer_.open(tmp_.string(), fourcc_, fps_, size_, frame.channels() != 1) || !writer_.isOpened()) {
      throw Error("cannot write video '" + path_.string() + "' with codec " + fourcc_name_ +
                  " (this OpenCV build has no writer for it in a " + path_.extension().string() + " file)");
    }
  }
  if (frame.size() != size_) throw Error("video frame size changed within '" + path_.string() + "'");
  writer_.write(frame);
  ++frames_;
}

void AtomicVideoWriter::commit() {
  if (frames_ == 0) throw Error("no frame written to '" + path_.string() + "'");
  writer_.release();
  std::error_code ec;
  fs::rename(tmp_, path_, ec);
  if (ec) throw Error("cannot rename the video to '" + path_.string() + "': " + ec.message());
  committed_ = true;
}

bool can_write_video(const std::string& fourcc, const std::string& extension) {
  const fs::path probe = fs::temp_directory_path() / ("qrl_probe_" + std::to_string(::getpid()) + extension);
  bool ok = false;
  {
    cv::VideoWriter w;
    ok = w.open(probe.string(), parse_fourcc(fourcc), 30.0, cv::Size(64, 48), true) && w.isOpened();
    if (ok) w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(128, 128, 128)));
  }
  std::error_code ec;
  ok = ok && fs::file_size(probe, ec) > 0 && !ec;
  fs::remove(probe, ec);
  return ok;
}

}  // namespace qrl::cli

// Camera intrinsics by Zhang's method: OpenCV's chessboard detector, sub-pixel refinement and
// calibrateCamera, wrapped with per-view diagnostics and strict input checks.
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::calib {
namespace {

std::vector<cv::Point3f> cv_object_points(const Chessboard& board) {
  std::vector<cv::Point3f> pts;
  for (const Eigen::Vector3d& p : board.object_points()) {
    pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
  return pts;
}

Eigen::Isometry3d from_rvec_tvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()[r] = tvec.at<double>(r);
  }
  return T;
}

}  // namespace

std::string Chessboard::validate() const {
  if (cols < 2 || rows < 2) return "chessboard: at least 2x2 inner corners are needed";
  if (!std::isfinite(square) || square <= 0.0) return "chessboard: square size must be finite and > 0 (m)";
  return {};
}

std::vector<Eigen::Vector3d> Chessboard::object_points() const {
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(static_cast<size_t>(cols * rows));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) pts.emplace_back(c * square, r * square, 0.0);
  }
  return pts;
}

std::string IntrinsicsOptions::validate() const {
  if (subpix_win_size < 1) return "subpix_win_size must be >= 1";
  if (subpix_max_iterations < 1) return "subpix_max_iterations must be >= 1";
  if (!std::isfinite(subpix_epsilon) || subpix_epsilon <= 0.0) return "subpix_epsilon must be > 0";
  if (min_views < 3) return "min_views must be >= 3 (Zhang's method needs 3 views for 5 intrinsics)";
  return {};
}

std::optional<std::vector<Eigen::Vector2d>> find_chessboard(const cv::Mat& grey, const Chessboard& board,
                                                            const IntrinsicsOptions& options) {
  if (std::string e = board.validate(); !e.empty()) throw Error(e);
  if (std::string e = options.validate(); !e.empty()) throw Error("intrinsics options: " + e);
  if (grey.empty() || grey.type() != CV_8UC1)
    throw Error("find_chessboard: expected a non-empty 8-bit grey image");
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(board.cols, board.rows);
  if (!cv::findChessboardCorners(grey, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return std::nullopt;
  }
  cv::cornerSubPix(grey, corners, cv::Size(options.subpix_win_size, options.subpix_win_size),
                   cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT,
                                    options.subpix_max_iterations, options.subpix_epsilon));
  std::vector<Eigen::Vector2d> out;
  out.reserve(corners.size());
  for (const cv::Point2f& p : corners) out.emplace_back(p.x, p.y);
  return out;
}

IntrinsicsResult calibrate_from_corners(std::span<const ViewResult> views, int image_width, int image_height,
                                        const Chessboard& board, const IntrinsicsOptions& options) {
  if (std::string e = board.validate(); !e.empty()) throw Error(e);
  if (std::string e = options.validate(); !e.empty()) throw Error("intrinsics options: " + e);
  if (image_width <= 0 || image_height <= 0) throw Error("calibrate: image size must be positive");

  IntrinsicsResult result;
  result.views.assign(views.begin(), views.end());
  const std::vector<cv::Point3f> object = cv_object_points(board);
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  std::vector<size_t> used;  // index into result.views of each calibrated view
  for (size_t i = 0; i < result.views.size(); ++i) {
    ViewResult& v = result.views[i];
    v.rms_px = 0.0;
    if (!v.board_found) {
      v.corners_px.clear();
      result.views_without_board.push_back(v.name);
      continue;
    }
    if (v.corners_px.size() != object.size()) {
      throw Error("calibrate: view '" + v.name + "' has " + std::to_string(v.corners_px.size()) +
                  " corners, the board has " + std::to_string(object.size()));
    }
    std::vector<cv::Point2f> pts;
    for (const Eigen::Vector2d& p : v.corners_px)
      pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    image_points.push_back(std::move(pts));
    object_points.push_back(object);
    used.push_back(i);
  }
  result.used_views = static_cast<int>(used.size());
  result.camera.name = options.camera_name;
  result.camera.width = image_width;
  result.camera.height = image_height;
  result.camera.projection.reset();
  if (result.used_views < options.min_views) {
    result.failure = "only " + std::to_string(result.used_views) + " of " + std::to_string(views.size()) +
                     " views show the " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                     " board; at least " + std::to_string(options.min_views) + " are needed";
    return result;
  }

  cv::Mat K, dist, std_intr, std_extr, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    result.rms_px =
        cv::calibrateCamera(object_points, image_points, cv::Size(image_width, image_height), K, dist, rvecs,
                            tvecs, std_intr, std_extr, per_view, options.opencv_flags);
  } catch (const cv::Exception& e) {
    result.failure = std::string("calibrateCamera failed: ") + e.what();
    return result;
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) result.camera.K(r, c) = K.at<double>(r, c);
  }
  result.camera.dist = {};
  for (int i = 0; i < 5 && i < static_cast<int>(dist.total()); ++i)
    result.camera.dist[i] = dist.at<double>(i);
  for (int i = 0; i < 9 && i < static_cast<int>(std_intr.total()); ++i) {
    // std_intr: fx, fy, cx, cy, k1, k2, p1, p2, k3, ...
    result.intrinsics_std[i] = std_intr.at<double>(i);
  }
  for (size_t k = 0; k < used.size(); ++k) {
    ViewResult& v = result.views[used[k]];
    v.rms_px = per_view.at<double>(static_cast<int>(k));
    v.cam_T_board = from_rvec_tvec(rvecs[k], tvecs[k]);
  }
  if (std::string e = result.camera.validate(); !e.empty()) {
    result.failure = "calibration gave an unusable camera: " + e;
  }
  return result;
}

IntrinsicsResult calibrate_intrinsics(std::span<const std::filesystem::path> images, const Chessboard& board,
                                      const IntrinsicsOptions& options) {
  if (std::string e = board.validate(); !e.empty()) throw Error(e);
  if (std::string e = options.validate(); !e.empty()) throw Error("intrinsics options: " + e);
  if (images.empty()) throw Error("calibrate intrinsics: no images given");
  std::vector<ViewResult> views;
  cv::Size size;
  std::string first;
  for (const std::filesystem::path& path : images) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      throw Error("cannot read image '" + path.string() + "': no such file");
    }
    const cv::Mat grey = camera::read_image(path, cv::IMREAD_GRAYSCALE);
    if (first.empty()) {
      size = grey.size();
      first = path.string();
    } else if (grey.size() != size) {
      throw Error("image '" + path.string() + "' is " + std::to_string(grey.cols) + "x" +
                  std::to_string(grey.rows) + " but '" + first + "' is " + std::to_string(size.width) + "x" +
                  std::to_string(size.height) + ": all calibration images must have the same size");
    }
    ViewResult v;
    v.name = path.string();
    if (auto corners = find_chessboard(grey, board, options)) {
      v.board_found = true;
      v.corners_px = std::move(*corners);
    }
    views.push_back(std::move(v));
  }
  return calibrate_from_corners(views, size.width, size.height, board, options);
}

}  // namespace qrl::calib

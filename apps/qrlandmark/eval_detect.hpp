// `qrlandmark eval detect`: the detector against its peers on rendered sweeps (docs/results.md,
// section "Detector against its peers"). The plan of cells, the per-image evaluation, the per-cell
// statistics and the reports (CSV, Markdown summary, gnuplot plots).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace qrl::evaldetect {

// A series: cells that differ only by distance.
struct Series {
  std::string name;  // e.g. "yaw30_blur1_noise4_clutter"
  double yaw_deg = 0;
  double blur_px = 0;      // defocus sigma (px)
  double noise_sigma = 0;  // Gaussian read noise (grey levels)
  bool clutter = false;    // procedural clutter background instead of flat grey 128
};

// A named view of the series for the summary and the plots; a series may be in several groups.
struct Group {
  std::string name;         // "yaw (sharp, flat)" ...
  std::string file_stem;    // for plot files
  std::vector<int> series;  // indices into Plan::series
};

struct Cell {
  int series = 0;
  double distance_m = 0;
};

struct Plan {
  std::vector<Series> series;
  std::vector<Group> groups;
  std::vector<double> distances;
  std::vector<Cell> cells;  // series-major, distances ascending
  int images_per_cell = 20;
  int false_positive_images = 1000;
  std::uint64_t seed = 1;
  // The renderer's optics_supersampling for every image (1: blurs on the finished pixels).
  int optics_supersampling = 1;
  // Debugging: the first `save_images` images of every cell (landmark and tag) as PNG in save_dir.
  int save_images = 0;
  std::filesystem::path save_dir;
};

// The full plan, or the --quick subset (a few distances and series).
Plan make_plan(bool quick, int images_per_cell, int false_positive_images, std::uint64_t seed);

// Outcome of one method on one image. NaN where not applicable.
struct PoseOutcome {
  bool has_pose = false;
  double t_err_pct = 0;     // |t_est - t_true| / |t_true| * 100
  double r_err_deg = 0;     // angle of R_est R_true^T
  bool decidable = false;   // the truth's mirror differs from the truth by >= 2 deg
  bool wrong_branch = false;  // decidable and closer (rotation) to the mirror than to the truth
};

struct TagOutcome {
  bool ok = false;            // the right id, every corner within the corner tolerance, in order
  bool found = false;         // the right id anywhere
  int false_detections = 0;   // detections with another id
  double corner_rms_px = 0, corner_max_px = 0;  // of the right-id detection
  PoseOutcome pose;
  double ms = 0;
};

struct ImageRecord {
  int cell = 0, image = 0;
  std::uint64_t seed = 0;
  double pitch_deg = 0, roll_deg = 0, offset_u_px = 0, offset_v_px = 0;
  bool ring_in_view = false, frame_in_view = false;
  std::string payload_kind;  // "object" | "navigation"
  int payload_bytes = 0, qr_version = 0;
  double ring_radius_px = 0, frame_side_px = 0;
  // ours
  std::string stage = "none";  // the matched landmark's stage as the detector reports it
  bool ring_found = false, frame_ok = false, decoded = false;
  double ring_center_err_px = 0, corner_rms_px = 0, corner_max_px = 0;
  bool has_corners = false;
  PoseOutcome pose;
  bool flagged = false;  // the detector's `ambiguous`
  int extra = 0;         // our other landmarks in the image (false)
  double ms = 0;
  // zxing-cpp alone on our image
  bool zxing_ok = false;
  double zxing_ms = 0;
  // AprilTag on the tag image of the same scene
  int tag_id = -1;
  TagOutcome d2, d1;
  // cross false positives: our detections in the tag image, AprilTag (decimate 2) in ours
  int ours_on_tag = 0, apriltag_on_landmark = 0;
};

struct FalsePositiveRecord {
  int image = 0;
  std::uint64_t clutter_seed = 0;
  double blur_px = 0, noise_sigma = 0;
  int ours = 0;            // our landmarks of any stage
  std::string ours_stage;  // highest stage among them ("" if none)
  int apriltag_d2 = 0, apriltag_d1 = 0;
  double ms = 0, d2_ms = 0, d1_ms = 0;
};

// Per-thread state (detectors) for the evaluation.
class Evaluator {
 public:
  Evaluator();
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;
  ImageRecord evaluate(const Plan& plan, int cell, int image);
  FalsePositiveRecord false_positive(const Plan& plan, int image);
  static bool have_apriltag();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct CellStats {
  int images = 0;
  double ring_in_view = 0, rings = 0, frame = 0, decoded = 0, zxing = 0, d2 = 0, d1 = 0;  // rates
  double corner_med = 0, corner_p95 = 0, d1_corner_med = 0, d1_corner_p95 = 0;        // px (NaN: none)
  int poses = 0, d2_poses = 0, d1_poses = 0;
  double t_med = 0, r_med = 0, d2_t_med = 0, d2_r_med = 0, d1_t_med = 0, d1_r_med = 0;  // %, deg
  int decidable = 0, wrong = 0, flagged = 0, wrong_unflagged = 0, d1_decidable = 0, d1_wrong = 0;
  int extra = 0, tag_false = 0, ours_on_tag = 0, apriltag_on_landmark = 0;
  double ms_med = 0, zxing_ms_med = 0, d2_ms_med = 0, d1_ms_med = 0;
};
CellStats cell_stats(const std::vector<ImageRecord>& images);

struct Report {
  std::vector<std::filesystem::path> written;
  std::string summary_markdown;
  std::vector<std::string> warnings;  // e.g. plots not written
};

// Writes detect_cells.csv, detect_images.csv, false_positives.csv, detect_summary.md and (when
// gnuplot is found and `plots`) the PNG plots with their gnuplot script into `dir`.
Report write_report(const std::filesystem::path& dir, const Plan& plan, const std::vector<std::vector<ImageRecord>>& cells,
                    const std::vector<FalsePositiveRecord>& false_positives, bool apriltag, bool plots,
                    const std::string& command_line, double wall_seconds, int threads);

// `qrlandmark __zxing_worker`: the process that runs zxing-cpp alone for the evaluation (it may
// abort; see eval_detect.cpp). Reads images from stdin until EOF.
int zxing_worker_main();

}  // namespace qrl::evaldetect

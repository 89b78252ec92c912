// `qrlandmark eval pose`: the pose stage on synthetic corners. For each cell (noise sigma x distance x yaw)
// and each method (the paper's closed form, the refined pose, OpenCV's SOLVEPNP_IPPE_SQUARE, the Cramer-Rao
// bound) the median and 95th percentile of the translation and rotation errors, the RMS errors against the
// bound's, the wrong-branch rate and the ambiguity-flag rate. Writes CSV, a Markdown table, a gnuplot plot.
//
// Exit codes: 0 done; 1 runtime failure (a failed write, gnuplot failing); 2 usage error.
#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/pose.hpp"

namespace {

namespace fs = std::filesystem;
namespace pose = qrl::pose;
using qrl::deg2rad;
using qrl::rad2deg;

// ---------------------------------------------------------------- the experiment
constexpr int kWidth = 640, kHeight = 480;
constexpr double kMarginPx = 5;            // every corner at least this far inside the image
constexpr double kJitterDeg = 5;           // pitch and roll uniform in +-5 deg
const std::vector<double> kSigmas{0.1, 0.3, 0.5};
const std::vector<double> kDistances{0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0};
const std::vector<double> kYaws{0, 15, 30, 45, 60, 70};

enum Method { kClosedForm, kRefined, kOpenCvIppe, kCrb, kMethods };
const std::array<const char*, kMethods> kMethodNames{"closed_form", "refined", "opencv_ippe_square", "crb"};

Eigen::Matrix3d paper_K() {
  Eigen::Matrix3d K;
  K << 865.1114, 0, 319.5, 0, 857.872, 239.5, 0, 0, 1;
  return K;
}

// Head-on (all angles 0): x_o image up, y_o image left, z_o towards the camera; then yaw about x_o, pitch
// about y_o, roll about z_o; the origin at `distance` on the ray through the principal point + offset.
Eigen::Isometry3d view_pose(double distance, double yaw, double pitch, double roll, const Eigen::Vector2d& offset) {
  Eigen::Matrix3d head_on;
  head_on << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = head_on * (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitX()) *
                          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                             .toRotationMatrix();
  const Eigen::Matrix3d K = paper_K();
  T.translation() = distance * (K.inverse() * Eigen::Vector3d(K(0, 2) + offset.x(), K(1, 2) + offset.y(), 1)).normalized();
  return T;
}

bool inside(const Eigen::Isometry3d& T, const std::array<Eigen::Vector3d, 4>& corners) {
  for (const auto& c : corners) {
    if (!((T * c).z() > 0)) return false;
    const Eigen::Vector2d p = pose::project(paper_K(), T, c);
    if (p.x() < kMarginPx || p.x() > kWidth - 1 - kMarginPx || p.y() < kMarginPx || p.y() > kHeight - 1 - kMarginPx) {
      return false;
    }
  }
  return true;
}

// A jittered view of the cell with every corner inside the image: the offset is drawn within the room the
// centred view leaves, then checked (perspective changes the footprint a little). If no jitter fits, the
// centred view without pitch and roll (the caller checked that it fits).
Eigen::Isometry3d jittered_view(double distance, double yaw_deg, std::mt19937_64& rng,
                                const std::array<Eigen::Vector3d, 4>& corners) {
  std::uniform_real_distribution<double> jitter(-deg2rad(kJitterDeg), deg2rad(kJitterDeg)), unit(-1, 1);
  for (int attempt = 0; attempt < 1000; ++attempt) {
    const double pitch = jitter(rng), roll = jitter(rng);
    const Eigen::Isometry3d centred = view_pose(distance, deg2rad(yaw_deg), pitch, roll, {0, 0});
    Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (const auto& c : corners) {
      const Eigen::Vector2d p = pose::project(paper_K(), centred, c);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const double room_x = std::max(0.0, std::min(lo.x() - kMarginPx, kWidth - 1 - kMarginPx - hi.x()));
    const double room_y = std::max(0.0, std::min(lo.y() - kMarginPx, kHeight - 1 - kMarginPx - hi.y()));
    const Eigen::Isometry3d T = view_pose(distance, deg2rad(yaw_deg), pitch, roll,
                                          Eigen::Vector2d(room_x * unit(rng), room_y * unit(rng)));
    if (inside(T, corners)) return T;
  }
  return view_pose(distance, deg2rad(yaw_deg), 0, 0, {0, 0});
}

struct Trial {
  bool ok = false;
  double t_err_m = 0, t_err_pct = 0, r_err_deg = 0;
  bool wrong_branch = false, ambiguous = false;
};

struct Cell {
  double sigma = 0, distance = 0, yaw = 0;
  bool fits = true;  // false: even the centred view leaves the 640x480 image (near and oblique)
  std::array<std::vector<Trial>, kMethods> trials;
  double crb_t_var = 0, crb_r_var = 0;  // mean over the trials of trace(CRB) blocks: m^2, rad^2
};

Trial score(const Eigen::Isometry3d& est, const Eigen::Isometry3d& truth, const Eigen::Isometry3d& mirror) {
  Trial t;
  t.ok = true;
  t.t_err_m = pose::translation_error(est, truth);
  t.t_err_pct = 100.0 * t.t_err_m / truth.translation().norm();
  t.r_err_deg = rad2deg(pose::rotation_error(est, truth));
  // The wrong branch: nearer (in rotation) to the truth's planar mirror than to the truth.
  t.wrong_branch = pose::rotation_error(est, mirror) < pose::rotation_error(est, truth);
  return t;
}

// OpenCV's IPPE_SQUARE wants (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2): our P2, P3, P4, P1.
std::optional<Eigen::Isometry3d> opencv_ippe_square(const std::vector<Eigen::Vector2d>& px, const cv::Mat& K) {
  const double h = pose::kPaperFrameSide / 2;
  const std::vector<cv::Point3d> obj{{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  const std::vector<cv::Point2d> img{{px[1].x(), px[1].y()}, {px[2].x(), px[2].y()}, {px[3].x(), px[3].y()},
                                     {px[0].x(), px[0].y()}};
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> errors;
  const int n = cv::solvePnPGeneric(obj, img, K, cv::noArray(), rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE,
                                    cv::noArray(), cv::noArray(), errors);
  if (n < 1) return std::nullopt;
  std::size_t best = 0;
  for (std::size_t i = 1; i < rvecs.size(); ++i) {
    if (errors[i] < errors[best]) best = i;
  }
  cv::Mat R;
  cv::Rodrigues(rvecs[best], R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = tvecs[best].at<double>(r);
  }
  return T;
}

Cell run_cell(double sigma, double distance, double yaw, int trials, std::uint64_t seed, std::uint64_t cell_index) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(cell_index)};
  std::mt19937_64 rng(seq);
  std::normal_distribution<double> normal(0.0, 1.0);
  const auto corners = pose::square_corners();
  const Eigen::Matrix3d K = paper_K();
  cv::Mat cvK(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) cvK.at<double>(r, c) = K(r, c);
  Cell cell;
  cell.sigma = sigma;
  cell.distance = distance;
  cell.yaw = yaw;
  cell.fits = inside(view_pose(distance, deg2rad(yaw), 0, 0, {0, 0}), corners);
  for (int i = 0; cell.fits && i < trials; ++i) {
    const Eigen::Isometry3d truth = jittered_view(distance, yaw, rng, corners);
    const Eigen::Isometry3d mirror = pose::mirror_about_line_of_sight(truth);
    std::vector<Eigen::Vector2d> px;
    for (const auto& c : corners) px.push_back(pose::project(K, truth, c) + sigma * Eigen::Vector2d(normal(rng), normal(rng)));
    const pose::PlaneObservations obs{.image_px = px, .landmark_points = corners, .K = K};

    const pose::HomographyPose closed = pose::from_homography(obs);
    cell.trials[kClosedForm].push_back(closed.ok() ? score(closed.cam_T_landmark, truth, mirror) : Trial{});

    const pose::PoseEstimate refined = pose::estimate(obs, {.pixel_sigma = sigma});
    Trial r = refined.ok() ? score(refined.best.cam_T_landmark, truth, mirror) : Trial{};
    r.ambiguous = refined.ok() && refined.ambiguous;
    cell.trials[kRefined].push_back(r);

    const auto ippe = opencv_ippe_square(px, cvK);
    cell.trials[kOpenCvIppe].push_back(ippe ? score(*ippe, truth, mirror) : Trial{});

    // The bound as a distribution: one draw of N(0, CRB) at the truth, scored like an estimate.
    const pose::Matrix6d crb = pose::cramer_rao_bound(truth, corners, K, sigma);
    cell.crb_t_var += crb.topLeftCorner<3, 3>().trace() / trials;
    cell.crb_r_var += crb.bottomRightCorner<3, 3>().trace() / trials;
    pose::Vector6d z;
    for (int k = 0; k < 6; ++k) z(k) = normal(rng);
    const pose::Vector6d delta = crb.llt().matrixL() * z;
    Trial b;
    b.ok = true;
    b.t_err_m = delta.head<3>().norm();
    b.t_err_pct = 100.0 * b.t_err_m / truth.translation().norm();
    b.r_err_deg = rad2deg(delta.tail<3>().norm());
    cell.trials[kCrb].push_back(b);
  }
  return cell;
}

// ---------------------------------------------------------------- statistics
struct Stats {
  int trials = 0, failures = 0;
  double t_med = NAN, t_p95 = NAN, r_med = NAN, r_p95 = NAN;  // % of distance, deg
  double t_rms_m = NAN, r_rms_deg = NAN;
  double t_ratio = NAN, r_ratio = NAN;  // RMS / sqrt(trace of the CRB block)
  double r_ratio_right = NAN;           // the same over the trials on the right branch only (diagnostic)
  double wrong = NAN, ambiguous = NAN;  // rates in [0, 1]
  double wrong_unflagged = NAN;         // wrong branch and `ambiguous` not raised (refined only)
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

Stats stats(const Cell& cell, Method m) {
  Stats s;
  std::vector<double> t, r;
  double t2 = 0, r2 = 0, r2_right = 0;
  int wrong = 0, ambiguous = 0, wrong_unflagged = 0, right = 0;
  for (const Trial& x : cell.trials[m]) {
    ++s.trials;
    if (!x.ok) {
      ++s.failures;
      continue;
    }
    t.push_back(x.t_err_pct);
    r.push_back(x.r_err_deg);
    t2 += x.t_err_m * x.t_err_m;
    r2 += x.r_err_deg * x.r_err_deg;
    wrong += x.wrong_branch;
    ambiguous += x.ambiguous;
    wrong_unflagged += x.wrong_branch && !x.ambiguous;
    if (!x.wrong_branch) {
      ++right;
      r2_right += x.r_err_deg * x.r_err_deg;
    }
  }
  const double n = static_cast<double>(t.size());
  if (t.empty() || !(cell.crb_t_var > 0)) return s;
  s.t_med = quantile(t, 0.5);
  s.t_p95 = quantile(t, 0.95);
  s.r_med = quantile(r, 0.5);
  s.r_p95 = quantile(r, 0.95);
  s.t_rms_m = std::sqrt(t2 / n);
  s.r_rms_deg = std::sqrt(r2 / n);
  s.t_ratio = s.t_rms_m / std::sqrt(cell.crb_t_var);
  s.r_ratio = deg2rad(s.r_rms_deg) / std::sqrt(cell.crb_r_var);
  if (m != kCrb) {
    s.wrong = wrong / n;
    if (right > 0) s.r_ratio_right = deg2rad(std::sqrt(r2_right / right)) / std::sqrt(cell.crb_r_var);
  }
  if (m == kRefined) {
    s.ambiguous = ambiguous / n;
    s.wrong_unflagged = wrong_unflagged / n;
  }
  return s;
}

std::string num(double v, int precision = 4) {
  if (std::isnan(v)) return "";
  std::ostringstream o;
  o << std::setprecision(precision) << v;
  return o.str();
}

std::string fixed(double v, int decimals) {
  if (std::isnan(v)) return "-";
  std::ostringstream o;
  o << std::fixed << std::setprecision(decimals) << v;
  return o.str();
}

std::string pct(double rate) { return std::isnan(rate) ? "-" : fixed(100.0 * rate, 1); }

// ---------------------------------------------------------------- outputs
std::string csv(const std::vector<Cell>& cells) {
  std::ostringstream o;
  o << "sigma_px,distance_m,yaw_deg,method,trials,failures,t_err_median_pct,t_err_p95_pct,r_err_median_deg,"
       "r_err_p95_deg,t_rms_m,r_rms_deg,crb_t_rms_m,crb_r_rms_deg,t_rms_over_crb,r_rms_over_crb,"
       "wrong_branch_rate,ambiguous_rate,wrong_unflagged_rate,r_rms_over_crb_right_branch\n";
  for (const Cell& c : cells) {
    for (int m = 0; m < kMethods; ++m) {
      const Stats s = stats(c, static_cast<Method>(m));
      // A cell whose landmark does not fit in the image has trials = 0 and empty statistics.
      o << c.sigma << "," << c.distance << "," << c.yaw << "," << kMethodNames[static_cast<std::size_t>(m)] << ","
        << s.trials << "," << s.failures << "," << num(s.t_med) << "," << num(s.t_p95) << "," << num(s.r_med) << ","
        << num(s.r_p95) << "," << num(s.t_rms_m) << "," << num(s.r_rms_deg) << "," << num(std::sqrt(c.crb_t_var))
        << "," << num(rad2deg(std::sqrt(c.crb_r_var))) << "," << num(s.t_ratio) << "," << num(s.r_ratio) << ","
        << num(s.wrong) << "," << num(s.ambiguous) << "," << num(s.wrong_unflagged) << "," << num(s.r_ratio_right)
        << "\n";
    }
  }
  return o.str();
}

// The target checks of the brief.
struct Checks {
  int crb_cells = 0, crb_pass = 0, crb_pass_right = 0, branch_cells = 0, branch_pass = 0, unflagged_pass = 0;
  std::vector<std::string> crb_fail, branch_fail, unflagged_fail;
};

Checks checks(const std::vector<Cell>& cells) {
  Checks k;
  for (const Cell& c : cells) {
    const Stats s = stats(c, kRefined);
    const std::string where = fixed(c.distance, 1) + " m / " + fixed(c.yaw, 0) + " deg";
    if (!c.fits) continue;
    if (c.sigma == 0.3 && c.distance >= 0.5 && c.distance <= 4.0 && c.yaw <= 60) {
      ++k.crb_cells;
      if (s.t_ratio <= 1.1 && s.r_ratio <= 1.1) {
        ++k.crb_pass;
      } else {
        k.crb_fail.push_back(where + " (t " + fixed(s.t_ratio, 2) + "x, r " + fixed(s.r_ratio, 2) +
                             "x, r on the right branch " + fixed(s.r_ratio_right, 2) + "x)");
      }
      if (s.t_ratio <= 1.1 && s.r_ratio_right <= 1.1) ++k.crb_pass_right;
    }
    if (c.yaw >= 15) {
      ++k.branch_cells;
      const std::string tag = "sigma " + fixed(c.sigma, 1) + ": " + where;
      if (s.wrong <= 0.005) {
        ++k.branch_pass;
      } else {
        k.branch_fail.push_back(tag + " (" + pct(s.wrong) + "%)");
      }
      if (s.wrong_unflagged <= 0.005) {
        ++k.unflagged_pass;
      } else {
        k.unflagged_fail.push_back(tag + " (" + pct(s.wrong_unflagged) + "%)");
      }
    }
  }
  return k;
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

std::string markdown(const std::vector<Cell>& cells, const Checks& k, const std::string& command, int trials,
                     double seconds) {
  std::ostringstream o;
  o << "# eval pose: the pose stage on synthetic corners\n\n"
    << "Command: `" << command << "` (" << fixed(seconds, 1) << " s). Paper camera (fx 865.1114, fy 857.872, "
    << "640x480), 143 mm frame, its 4 corners with i.i.d. Gaussian noise; " << trials << " trials per cell; pitch "
    << "and roll jittered +-" << kJitterDeg << " deg, image position random with every corner >= " << kMarginPx
    << " px inside.\n\n"
    << "Per method: translation error in % of the distance (median / 95th percentile), rotation error in deg "
       "(median / p95), RMS / CRB = RMS error over sqrt(trace) of the Cramer-Rao bound's translation or rotation "
       "block (mean over the cell's trials), wrong = chosen pose nearer in rotation to the truth's planar mirror "
       "than to the truth (%), amb = `ambiguous` raised (%), wrong & not amb = wrong branch while `ambiguous` "
       "was not raised (%). `crb` = draws from N(0, CRB), one per trial.\n\n";
  o << "## Target checks\n\n"
    << "- Refined within 1.1x the CRB (RMS vs sqrt(trace), translation and rotation, per cell) at sigma 0.3 px, "
       "Z 0.5-4 m, yaw 0-60 deg: "
    << k.crb_pass << " of " << k.crb_cells << " cells."
    << (k.crb_fail.empty() ? "" : " Not met: " + join(k.crb_fail, "; ") + ".") << "\n"
    << "- The same with the rotation RMS over the right-branch trials only (diagnostic: what is left once "
       "the branch is right): "
    << k.crb_pass_right << " of " << k.crb_cells << " cells.\n"
    << "- Refined wrong branch <= 0.5% at yaw >= 15 deg: " << k.branch_pass << " of " << k.branch_cells
    << " cells." << (k.branch_fail.empty() ? "" : " Not met: " + join(k.branch_fail, "; ") + ".") << "\n"
    << "- Wrong branch without `ambiguous` raised <= 0.5% at yaw >= 15 deg: " << k.unflagged_pass << " of "
    << k.branch_cells << " cells."
    << (k.unflagged_fail.empty() ? "" : " Not met: " + join(k.unflagged_fail, "; ") + ".") << "\n\n";
  for (double sigma : kSigmas) {
    o << "## sigma = " << sigma << " px\n\n"
      << "| Z m | yaw | closed form t% | closed form r deg | refined t% | refined r deg | refined RMS/CRB t, r | "
         "IPPE_SQUARE t% | IPPE_SQUARE r deg | CRB t% | CRB r deg | wrong % closed / refined / IPPE | amb % | "
         "wrong & not amb % |\n"
      << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Cell& c : cells) {
      if (c.sigma != sigma) continue;
      if (!c.fits) {
        o << "| " << fixed(c.distance, 1) << " | " << fixed(c.yaw, 0)
          << " | the landmark does not fit in 640x480 | | | | | | | | | | | |\n";
        continue;
      }
      const Stats cf = stats(c, kClosedForm), rf = stats(c, kRefined), ip = stats(c, kOpenCvIppe),
                  cr = stats(c, kCrb);
      auto pair = [](double a, double b, int d) { return fixed(a, d) + " / " + fixed(b, d); };
      o << "| " << fixed(c.distance, 1) << " | " << fixed(c.yaw, 0) << " | " << pair(cf.t_med, cf.t_p95, 3) << " | "
        << pair(cf.r_med, cf.r_p95, 2) << " | " << pair(rf.t_med, rf.t_p95, 3) << " | " << pair(rf.r_med, rf.r_p95, 2)
        << " | " << fixed(rf.t_ratio, 2) << ", " << fixed(rf.r_ratio, 2) << " | " << pair(ip.t_med, ip.t_p95, 3)
        << " | " << pair(ip.r_med, ip.r_p95, 2) << " | " << pair(cr.t_med, cr.t_p95, 3) << " | "
        << pair(cr.r_med, cr.r_p95, 2) << " | " << pct(cf.wrong) << " / " << pct(rf.wrong) << " / " << pct(ip.wrong)
        << " | " << pct(rf.ambiguous) << " | " << pct(rf.wrong_unflagged) << " |\n";
    }
    o << "\n";
  }
  return o.str();
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string gnuplot_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) out += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
  return out + "\"";
}

// Median errors against distance at sigma 0.3 px for yaw 0 / 30 / 60: one data block per method and yaw.
void write_plot(const fs::path& dir, const std::vector<Cell>& cells) {
  const std::vector<double> yaws{0, 30, 60};
  const std::vector<Method> methods{kClosedForm, kRefined, kOpenCvIppe, kCrb};
  std::ostringstream data, plot_t, plot_r;
  int block = 0;
  const std::array<const char*, kMethods> colours{"#d62728", "#1f77b4", "#2ca02c", "#000000"};
  const std::array<int, 3> dash{1, 2, 3};
  for (std::size_t yi = 0; yi < yaws.size(); ++yi) {
    for (Method m : methods) {
      data << "# " << kMethodNames[static_cast<std::size_t>(m)] << " yaw " << yaws[yi] << "\n";
      for (const Cell& c : cells) {
        if (c.sigma != 0.3 || c.yaw != yaws[yi] || !c.fits) continue;
        const Stats s = stats(c, m);
        data << c.distance << " " << num(s.t_med, 6) << " " << num(s.r_med, 6) << "\n";
      }
      data << "\n\n";
      const std::string style = " index " + std::to_string(block) + " with linespoints lw 2 dt " +
                                std::to_string(dash[yi]) + " lc rgb '" + colours[static_cast<std::size_t>(m)] +
                                "' title '" + kMethodNames[static_cast<std::size_t>(m)] + ", yaw " +
                                fixed(yaws[yi], 0) + "'";
      const std::string sep = block ? ", \\\n     " : "plot ";
      plot_t << sep << "DATA using 1:2" << style;
      plot_r << sep << "DATA using 1:3" << style;
      ++block;
    }
  }
  const fs::path data_path = dir / "pose_plot.dat", script_path = dir / "pose_plot.gp", png = dir / "pose.png";
  qrl::write_file_atomic(data_path, data.str());
  auto script = [&](const fs::path& out) {
    std::ostringstream s;
    s << "# Median pose errors against distance, sigma 0.3 px (written by qrlandmark eval pose)\n"
      << "DATA = " << gnuplot_quote(data_path.string()) << "\n"
      << "set terminal pngcairo noenhanced size 1400,560 font 'Sans,10'\n"
      << "set output " << gnuplot_quote(out.string()) << "\n"
      << "set multiplot layout 1,2 title 'Pose from the 4 frame corners, sigma 0.3 px (median over trials)'\n"
      << "set logscale y\nset grid\nset key top left font ',8'\nset xlabel 'distance (m)'\n"
      << "set ylabel 'translation error (% of distance)'\n"
      << plot_t.str() << "\n"
      << "set ylabel 'rotation error (deg)'\n"
      << plot_r.str() << "\n"
      << "unset multiplot\n";
    return s.str();
  };
  qrl::write_file_atomic(script_path, script(png));
  qrl::write_file_atomic_with(png, [&](const fs::path& tmp) {
    const fs::path tmp_script = tmp.string() + ".gp";
    qrl::write_file_atomic(tmp_script, script(tmp));
    const std::string cmd = "gnuplot " + shell_quote(tmp_script.string()) + " 2>&1";
    std::string output;
    FILE* pipe = ::popen(cmd.c_str(), "r");
    if (!pipe) throw qrl::Error("cannot run gnuplot");
    char buf[512];
    while (std::fgets(buf, sizeof buf, pipe)) output += buf;
    const int status = ::pclose(pipe);
    std::error_code ec;
    fs::remove(tmp_script, ec);
    if (status != 0) throw qrl::Error("gnuplot failed (status " + std::to_string(status) + "): " + output);
  });
}

struct Flags {
  std::string output = "eval-pose";
  int trials = 200;
  std::uint64_t seed = 1;
  bool no_plot = false;
};

void run(const Flags& f) {
  if (f.output.empty()) throw qrl::UsageError("--output must not be empty");
  std::error_code ec;
  fs::create_directories(f.output, ec);
  if (ec) throw qrl::Error(f.output + ": cannot create the output folder: " + ec.message());
  cv::setNumThreads(1);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Cell> cells;
  std::uint64_t index = 0;
  for (double sigma : kSigmas) {
    for (double distance : kDistances) {
      for (double yaw : kYaws) cells.push_back(run_cell(sigma, distance, yaw, f.trials, f.seed, index++));
    }
    std::cerr << "eval pose: sigma " << sigma << " px done\n";
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string command = "qrlandmark eval pose -o " + f.output + " --trials " + std::to_string(f.trials) +
                              " --seed " + std::to_string(f.seed) + (f.no_plot ? " --no-plot" : "");
  const fs::path dir(f.output);
  const Checks k = checks(cells);
  qrl::write_file_atomic(dir / "pose.csv", csv(cells));
  qrl::write_file_atomic(dir / "pose.md", markdown(cells, k, command, f.trials, seconds));
  if (!f.no_plot) write_plot(dir, cells);
  std::cout << "eval pose: " << cells.size() << " cells x " << f.trials << " trials in " << fixed(seconds, 1)
            << " s\n"
            << "refined within 1.1x CRB (sigma 0.3, Z 0.5-4 m, yaw 0-60): " << k.crb_pass << "/" << k.crb_cells
            << " cells\n"
            << "refined wrong branch <= 0.5% (yaw >= 15): " << k.branch_pass << "/" << k.branch_cells << " cells\n"
            << "wrong branch with `ambiguous` not raised <= 0.5% (yaw >= 15): " << k.unflagged_pass << "/"
            << k.branch_cells << " cells\n"
            << "wrote " << (dir / "pose.csv").string() << " " << (dir / "pose.md").string()
            << (f.no_plot ? "" : " " + (dir / "pose.png").string()) << "\n";
}

const qrl::cli::Registrar registrar(70, [](CLI::App& root) {
  CLI::App& eval = qrl::cli::group(root, "eval", "Evaluations writing CSV");
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = eval.add_subcommand(
      "pose",
      "The pose stage on synthetic corners (sigma x distance x yaw): the paper's closed form, the refined pose, "
      "OpenCV IPPE_SQUARE and the Cramer-Rao bound; CSV, Markdown and a plot");
  cmd->add_option("-o,--output", f->output, "Output folder (created if missing)")->capture_default_str();
  cmd->add_option("--trials", f->trials, "Trials per cell")->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--seed", f->seed, "Seed of the views and the noise")->capture_default_str();
  cmd->add_flag("--no-plot", f->no_plot, "Do not run gnuplot");
  cmd->callback([f] { run(*f); });
});

}  // namespace

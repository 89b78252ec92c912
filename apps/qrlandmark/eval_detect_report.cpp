// `eval detect`: per-cell statistics, the CSV files, the Markdown summary and the gnuplot plots.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include "eval_detect.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::evaldetect {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Linear interpolation between order statistics; NaN for no values.
double quantile(std::vector<double> v, double q) {  // NaN entries (not measured) are left out
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(pos));
  const std::size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - static_cast<double>(i)) * (v[j] - v[i]);
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }

// One CSV line; empty field for NaN (not applicable).
class Row {
 public:
  Row& operator()(double v, int precision = 4) {
    sep();
    if (std::isfinite(v)) {
      std::ostringstream s;
      s << std::setprecision(precision) << v;
      line_ += s.str();
    }
    return *this;
  }
  Row& operator()(int v) {
    sep();
    line_ += std::to_string(v);
    return *this;
  }
  Row& operator()(std::uint64_t v) {
    sep();
    line_ += std::to_string(v);
    return *this;
  }
  Row& operator()(bool v) { return (*this)(v ? 1 : 0); }
  Row& operator()(const std::string& v) {
    sep();
    line_ += v;
    return *this;
  }
  Row& operator()(const char* v) { return (*this)(std::string(v)); }
  std::string str() const { return line_ + "\n"; }

 private:
  void sep() {
    if (!first_) line_ += ",";
    first_ = false;
  }
  std::string line_;
  bool first_ = true;
};

std::string fixed(double v, int decimals) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(decimals) << v;
  return s.str();
}

// ------------------------------------------------------------------ ranges
// The methods of the summary, with the rate each reaches in a cell.
struct Method {
  const char* name;
  double CellStats::*rate;
};
const Method kMethods[] = {{"rings", &CellStats::rings},       {"frame", &CellStats::frame},
                           {"decoded", &CellStats::decoded},   {"AprilTag d1", &CellStats::d1},
                           {"AprilTag d2", &CellStats::d2},    {"zxing", &CellStats::zxing}};
constexpr int kRings = 0, kFrame = 1, kDecoded = 2, kD1 = 3, kD2 = 4, kZxing = 5;

struct Range {
  double near = kNaN;   // smallest sampled distance with >= 90%
  double far = kNaN;    // the 90% crossing beyond the largest sampled distance with >= 90%
  bool far_open = false;  // still >= 90% at the largest distance: far is a lower bound
  bool near_open = false;  // already >= 90% at the smallest distance
};

// `rates` per distance (ascending). The far end is interpolated linearly in log(distance) between
// the largest distance with >= 90% and the next one.
Range range90(const std::vector<double>& d, const std::vector<double>& rates) {
  Range r;
  int last = -1;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (rates[i] >= 0.9) {
      if (!std::isfinite(r.near)) {
        r.near = d[i];
        r.near_open = i == 0;
      }
      last = static_cast<int>(i);
    }
  }
  if (last < 0) return r;
  const auto i = static_cast<std::size_t>(last);
  if (i + 1 == d.size()) {
    r.far = d[i];
    r.far_open = true;
    return r;
  }
  const double f = (rates[i] - 0.9) / (rates[i] - rates[i + 1]);
  r.far = std::exp(std::log(d[i]) + f * (std::log(d[i + 1]) - std::log(d[i])));
  return r;
}

// "12.6", ">=20" (still 90% at the last distance), "12.6 [0.6]" (90% only from 0.6 m: the nearest
// sampled distance with >= 90% when it is not the first), "-" (never 90%).
std::string range_text(const Range& r) {
  if (!std::isfinite(r.far)) return "-";
  const auto num = [](double v) { return v < 1 ? fixed(v, 2) : fixed(v, 1); };
  return (r.far_open ? ">=" : "") + num(r.far) + (r.near_open ? "" : " [" + num(r.near) + "]");
}

std::string ratio_text(const Range& a, const Range& b) {
  if (!std::isfinite(a.far) || !std::isfinite(b.far)) return "-";
  return fixed(a.far / b.far, 2) + (a.far_open && !b.far_open ? "+" : "");
}

std::string series_label(const Series& s) {
  return "yaw " + fixed(s.yaw_deg, 0) + ", blur " + fixed(s.blur_px, 0) + ", noise " + fixed(s.noise_sigma, 0) + ", " +
         (s.clutter ? "clutter" : "flat");
}

// ------------------------------------------------------------------ gnuplot
std::string datablock(const Plan& plan, const std::vector<CellStats>& stats, int series, const std::string& name) {
  std::string out = "$" + name + " << EOD\n# distance rings frame decoded atag_d1 atag_d2 zxing r_ours r_d1 r_d2 t_ours t_d1 t_d2\n";
  for (std::size_t c = 0; c < plan.cells.size(); ++c) {
    if (plan.cells[c].series != series) continue;
    const CellStats& s = stats[c];
    auto v = [](double x) { return std::isfinite(x) ? fixed(x, 5) : std::string("NaN"); };
    out += v(plan.cells[c].distance_m) + " " + v(s.rings) + " " + v(s.frame) + " " + v(s.decoded) + " " + v(s.d1) + " " +
           v(s.d2) + " " + v(s.zxing) + " " + v(s.r_med) + " " + v(s.d1_r_med) + " " + v(s.d2_r_med) + " " + v(s.t_med) +
           " " + v(s.d1_t_med) + " " + v(s.d2_t_med) + "\n";
  }
  return out + "EOD\n";
}

enum class PlotKind { Success, Rotation, Translation };

std::string plot_script(const Plan& plan, const std::vector<CellStats>& stats, const Group& group, PlotKind kind,
                        const std::string& output, bool apriltag) {
  const int n = static_cast<int>(group.series.size());
  const int cols = std::min(3, n), rows = (n + cols - 1) / cols;
  std::ostringstream s;
  s << "set terminal pngcairo size " << 460 * cols << "," << 360 * rows << " font ',9'\n";
  s << "set output '" << output << "'\n";
  for (int i = 0; i < n; ++i) s << datablock(plan, stats, group.series[static_cast<std::size_t>(i)], "s" + std::to_string(i));
  const double dmin = plan.distances.front(), dmax = plan.distances.back();
  s << "set logscale x\nset xrange [" << dmin * 0.9 << ":" << dmax * 1.1 << "]\nset grid\n";
  s << "set xlabel 'distance (m)'\n";
  const char* what = kind == PlotKind::Success ? "success rate" : kind == PlotKind::Rotation ? "median rotation error"
                                                                                              : "median translation error";
  s << "set multiplot layout " << rows << "," << cols << " title '" << what << ": " << group.name << "'\n";
  if (kind == PlotKind::Success) {
    s << "set yrange [0:1.05]\nset ylabel 'success rate'\nset key bottom left\n";
  } else {
    s << "set logscale y\nset yrange [*:*]\nset key top left\n";
    s << (kind == PlotKind::Rotation ? "set ylabel 'rotation error (deg)'\n" : "set ylabel 'translation error (% of distance)'\n");
  }
  for (int i = 0; i < n; ++i) {
    const Series& se = plan.series[static_cast<std::size_t>(group.series[static_cast<std::size_t>(i)])];
    const std::string d = "$s" + std::to_string(i);
    s << "set title '" << series_label(se) << "'\n";
    if (kind == PlotKind::Success) {
      s << "plot " << d << " using 1:2 with linespoints lw 2 pt 7 ps 0.5 title 'rings', " << d
        << " using 1:3 with linespoints lw 2 pt 7 ps 0.5 title 'frame', " << d
        << " using 1:4 with linespoints lw 2 pt 7 ps 0.5 title 'decoded', " << d
        << " using 1:7 with linespoints dt 2 pt 6 ps 0.5 title 'zxing alone'";
      if (apriltag) {
        s << ", " << d << " using 1:5 with linespoints dt 2 pt 4 ps 0.5 title 'AprilTag d1', " << d
          << " using 1:6 with linespoints dt 2 pt 4 ps 0.5 title 'AprilTag d2'";
      }
    } else {
      const int c = kind == PlotKind::Rotation ? 8 : 11;
      s << "plot " << d << " using 1:" << c << " with linespoints lw 2 pt 7 ps 0.5 title 'ours'";
      if (apriltag) {
        s << ", " << d << " using 1:" << c + 1 << " with linespoints dt 2 pt 4 ps 0.5 title 'AprilTag d1', " << d
          << " using 1:" << c + 2 << " with linespoints dt 2 pt 4 ps 0.5 title 'AprilTag d2'";
      }
    }
    s << "\n";
  }
  s << "unset multiplot\nunset output\n";
  return s.str();
}

// Runs gnuplot on `script`; false when gnuplot is missing or fails.
bool run_gnuplot(const std::string& script) {
  FILE* pipe = popen("gnuplot 2>/dev/null", "w");
  if (!pipe) return false;
  const bool written = std::fwrite(script.data(), 1, script.size(), pipe) == script.size();
  const int status = pclose(pipe);
  return written && status == 0;
}

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

}  // namespace

// ------------------------------------------------------------------ statistics
CellStats cell_stats(const std::vector<ImageRecord>& images) {
  CellStats s;
  s.images = static_cast<int>(images.size());
  if (images.empty()) return s;
  const double n = static_cast<double>(images.size());
  std::vector<double> corner, d1_corner, t, r, d2_t, d2_r, d1_t, d1_r, ms, zms, d2ms, d1ms;
  for (const ImageRecord& im : images) {
    s.ring_in_view += im.ring_in_view;
    s.rings += im.ring_found;
    s.frame += im.frame_ok;
    s.decoded += im.decoded;
    s.zxing += im.zxing_ok;
    s.d2 += im.d2.ok;
    s.d1 += im.d1.ok;
    if (im.has_corners) corner.push_back(im.corner_rms_px);
    if (im.d1.found) d1_corner.push_back(im.d1.corner_rms_px);
    if (im.pose.has_pose) {
      ++s.poses;
      t.push_back(im.pose.t_err_pct);
      r.push_back(im.pose.r_err_deg);
      if (im.pose.decidable) {
        ++s.decidable;
        s.wrong += im.pose.wrong_branch;
        s.flagged += im.flagged;
        s.wrong_unflagged += im.pose.wrong_branch && !im.flagged;
      }
    }
    if (im.d2.pose.has_pose) {
      ++s.d2_poses;
      d2_t.push_back(im.d2.pose.t_err_pct);
      d2_r.push_back(im.d2.pose.r_err_deg);
    }
    if (im.d1.pose.has_pose) {
      ++s.d1_poses;
      d1_t.push_back(im.d1.pose.t_err_pct);
      d1_r.push_back(im.d1.pose.r_err_deg);
      if (im.d1.pose.decidable) {
        ++s.d1_decidable;
        s.d1_wrong += im.d1.pose.wrong_branch;
      }
    }
    s.extra += im.extra;
    s.tag_false += im.d1.false_detections + im.d2.false_detections;
    s.ours_on_tag += im.ours_on_tag;
    s.apriltag_on_landmark += im.apriltag_on_landmark;
    ms.push_back(im.ms);
    zms.push_back(im.zxing_ms);
    d2ms.push_back(im.d2.ms);
    d1ms.push_back(im.d1.ms);
  }
  for (double* v : {&s.ring_in_view, &s.rings, &s.frame, &s.decoded, &s.zxing, &s.d2, &s.d1}) *v /= n;
  s.corner_med = median(corner), s.corner_p95 = quantile(corner, 0.95);
  s.d1_corner_med = median(d1_corner), s.d1_corner_p95 = quantile(d1_corner, 0.95);
  s.t_med = median(t), s.r_med = median(r);
  s.d2_t_med = median(d2_t), s.d2_r_med = median(d2_r);
  s.d1_t_med = median(d1_t), s.d1_r_med = median(d1_r);
  s.ms_med = median(ms), s.zxing_ms_med = median(zms), s.d2_ms_med = median(d2ms), s.d1_ms_med = median(d1ms);
  return s;
}

// ------------------------------------------------------------------ report
Report write_report(const std::filesystem::path& dir, const Plan& plan, const std::vector<std::vector<ImageRecord>>& cells,
                    const std::vector<FalsePositiveRecord>& false_positives, bool apriltag, bool plots,
                    const std::string& command_line, double wall_seconds, int threads) {
  Report rep;
  std::vector<CellStats> stats;
  for (const auto& c : cells) stats.push_back(cell_stats(c));
  auto na = [&](double v) { return apriltag ? v : kNaN; };

  // detect_cells.csv
  std::string csv =
      "cell,series,distance_m,yaw_deg,blur_px,noise_sigma,background,images,ring_in_view_rate,rings_rate,frame_rate,"
      "decoded_rate,zxing_rate,atag_d2_rate,atag_d1_rate,corner_rms_med_px,corner_rms_p95_px,atag_d1_corner_rms_med_px,"
      "atag_d1_corner_rms_p95_px,poses,t_err_med_pct,r_err_med_deg,atag_d2_poses,atag_d2_t_err_med_pct,"
      "atag_d2_r_err_med_deg,atag_d1_poses,atag_d1_t_err_med_pct,atag_d1_r_err_med_deg,branch_decidable,"
      "wrong_branch_rate,flagged_rate,wrong_unflagged_rate,atag_d1_wrong_branch_rate,ours_extra_detections,"
      "atag_wrong_id_detections,ours_on_tag_images,atag_d2_on_landmark_images,ours_cpu_ms_med,zxing_cpu_ms_med,"
      "atag_d2_cpu_ms_med,atag_d1_cpu_ms_med\n";
  for (std::size_t c = 0; c < plan.cells.size(); ++c) {
    const Cell& cell = plan.cells[c];
    const Series& se = plan.series[static_cast<std::size_t>(cell.series)];
    const CellStats& s = stats[c];
    const double dec = s.decidable, d1dec = s.d1_decidable;
    csv += Row()(static_cast<int>(c))(se.name)(cell.distance_m)(se.yaw_deg)(se.blur_px)(se.noise_sigma)(
               se.clutter ? "clutter" : "flat")(s.images)(s.ring_in_view)(s.rings)(s.frame)(s.decoded)(s.zxing)(
               na(s.d2))(na(s.d1))(s.corner_med)(s.corner_p95)(s.d1_corner_med)(s.d1_corner_p95)(s.poses)(s.t_med)(
               s.r_med)(s.d2_poses)(s.d2_t_med)(s.d2_r_med)(s.d1_poses)(s.d1_t_med)(s.d1_r_med)(s.decidable)(
               dec > 0 ? s.wrong / dec : kNaN)(dec > 0 ? s.flagged / dec : kNaN)(dec > 0 ? s.wrong_unflagged / dec : kNaN)(
               d1dec > 0 ? s.d1_wrong / d1dec : kNaN)(s.extra)(s.tag_false)(s.ours_on_tag)(s.apriltag_on_landmark)(
               s.ms_med)(s.zxing_ms_med)(na(s.d2_ms_med))(na(s.d1_ms_med))
               .str();
  }
  write_file_atomic(dir / "detect_cells.csv", csv);
  rep.written.push_back(dir / "detect_cells.csv");

  // detect_images.csv
  std::string img =
      "cell,series,distance_m,yaw_deg,blur_px,noise_sigma,background,image,seed,pitch_deg,roll_deg,offset_u_px,"
      "offset_v_px,ring_in_view,frame_in_view,payload_kind,payload_bytes,qr_version,ring_radius_px,frame_side_px,stage,"
      "ring_found,ring_center_err_px,frame_ok,corner_rms_px,corner_max_px,decoded,pose,t_err_pct,r_err_deg,"
      "branch_decidable,wrong_branch,flagged,extra_detections,cpu_ms,zxing_ok,zxing_cpu_ms,tag_id,atag_d2_ok,atag_d2_found,"
      "atag_d2_corner_rms_px,atag_d2_t_err_pct,atag_d2_r_err_deg,atag_d2_wrong_branch,atag_d2_wrong_id,atag_d2_cpu_ms,"
      "atag_d1_ok,atag_d1_found,atag_d1_corner_rms_px,atag_d1_t_err_pct,atag_d1_r_err_deg,atag_d1_wrong_branch,"
      "atag_d1_wrong_id,atag_d1_cpu_ms,ours_on_tag_image,atag_d2_on_landmark_image\n";
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const Cell& cell = plan.cells[c];
    const Series& se = plan.series[static_cast<std::size_t>(cell.series)];
    for (const ImageRecord& r : cells[c]) {
      Row row;
      row(static_cast<int>(c))(se.name)(cell.distance_m)(se.yaw_deg)(se.blur_px)(se.noise_sigma)(
          se.clutter ? "clutter" : "flat")(r.image)(r.seed)(r.pitch_deg)(r.roll_deg)(r.offset_u_px)(r.offset_v_px)(
          r.ring_in_view)(r.frame_in_view)(r.payload_kind)(r.payload_bytes)(r.qr_version)(r.ring_radius_px)(
          r.frame_side_px)(r.stage)(r.ring_found)(r.ring_found ? r.ring_center_err_px : kNaN)(r.frame_ok)(
          r.has_corners ? r.corner_rms_px : kNaN)(r.has_corners ? r.corner_max_px : kNaN)(r.decoded)(r.pose.has_pose)(
          r.pose.has_pose ? r.pose.t_err_pct : kNaN)(r.pose.has_pose ? r.pose.r_err_deg : kNaN)(r.pose.decidable)(
          r.pose.wrong_branch)(r.flagged)(r.extra)(r.ms)(r.zxing_ok)(r.zxing_ms)(r.tag_id);
      for (const TagOutcome* t : {&r.d2, &r.d1}) {
        row(t->ok)(t->found)(t->found ? t->corner_rms_px : kNaN)(t->pose.has_pose ? t->pose.t_err_pct : kNaN)(
            t->pose.has_pose ? t->pose.r_err_deg : kNaN)(t->pose.wrong_branch)(t->false_detections)(na(t->ms));
      }
      row(r.ours_on_tag)(r.apriltag_on_landmark);
      img += row.str();
    }
  }
  write_file_atomic(dir / "detect_images.csv", img);
  rep.written.push_back(dir / "detect_images.csv");

  // false_positives.csv
  std::string fp = "image,clutter_seed,blur_px,noise_sigma,ours_detections,ours_highest_stage,atag_d2_detections,"
                   "atag_d1_detections,ours_cpu_ms,atag_d2_cpu_ms,atag_d1_cpu_ms\n";
  int fp_ours = 0, fp_d2 = 0, fp_d1 = 0;
  for (const FalsePositiveRecord& f : false_positives) {
    fp += Row()(f.image)(f.clutter_seed)(f.blur_px)(f.noise_sigma)(f.ours)(f.ours_stage)(f.apriltag_d2)(f.apriltag_d1)(
              f.ms)(na(f.d2_ms))(na(f.d1_ms))
              .str();
    fp_ours += f.ours, fp_d2 += f.apriltag_d2, fp_d1 += f.apriltag_d1;
  }
  write_file_atomic(dir / "false_positives.csv", fp);
  rep.written.push_back(dir / "false_positives.csv");

  // ---------------------------------------------------------------- summary
  std::ostringstream md;
  int total_images = 0;
  for (const auto& c : cells) total_images += static_cast<int>(c.size());
  md << "### Largest distance (m) with >= 90% success\n\n";
  md << "Each entry is the far 90% crossing (interpolated in log distance after the last sampled distance with >= "
        "90%); `>=`: still 90% at the last distance; `[x]`: 90% only from x m (the nearest sampled distance with >= "
        "90%, when it is not the first); `-`: never 90%. Ratios: of the far ends (`+`: ours a lower bound). "
     << plan.images_per_cell << " images per cell, " << total_images << " landmark images, " << plan.distances.size()
     << " distances from " << plan.distances.front() << " to " << plan.distances.back() << " m.\n\n";
  md << "| group | yaw | blur | noise | bg | rings | frame | decoded | AprilTag d1 | AprilTag d2 | zxing | rings/d1 | "
        "frame/d1 | decoded/zxing |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  // Ranges per series.
  std::vector<std::array<Range, 6>> ranges(plan.series.size());
  for (std::size_t si = 0; si < plan.series.size(); ++si) {
    std::vector<double> d;
    std::array<std::vector<double>, 6> rates;
    for (std::size_t c = 0; c < plan.cells.size(); ++c) {
      if (plan.cells[c].series != static_cast<int>(si)) continue;
      d.push_back(plan.cells[c].distance_m);
      for (int m = 0; m < 6; ++m) rates[static_cast<std::size_t>(m)].push_back(stats[c].*kMethods[m].rate);
    }
    for (int m = 0; m < 6; ++m) ranges[si][static_cast<std::size_t>(m)] = range90(d, rates[static_cast<std::size_t>(m)]);
  }
  for (const Group& g : plan.groups) {
    for (int si : g.series) {
      const Series& se = plan.series[static_cast<std::size_t>(si)];
      const auto& R = ranges[static_cast<std::size_t>(si)];
      md << "| " << g.name << " | " << se.yaw_deg << " | " << se.blur_px << " | " << se.noise_sigma << " | "
         << (se.clutter ? "clutter" : "flat");
      for (int m = 0; m < 6; ++m) md << " | " << ((m == kD1 || m == kD2) && !apriltag ? "n/a" : range_text(R[m]));
      md << " | " << ratio_text(R[kRings], R[kD1]) << " | " << ratio_text(R[kFrame], R[kD1]) << " | "
         << ratio_text(R[kDecoded], R[kZxing]) << " |\n";
    }
  }

  // Targets.
  md << "\n### Targets\n\n";
  auto ratio_target = [&](int a, int b, double want, double max_yaw, const char* what) {
    int met = 0, n = 0;
    double worst = std::numeric_limits<double>::infinity();
    std::string worst_name = "-";
    for (std::size_t si = 0; si < plan.series.size(); ++si) {
      if (plan.series[si].yaw_deg > max_yaw) continue;
      const Range& ra = ranges[si][static_cast<std::size_t>(a)];
      const Range& rb = ranges[si][static_cast<std::size_t>(b)];
      if (!std::isfinite(rb.far)) continue;  // the peer never reaches 90%: no ratio
      ++n;
      const double q = std::isfinite(ra.far) ? ra.far / rb.far : 0.0;
      if (q >= want) ++met;
      if (q < worst) worst = q, worst_name = plan.series[si].name;
    }
    // "met in 14 of 20 series": the count is of the series that meet it (it read "not met in 14 of
    // 20", as if 14 had failed).
    md << "- " << what << " >= " << want << "x: " << (n > 0 && met == n ? "**met**" : "**not met**") << ": met in "
       << met << " of " << n << " series (worst " << (n ? fixed(worst, 2) : "-") << " in " << worst_name << ")\n";
  };
  if (apriltag) {
    ratio_target(kRings, kD1, 1.5, 90, "rings range / AprilTag d1 range");
    ratio_target(kFrame, kD1, 1.2, 90, "frame range / AprilTag d1 range");
  }
  ratio_target(kDecoded, kZxing, 1.3, 45, "decoded range / zxing range at yaw 0-45");
  if (apriltag) {
    // Median rotation error where both reach (>= 50% success in the cell).
    int met = 0, n = 0;
    double worst = 0;
    std::string worst_cell = "-";
    for (std::size_t c = 0; c < plan.cells.size(); ++c) {
      const CellStats& s = stats[c];
      if (!(s.frame >= 0.5 && s.d1 >= 0.5) || !std::isfinite(s.r_med) || !std::isfinite(s.d1_r_med)) continue;
      ++n;
      const double q = s.r_med / std::max(1e-9, s.d1_r_med);
      if (q <= 0.5) ++met;
      if (q > worst) {
        worst = q;
        worst_cell = plan.series[static_cast<std::size_t>(plan.cells[c].series)].name + " at " +
                     fixed(plan.cells[c].distance_m, 2) + " m";
      }
    }
    md << "- median rotation error <= 0.5x AprilTag d1's where both reach (frame and AprilTag d1 >= 50%): "
       << (n > 0 && met == n ? "**met**" : "**not met**") << ": met in " << met << " of " << n << " cells (worst ratio "
       << fixed(worst, 2) << " in " << worst_cell << ")\n";
  }
  {
    int dec = 0, wrong = 0, unflagged = 0, flagged = 0;
    for (std::size_t c = 0; c < plan.cells.size(); ++c) {
      if (plan.series[static_cast<std::size_t>(plan.cells[c].series)].yaw_deg < 15) continue;
      dec += stats[c].decidable, wrong += stats[c].wrong, unflagged += stats[c].wrong_unflagged;
      flagged += stats[c].flagged;
    }
    const double rate = dec ? 100.0 * wrong / dec : kNaN;
    md << "- wrong ambiguity branch at yaw >= 15 <= 0.5%: " << (dec && rate <= 0.5 ? "**met**" : "**not met**") << ": "
       << wrong << " of " << dec << " poses (" << fixed(rate, 2) << "%), " << unflagged << " of them not flagged; "
       << flagged << " poses flagged ambiguous (" << fixed(dec ? 100.0 * flagged / dec : kNaN, 1) << "%)\n";
  }
  {
    const double n = static_cast<double>(false_positives.size());
    md << "- 0 false detections per 1000 clutter images: " << (fp_ours == 0 ? "**met**" : "**not met**") << ": ours "
       << fp_ours << " in " << false_positives.size() << " images (" << fixed(n > 0 ? 1000.0 * fp_ours / n : kNaN, 1)
       << " per 1000)";
    if (apriltag) md << "; AprilTag d2 " << fp_d2 << ", d1 " << fp_d1;
    int on_tag = 0, on_lm = 0, extra = 0, wrong_id = 0;
    for (const auto& s : stats) on_tag += s.ours_on_tag, on_lm += s.apriltag_on_landmark, extra += s.extra, wrong_id += s.tag_false;
    md << ". Also: our detections in the " << total_images << " tag images " << on_tag
       << ", AprilTag d2's in the landmark images " << on_lm << ", our extra detections in landmark images " << extra
       << ", AprilTag wrong-id detections in tag images " << wrong_id << "\n";
  }
  {
    std::vector<double> ours, zx, d2, d1;
    for (const auto& c : cells) {
      for (const ImageRecord& r : c) ours.push_back(r.ms), zx.push_back(r.zxing_ms), d2.push_back(r.d2.ms), d1.push_back(r.d1.ms);
    }
    md << "- CPU time per 640x480 landmark image (median over all images, thread CPU time; bench/detect_bench.cpp is "
          "the reference): ours "
       << fixed(median(ours), 2) << " ms, zxing alone " << fixed(median(zx), 2) << " ms";
    if (apriltag) md << ", AprilTag d2 " << fixed(median(d2), 2) << " ms, d1 " << fixed(median(d1), 2) << " ms";
    md << "\n";
  }
  md << "\nRun: `" << command_line << "` (" << fixed(wall_seconds, 0) << " s wall, " << threads << " thread"
     << (threads > 1 ? "s" : "") << ").\n";
  rep.summary_markdown = md.str();
  write_file_atomic(dir / "detect_summary.md", rep.summary_markdown);
  rep.written.push_back(dir / "detect_summary.md");

  // ---------------------------------------------------------------- plots
  if (plots) {
    if (!have_gnuplot()) {
      rep.warnings.push_back("gnuplot not found: no plots written");
      return rep;
    }
    struct Plot {
      const Group* group;
      PlotKind kind;
      std::filesystem::path png;
    };
    std::vector<Plot> todo;
    std::string all_scripts;
    for (const Group& g : plan.groups) {
      const std::pair<PlotKind, std::string> kinds[] = {{PlotKind::Success, "success_"},
                                                        {PlotKind::Rotation, "rotation_"},
                                                        {PlotKind::Translation, "translation_"}};
      for (const auto& [kind, prefix] : kinds) {
        if (kind != PlotKind::Success && g.file_stem != "yaw_sharp" && g.file_stem != "yaw_realistic") continue;
        todo.push_back({&g, kind, dir / (prefix + g.file_stem + ".png")});
        all_scripts += plot_script(plan, stats, g, kind, todo.back().png.string(), apriltag);
      }
    }
    // The script first: it reproduces every plot (gnuplot detect_plots.gp) and helps when one fails.
    write_file_atomic(dir / "detect_plots.gp", all_scripts);
    rep.written.push_back(dir / "detect_plots.gp");
    for (const Plot& p : todo) {
      try {
        write_file_atomic_with(p.png, [&](const std::filesystem::path& tmp) {
          if (!run_gnuplot(plot_script(plan, stats, *p.group, p.kind, tmp.string(), apriltag))) {
            throw Error("gnuplot failed (script in " + (dir / "detect_plots.gp").string() + ")");
          }
        });
        rep.written.push_back(p.png);
      } catch (const Error& e) {
        rep.warnings.push_back(p.png.string() + ": " + e.what());
      }
    }
  }
  return rep;
}

}  // namespace qrl::evaldetect

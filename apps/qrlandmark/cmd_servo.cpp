// `qrlandmark servo simulate` and `qrlandmark eval servo` (docs/servo.md).
//
// servo simulate: one closed-loop run; writes DIR/steps.csv (every frame), DIR/summary.json and the
// plots (gnuplot, PNG and SVG): controls.*, camera_path_3d.*, image_corners.*, top_down.*.
// eval servo: Monte Carlo over random starts, eye-gaze law against the IBVS baseline, with the same
// starts; writes runs.csv and summary.md.
// Exit codes: 0 done; 1 runtime failure (gnuplot missing or failing, a failed write); 2 usage error.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "servo_plots.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/sim.hpp"

namespace {

namespace fs = std::filesystem;
using qrl::UsageError;
namespace sim = qrl::sim;
using qrl::cli::csv_steps;
using qrl::cli::plot_script;
using qrl::cli::run_gnuplot;

const char* kDefaultPayload =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

nlohmann::json summary(const sim::Result& r) {
  return {{"status", sim::to_string(r.status)},
          {"decoded_payload", r.decoded_payload},
          {"final_position_error_m", r.final_position_error_m},
          {"final_heading_error_deg", r.final_heading_error_deg},
          {"path_length_m", r.path_length_m},
          {"straight_line_m", r.straight_line_m},
          {"frames", r.frames},
          {"frames_corner_outside", r.frames_corner_outside},
          {"sim_time_s", r.sim_time_s},
          {"wall_time_s", r.wall_time_s},
          {"render_wall_s", r.render_wall_s},
          {"detect_wall_s", r.detect_wall_s}};
}

struct SimFlags {
  std::vector<double> start;
  double landmark_yaw = 0;
  std::string controller = "eye-gaze";
  std::string payload = kDefaultPayload;
  std::uint64_t seed = 1;
  std::string output;
};

sim::Controller parse_controller(const std::string& c) {
  if (c == "eye-gaze") return sim::Controller::EyeGaze;
  if (c == "ibvs") return sim::Controller::Ibvs;
  std::ostringstream why;
  why << "--controller '" << c << "': expected eye-gaze or ibvs";
  throw UsageError(why.str());
}

void simulate(const SimFlags& f) {
  if (f.start.size() != 3) throw UsageError("--start: expected X,Y,YAW_DEG");
  for (double v : f.start)
    if (!std::isfinite(v)) throw UsageError("--start: values must be finite");
  if (!std::isfinite(f.landmark_yaw) || std::abs(f.landmark_yaw) >= 90)
    throw UsageError("--landmark-yaw: must be in (-90, 90) degrees");
  sim::Options opt;
  opt.controller = parse_controller(f.controller);
  opt.seed = f.seed;
  // The landmark at the origin, turned by --landmark-yaw about its vertical axis.
  const sim::Scene scene{{{f.payload, {0, 0, qrl::deg2rad(f.landmark_yaw)}}}};
  const qrl::robot::Pose2 start{f.start[0], f.start[1], qrl::deg2rad(f.start[2])};
  const fs::path dir = f.output;
  fs::create_directories(dir);
  const sim::Result r = sim::approach(scene, 0, start, opt);
  qrl::write_file_atomic(dir / "steps.csv", csv_steps(r));
  run_gnuplot(dir, plot_script(r, scene, 0, opt.setup));
  qrl::write_file_atomic(dir / "summary.json", summary(r).dump(2) + "\n");
  std::cerr << "qrlandmark: " << sim::to_string(r.status) << " after " << r.sim_time_s << " s (" << r.wall_time_s
            << " s wall: imaging " << r.render_wall_s << " s, detector " << r.detect_wall_s << " s); wrote " << dir.string() << "\n";
}

// ------------------------------------------------------------------------ eval servo

struct EvalFlags {
  int starts = 500;
  std::uint64_t seed = 1;
  std::string output;
};

struct Row {
  int id = 0;
  double distance = 0, landmark_yaw_deg = 0, heading_offset_deg = 0;
  sim::Result r;
};

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

void eval_servo(const EvalFlags& f) {
  if (f.starts < 1) throw UsageError("--starts must be >= 1");
  const fs::path dir = f.output;
  fs::create_directories(dir);
  std::mt19937_64 rng(f.seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::ostringstream csv;
  csv.precision(6);
  csv << "id,controller,distance_m,landmark_yaw_deg,heading_offset_deg,status,decoded,final_position_error_m,"
         "final_heading_error_deg,path_length_m,straight_line_m,path_ratio,time_to_decode_s,frames,"
         "frames_corner_outside,recoveries,sim_time_s,wall_time_s\n";
  std::vector<Row> rows[2];
  const qrl::servo::Setup setup;
  const qrl::servo::FovOptions fov;
  for (int i = 0; i < f.starts; ++i) {
    // The start: 1-5 m from the landmark, which is turned by -60..60 deg from the line of sight; the
    // heading within 80% of the bearing bound, so the landmark starts in view.
    const double d = 1 + 4 * U(rng), yaw = -60 + 120 * U(rng), frac = -0.8 + 1.6 * U(rng);
    const qrl::robot::Pose2 s0{d, 0, qrl::kPi};
    const double bound = qrl::servo::bearing_bound(setup, fov, qrl::servo::landmark_bearing(setup, s0).range);
    const qrl::robot::Pose2 start{d, 0, qrl::robot::wrap_angle(qrl::kPi + frac * bound)};
    const sim::Scene scene{{{kDefaultPayload, {0, 0, qrl::deg2rad(yaw)}}}};
    for (int c = 0; c < 2; ++c) {
      sim::Options opt;
      opt.controller = c == 0 ? sim::Controller::EyeGaze : sim::Controller::Ibvs;
      opt.seed = f.seed * 100003 + i;
      opt.keep_steps = false;
      Row row{i, d, yaw, qrl::rad2deg(frac * bound), sim::approach(scene, 0, start, opt)};
      const sim::Result& r = row.r;
      const bool ok = r.status == sim::Status::Reached && r.decoded_payload == kDefaultPayload;
      csv << i << ',' << sim::to_string(opt.controller) << ',' << d << ',' << yaw << ',' << row.heading_offset_deg
          << ',' << sim::to_string(r.status) << ',' << (ok ? 1 : 0) << ',' << r.final_position_error_m << ','
          << r.final_heading_error_deg << ',' << r.path_length_m << ',' << r.straight_line_m << ','
          << r.path_length_m / std::max(1e-9, r.straight_line_m) << ',' << r.time_to_decode_s << ',' << r.frames
          << ',' << r.frames_corner_outside << ',' << r.recoveries << ',' << r.sim_time_s << ',' << r.wall_time_s
          << '\n';
      rows[c].push_back(std::move(row));
    }
    if ((i + 1) % 10 == 0) {
      std::cerr << "eval servo: " << i + 1 << "/" << f.starts << " starts\n";
      qrl::write_file_atomic(dir / "runs.partial.csv", csv.str());  // progress, replaced by runs.csv at the end
    }
  }
  qrl::write_file_atomic(dir / "runs.csv", csv.str());
  fs::remove(dir / "runs.partial.csv");

  std::ostringstream md;
  md.precision(3);
  md << "| controller | starts | decoded | pos. error median / p95 / max (m) | heading error median / p95 / max "
        "(deg) | path ratio median / p95 | time to decode median (s) | frames with a corner outside (total, runs) "
        "| wall per run median (s) |\n|---|---|---|---|---|---|---|---|---|\n";
  for (int c = 0; c < 2; ++c) {
    std::vector<double> pe, he, ratio, ttd, wall;
    int decoded = 0, outside = 0, outside_runs = 0;
    for (const Row& row : rows[c]) {
      const sim::Result& r = row.r;
      const bool ok = r.status == sim::Status::Reached && r.decoded_payload == kDefaultPayload;
      decoded += ok;
      outside += r.frames_corner_outside;
      outside_runs += r.frames_corner_outside > 0;
      wall.push_back(r.wall_time_s);
      if (r.straight_line_m > 0) ratio.push_back(r.path_length_m / r.straight_line_m);
      if (ok) {
        pe.push_back(r.final_position_error_m);
        he.push_back(r.final_heading_error_deg);
        ttd.push_back(r.time_to_decode_s);
      }
    }
    const double n = static_cast<double>(rows[c].size());
    md << "| " << (c == 0 ? "eye-gaze + look-and-move (ours)" : "IBVS, 4 corners, L at the desired pose") << " | "
       << rows[c].size() << " | " << decoded << " (" << 100.0 * decoded / n << "%) | " << median(pe) << " / "
       << percentile(pe, 0.95) << " / " << (pe.empty() ? NAN : *std::max_element(pe.begin(), pe.end())) << " | "
       << median(he) << " / " << percentile(he, 0.95) << " / "
       << (he.empty() ? NAN : *std::max_element(he.begin(), he.end())) << " | " << median(ratio) << " / "
       << percentile(ratio, 0.95) << " | " << median(ttd) << " | " << outside << ", " << outside_runs << " | "
       << median(wall) << " |\n";
  }
  md << "\nErrors over the decoded runs, of the true final pose against the desired pose; path ratio = path length / "
        "straight-line distance from the start to the desired pose.\n";
  qrl::write_file_atomic(dir / "summary.md", md.str());
  std::cout << md.str();
}

const qrl::cli::Registrar registrar(75, [](CLI::App& root) {
  {
    auto f = std::make_shared<SimFlags>();
    CLI::App& servo = qrl::cli::group(root, "servo", "Visual servoing: closed-loop simulation");
    CLI::App* cmd = servo.add_subcommand("simulate", "One closed-loop approach with rendering and detection");
    cmd->add_option("--start", f->start,
                    "X,Y,YAW_DEG: the robot's start in the landmark's floor frame (origin under the landmark, x out "
                    "of its face, y to its left, z up; metres, degrees)")
        ->delimiter(',')
        ->required();
    cmd->add_option("--landmark-yaw", f->landmark_yaw,
                    "Turn the landmark about its vertical axis by this many degrees (the start stays in the "
                    "unturned frame)")
        ->capture_default_str();
    cmd->add_option("--controller", f->controller, "eye-gaze (ours) or ibvs (the baseline)")->capture_default_str();
    cmd->add_option("--payload", f->payload, "The landmark's payload text");
    cmd->add_option("--seed", f->seed, "Seed of the odometry and image noise")->capture_default_str();
    cmd->add_option("-o,--output", f->output, "Output folder")->required();
    cmd->callback([f] { simulate(*f); });
  }
  {
    auto f = std::make_shared<EvalFlags>();
    CLI::App& eval = qrl::cli::group(root, "eval", "Evaluations writing CSV");
    CLI::App* cmd = eval.add_subcommand("servo", "Monte Carlo of the approach: eye-gaze law against IBVS");
    cmd->add_option("--starts", f->starts, "Number of random starts (each run with both controllers)")
        ->capture_default_str();
    cmd->add_option("--seed", f->seed, "Seed of the starts and the noise")->capture_default_str();
    cmd->add_option("-o,--output", f->output, "Output folder (runs.csv, summary.md)")->required();
    cmd->callback([f] { eval_servo(*f); });
  }
});

}  // namespace

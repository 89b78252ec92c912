// `qrlandmark eval tour`: the demo's tour over several seeds (image noise and odometry errors), one
// CSV row per landmark per run and a summary (docs/tour.md, docs/results.md).
//   DIR/landmarks.csv  seed, landmark, kind, read, exact, map_position_error_m, map_facing_error_deg, approaches
//   DIR/runs.csv       seed, read, total, collisions, min_clearance_m, grid_agreement, max_room_error_m,
//                      max_room_error_unsnapped_m, max_drift_deg, relocalisations, max_localisation_error_m,
//                      max_localisation_error_deg, sim_time_s, cpu_time_s
//   DIR/summary.md     medians and worst cases
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/tour.hpp"

namespace qrl::cli {
namespace {
namespace fs = std::filesystem;

struct Flags {
  std::string output;
  std::string scenario;
  int seeds = 10;
  std::uint64_t first_seed = 1;
  double odometry_scale = 1.0;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void run(const Flags& f) {
  const tour::Scenario s = f.scenario.empty() ? tour::default_scenario() : tour::load_scenario(f.scenario);
  if (!(f.odometry_scale >= 0 && f.odometry_scale <= 10)) throw UsageError("--odometry-errors: must be in [0, 10]");
  fs::create_directories(f.output);
  std::ostringstream lm, runs;
  lm << "seed,landmark,kind,read,exact,map_position_error_m,map_facing_error_deg,approaches\n";
  runs << "seed,read,total,collisions,min_clearance_m,grid_agreement,max_room_error_m,max_room_error_unsnapped_m,"
          "max_drift_deg,relocalisations,max_localisation_error_m,max_localisation_error_deg,sim_time_s,cpu_time_s\n";
  std::vector<double> obj_err, obj_facing, read_share, cpu, agreement, room_err;
  int all_read = 0, collisions = 0;
  for (int k = 0; k < f.seeds; ++k) {
    const std::uint64_t seed = f.first_seed + k;
    tour::TourOptions o;
    o.seed = seed;
    o.keep_frames = 0;
    o.sim.odometry = o.sim.odometry.scaled(f.odometry_scale);
    const tour::TourResult r = tour::run(s, o);
    for (std::size_t i = 0; i < s.landmarks.size(); ++i) {
      bool read = false, exact = false;
      int approaches = 0;
      double pe = -1, fe = -1;
      for (const tour::Approach& a : r.approaches) {
        if (a.landmark != i) continue;
        ++approaches;
        if (a.read) {
          read = true;
          exact = a.payload_text == s.payload_text(i);
          pe = a.position_error_m;
          fe = a.heading_error_deg;
        }
      }
      const bool object = s.landmarks[i].kind == map::LandmarkKind::Object;
      if (object && read && pe >= 0) {
        obj_err.push_back(pe);
        obj_facing.push_back(fe);
      }
      lm << seed << ',' << s.label(i) << ',' << (object ? "object" : "navigation") << ',' << read << ',' << exact << ','
         << pe << ',' << fe << ',' << approaches << '\n';
    }
    double max_room = 0, max_unsnapped = 0, max_drift = 0, max_loc = 0, max_loc_deg = 0;
    int reloc = 0;
    for (const tour::RoomVisit& v : r.visits) {
      max_room = std::max(max_room, v.room_error_m);
      max_unsnapped = std::max(max_unsnapped, v.room_error_unsnapped_m);
      max_drift = std::max(max_drift, v.drift_deg);
      max_loc = std::max(max_loc, v.localisation_error_m);
      max_loc_deg = std::max(max_loc_deg, v.localisation_error_deg);
      reloc += v.relocalisations;
    }
    room_err.push_back(max_room);
    const int nread = r.landmarks_read();
    all_read += nread == static_cast<int>(s.landmarks.size());
    collisions += r.collisions;
    read_share.push_back(static_cast<double>(nread) / s.landmarks.size());
    cpu.push_back(r.cpu_s);
    agreement.push_back(r.grid_agreement);
    runs << seed << ',' << nread << ',' << s.landmarks.size() << ',' << r.collisions << ',' << r.min_clearance_m << ','
         << r.grid_agreement << ',' << max_room << ',' << max_unsnapped << ',' << max_drift << ',' << reloc << ','
         << max_loc << ',' << max_loc_deg << ',' << r.sim_time_s << ',' << r.cpu_s << '\n';
    std::cerr << "eval tour: seed " << seed << ": " << nread << " of " << s.landmarks.size() << " read, "
              << r.cpu_s << " s CPU\n";
  }
  std::sort(obj_err.begin(), obj_err.end());
  std::ostringstream md;
  md << "# eval tour: " << s.name << ", " << f.seeds << " seeds from " << f.first_seed << ", odometry errors x"
     << f.odometry_scale << "\n\n"
     << "| figure | value |\n|---|---|\n"
     << "| runs with every landmark read | " << all_read << " / " << f.seeds << " |\n"
     << "| landmarks read, median share per run | " << median(read_share) << " |\n"
     << "| object landmarks placed | " << obj_err.size() << " |\n"
     << "| their map position error, median / 90th percentile / max (m) | " << median(obj_err) << " / "
     << (obj_err.empty() ? std::nan("") : obj_err[static_cast<std::size_t>(0.9 * (obj_err.size() - 1))]) << " / "
     << (obj_err.empty() ? std::nan("") : obj_err.back()) << " |\n"
     << "| their facing error, median (deg) | " << median(obj_facing) << " |\n"
     << "| worst room placement error per run, median (m) | " << median(room_err) << " |\n"
     << "| home grid agreement, median | " << median(agreement) << " |\n"
     << "| collision steps, all runs | " << collisions << " |\n"
     << "| CPU time per tour, median (s) | " << median(cpu) << " |\n";
  write_file_atomic(fs::path(f.output) / "landmarks.csv", lm.str());
  write_file_atomic(fs::path(f.output) / "runs.csv", runs.str());
  write_file_atomic(fs::path(f.output) / "summary.md", md.str());
  std::cout << md.str();
}

const Registrar registrar(76, [](CLI::App& root) {
  CLI::App& eval = group(root, "eval", "Evaluations writing CSV");
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = eval.add_subcommand("tour", "The demo's tour over several seeds: landmarks read, map errors, time");
  cmd->add_option("-o,--output", f->output, "Output folder (landmarks.csv, runs.csv, summary.md)")->required();
  cmd->add_option("--scenario", f->scenario, "Scenario YAML (default: the compiled-in home)");
  cmd->add_option("--seeds", f->seeds, "Number of runs")->capture_default_str()->check(CLI::Range(1, 10000));
  cmd->add_option("--first-seed", f->first_seed, "Seed of the first run")->capture_default_str();
  cmd->add_option("--odometry-errors", f->odometry_scale, "Scale of the simulated odometry errors")->capture_default_str();
  cmd->callback([f] { run(*f); });
});

}  // namespace
}  // namespace qrl::cli

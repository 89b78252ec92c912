// `qrlandmark demo [--scenario FILE] [-o DIR]`: the main job a new user runs first (docs/tour.md).
// Reads the scenario (the compiled-in home by default), prints every landmark at true scale, runs the
// tour (search, approach, read, localise, map) with the real detector on rendered images, and writes
// the maps, the plots, annotated frames and a report measured against the ground truth.
//
// Output folder (default out/demo/), built in DIR.partial-PID and renamed into place at the end, so
// a failed run leaves the previous output as it was:
//   report.md, report.html      the report (the HTML page embeds its images)
//   semantic_map.json            the global semantic map (docs/maps.md schema), map frame {M}
//   tour.json                    every measured figure of the tour (visits, approaches, errors)
//   maps/ROOM.yaml|pgm|png       each room's grid from its navigation landmark (room frame, map_server)
//   maps/home.yaml|pgm|png       the rooms' grids merged in {M}
//   landmarks/LABEL.pdf|png      the printable landmarks (PDF at true scale) and a preview
//   approaches/NN_LABEL/         steps.csv, summary.json, controls|camera_path_3d|image_corners|top_down .png/.svg
//   frames/NN.png                annotated camera frames (search views, reading poses)
//   tour_path.png|svg            the true and believed paths over the true home
// Exit codes: 0 done; 1 a malformed scenario (message names file:line:column) or a failed write; 2 usage.
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/tour.hpp"
#include "servo_plots.hpp"

namespace qrl::cli {
namespace {
namespace fs = std::filesystem;

std::string fmt(double v, int digits = 2) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

std::string slug(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

std::string base64(const std::string& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned n = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += {k[n >> 18], k[(n >> 12) & 63], k[(n >> 6) & 63], k[n & 63]};
  }
  if (i + 1 == bytes.size()) {
    const unsigned n = static_cast<unsigned char>(bytes[i]) << 16;
    out += {k[n >> 18], k[(n >> 12) & 63], '=', '='};
  } else if (i + 2 == bytes.size()) {
    const unsigned n = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8);
    out += {k[n >> 18], k[(n >> 12) & 63], k[(n >> 6) & 63], '='};
  }
  return out;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_png_mat(const fs::path& path, const cv::Mat& img) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", img, bytes)) throw Error("PNG encoding failed for " + path.string());
  write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

// The gnuplot script of the tour's top-down figure: rooms, furniture, landmarks, both paths (world frame).
std::string tour_plot_script(const tour::Scenario& s) {
  std::ostringstream g;
  g << "set datafile separator ','\n$rooms << EOD\n";
  for (const tour::Room& r : s.rooms) {
    const Eigen::Vector2d a = r.origin, b = r.origin + r.size;
    g << a.x() << ',' << a.y() << '\n' << b.x() << ',' << a.y() << '\n' << b.x() << ',' << b.y() << '\n'
      << a.x() << ',' << b.y() << '\n' << a.x() << ',' << a.y() << "\n\n";
  }
  g << "EOD\n$furniture << EOD\n";
  for (const tour::Room& r : s.rooms)
    for (const tour::Obstacle& o : r.obstacles) {
      const Eigen::Vector2d a = r.origin + o.centre - o.size / 2, b = r.origin + o.centre + o.size / 2;
      g << a.x() << ',' << a.y() << '\n' << b.x() << ',' << a.y() << '\n' << b.x() << ',' << b.y() << '\n'
        << a.x() << ',' << b.y() << '\n' << a.x() << ',' << a.y() << "\n\n";
    }
  g << "EOD\n$doors << EOD\n";
  for (const tour::Door& d : s.doors) g << d.centre.x() << ',' << d.centre.y() << '\n';
  g << "EOD\n";
  const std::string terms[2][2] = {{"pngcairo size 1400,600", ".png"}, {"svg size 1400,600", ".svg"}};
  for (const auto& t : terms) {
    g << "set terminal " << t[0] << "\nset output 'tour_path" << t[1] << "'\n"
      << "set title 'The tour: true path (blue), believed path (orange, once localised), landmarks true (x) and mapped (o)'\n"
      << "set xlabel 'x (m)'\nset ylabel 'y (m)'\nset size ratio -1\nset key outside right\nset grid\n"
      << "plot $rooms using 1:2 with lines lw 3 lc rgb 'black' title 'walls', "
      << "$furniture using 1:2 with lines lw 2 lc rgb '#cc7a00' title 'furniture', "
      << "$doors using 1:2 with points pt 5 ps 1.5 lc rgb 'green' title 'doors', "
      << "'path_true.csv' using 1:2 with lines lw 1.5 lc rgb '#1f77b4' title 'true path', "
      << "'path_believed.csv' using 1:2 with lines lw 1 dt 2 lc rgb '#ff7f0e' title 'believed path', "
      << "'landmarks.csv' using 1:2 with points pt 2 ps 2 lw 2 lc rgb 'red' title 'landmarks (truth)', "
      << "'landmarks.csv' using 3:4 with points pt 6 ps 2 lw 2 lc rgb 'dark-green' title 'landmarks (mapped)'\n";
  }
  return g.str();
}

struct Report {
  std::ostringstream md, html;
  void heading(const std::string& h, int level = 2) {
    md << "\n" << std::string(level, '#') << " " << h << "\n\n";
    html << "<h" << level << ">" << h << "</h" << level << ">\n";
  }
  void para(const std::string& p) {
    md << p << "\n\n";
    html << "<p>" << p << "</p>\n";
  }
  void table(const std::vector<std::string>& head, const std::vector<std::vector<std::string>>& rows) {
    md << "|";
    for (const auto& h : head) md << " " << h << " |";
    md << "\n|";
    for (std::size_t i = 0; i < head.size(); ++i) md << "---|";
    md << "\n";
    html << "<table><tr>";
    for (const auto& h : head) html << "<th>" << h << "</th>";
    html << "</tr>\n";
    for (const auto& r : rows) {
      md << "|";
      html << "<tr>";
      for (const auto& c : r) {
        md << " " << c << " |";
        html << "<td>" << c << "</td>";
      }
      md << "\n";
      html << "</tr>\n";
    }
    md << "\n";
    html << "</table>\n";
  }
  void image(const fs::path& root, const std::string& rel, const std::string& caption, int width = 640) {
    md << "![" << caption << "](" << rel << ")\n\n";
    html << "<figure><img style=\"max-width:" << width << "px;width:100%\" src=\"data:image/png;base64,"
         << base64(read_bytes(root / rel)) << "\"><figcaption>" << caption << "</figcaption></figure>\n";
  }
};

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else o += c;
  }
  return o;
}

void write_outputs(const tour::Scenario& s, const tour::TourResult& r, const fs::path& dir, bool plots) {
  // Printable landmarks.
  fs::create_directories(dir / "landmarks");
  for (std::size_t i = 0; i < s.landmarks.size(); ++i) {
    const marker::Pattern pattern(s.payload_text(i));
    marker::write_pdf(pattern, dir / "landmarks" / (slug(s.label(i)) + ".pdf"));
    marker::write_png(pattern, dir / "landmarks" / (slug(s.label(i)) + ".png"), 100);
  }
  // Maps.
  fs::create_directories(dir / "maps");
  std::vector<std::string> room_files;
  for (std::size_t v = 0; v < r.visits.size(); ++v) {
    const tour::RoomVisit& vis = r.visits[v];
    if (!vis.grid) continue;
    const std::string name = slug(vis.name.empty() ? "room" + std::to_string(v + 1) : vis.name);
    map::PreviewOptions po;
    po.map_T_landmark = vis.grid->map_T_landmark;
    po.labels = vis.grid->labels;
    map::write_map(vis.grid->grid, dir / "maps" / name, po);
    room_files.push_back(name);
  }
  if (r.home_grid) map::write_map(*r.home_grid, dir / "maps" / "home");
  map::save_semantic_map(dir / "semantic_map.json", r.semantic);

  // Approaches.
  fs::create_directories(dir / "approaches");
  std::vector<std::string> approach_dirs;
  for (std::size_t k = 0; k < r.approaches.size(); ++k) {
    const tour::Approach& a = r.approaches[k];
    std::ostringstream name;
    name << (k + 1 < 10 ? "0" : "") << k + 1 << "_" << slug(s.label(a.landmark));
    const fs::path ad = dir / "approaches" / name.str();
    fs::create_directories(ad);
    write_file_atomic(ad / "steps.csv", csv_steps(a.result));
    nlohmann::json sj = {{"status", sim::to_string(a.result.status)},
                         {"decoded_payload", a.result.decoded_payload},
                         {"final_position_error_m", a.result.final_position_error_m},
                         {"final_heading_error_deg", a.result.final_heading_error_deg},
                         {"path_length_m", a.result.path_length_m},
                         {"straight_line_m", a.result.straight_line_m},
                         {"frames", a.result.frames},
                         {"frames_corner_outside", a.result.frames_corner_outside},
                         {"sim_time_s", a.result.sim_time_s},
                         {"cpu_time_s", a.cpu_s}};
    write_file_atomic(ad / "summary.json", sj.dump(2) + "\n");
    if (plots) {
      sim::Scene scene;
      scene.landmarks.push_back({s.payload_text(a.landmark), s.landmarks[a.landmark].world_T_floor});
      run_gnuplot(ad, plot_script(a.result, scene, 0, s.setup));
    }
    approach_dirs.push_back(name.str());
  }
  // Frames.
  fs::create_directories(dir / "frames");
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    std::ostringstream n;
    n << (k + 1 < 10 ? "0" : "") << k + 1 << ".png";
    write_png_mat(dir / "frames" / n.str(), r.frames[k].image);
  }
  // The tour's path figure.
  {
    std::ostringstream t, b, l;
    for (const auto& p : r.true_path) t << p.x << ',' << p.y << '\n';
    for (const auto& p : r.believed_path) b << p.x << ',' << p.y << '\n';
    for (std::size_t i = 0; i < s.landmarks.size(); ++i) {
      l << s.landmarks[i].world_T_floor.x << ',' << s.landmarks[i].world_T_floor.y;
      std::optional<Eigen::Vector3d> mapped;
      for (const auto& a : r.approaches)
        if (a.landmark == i && a.map_T_landmark) mapped = a.map_T_landmark->translation();
      if (mapped) {
        const Eigen::Vector3d w = r.world_T_map.to_isometry() * *mapped;
        l << ',' << w.x() << ',' << w.y();
      } else {
        l << ",NaN,NaN";
      }
      l << '\n';
    }
    // Navigation landmarks are placed through their room: mapped = map_T_room * placement.
    write_file_atomic(dir / "path_true.csv", t.str());
    write_file_atomic(dir / "path_believed.csv", b.str().empty() ? "NaN,NaN\n" : b.str());
    write_file_atomic(dir / "landmarks.csv", l.str());
    if (plots) run_gnuplot(dir, tour_plot_script(s));
  }

  // tour.json: every figure.
  nlohmann::json tj;
  tj["scenario"] = s.name;
  tj["landmarks_total"] = s.landmarks.size();
  tj["landmarks_read"] = r.landmarks_read();
  tj["missed"] = r.missed;
  tj["collisions"] = r.collisions;
  tj["min_clearance_m"] = r.min_clearance_m;
  tj["grid_agreement"] = r.grid_agreement;
  tj["sim_time_s"] = r.sim_time_s;
  tj["cpu_time_s"] = r.cpu_s;
  tj["wall_time_s"] = r.wall_s;
  tj["world_T_map"] = {r.world_T_map.x, r.world_T_map.y, r.world_T_map.yaw};
  for (const tour::RoomVisit& v : r.visits) {
    nlohmann::json j = {{"room_truth", s.rooms[v.room].name}, {"name_read", v.name},   {"localised", v.localised},
                        {"searches", v.searches},             {"localisation_error_m", v.localisation_error_m},
                        {"localisation_error_deg", v.localisation_error_deg}, {"drift_m", v.drift_m},
                        {"drift_deg", v.drift_deg},           {"room_error_m", v.room_error_m},
                        {"room_error_deg", v.room_error_deg}, {"room_error_unsnapped_m", v.room_error_unsnapped_m}};
    if (v.map_T_room) j["map_T_room"] = {v.map_T_room->x, v.map_T_room->y, v.map_T_room->yaw};
    tj["visits"].push_back(j);
  }
  for (const tour::Approach& a : r.approaches) {
    nlohmann::json j = {{"landmark", s.label(a.landmark)},
                        {"attempt", a.attempt},
                        {"status", sim::to_string(a.result.status)},
                        {"read", a.read},
                        {"payload", a.payload_text},
                        {"exact", a.payload_text == s.payload_text(a.landmark)},
                        {"final_position_error_m", a.result.final_position_error_m},
                        {"final_heading_error_deg", a.result.final_heading_error_deg},
                        {"map_position_error_m", a.position_error_m},
                        {"map_heading_error_deg", a.heading_error_deg},
                        {"sim_time_s", a.result.sim_time_s},
                        {"cpu_time_s", a.cpu_s},
                        {"frames_corner_outside", a.result.frames_corner_outside}};
    tj["approaches"].push_back(j);
  }
  tj["events"] = r.events;
  write_file_atomic(dir / "tour.json", tj.dump(2) + "\n");

  // The report.
  Report rep;
  rep.html << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>qrlandmark demo: " << html_escape(s.name)
           << "</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}"
              "td,th{border:1px solid #999;padding:2px 6px;text-align:right}figure{display:inline-block;margin:6px}"
              "figcaption{font-size:small}</style></head><body>\n";
  rep.md << "# qrlandmark demo: " << s.name << "\n";
  rep.html << "<h1>qrlandmark demo: " << html_escape(s.name) << "</h1>\n";
  int exact = 0;
  for (const auto& a : r.approaches) exact += a.read && a.payload_text == s.payload_text(a.landmark);
  rep.para("Scenario `" + s.source + "`: " + std::to_string(s.rooms.size()) + " rooms, " +
           std::to_string(s.doors.size()) + " doors, " + std::to_string(s.landmarks.size()) +
           " landmarks. The robot (the paper's camera, 640x480, f = 865 px) searches by turning, approaches each "
           "landmark it finds with the eye-gaze servo law, reads it, localises from each room's navigation landmark "
           "and merges what it read. The real detector runs on rendered images all the way; the ground truth only "
           "renders the images, moves the wheels (with slip and odometry errors) and scores the result.");
  rep.heading("Summary");
  double worst_obj = 0, worst_loc = 0;
  for (const auto& a : r.approaches)
    if (a.read && a.position_error_m >= 0) worst_obj = std::max(worst_obj, a.position_error_m);
  for (const auto& v : r.visits)
    if (v.localised) worst_loc = std::max(worst_loc, v.localisation_error_m);
  rep.table({"figure", "value"},
            {{"landmarks read (exact text)", std::to_string(r.landmarks_read()) + " / " + std::to_string(s.landmarks.size()) +
                                                 " (" + std::to_string(exact) + " exact readings)"},
             {"approaches", std::to_string(r.approaches.size())},
             {"rooms visited / localised", std::to_string(r.visits.size()) + " / " +
                                               std::to_string(std::count_if(r.visits.begin(), r.visits.end(),
                                                                            [](const auto& v) { return v.localised; }))},
             {"worst landmark position error in the map", fmt(1000 * worst_obj, 1) + " mm"},
             {"worst localisation error (at a navigation landmark)", fmt(1000 * worst_loc, 1) + " mm"},
             {"home grid agreement with the truth", fmt(100 * r.grid_agreement, 2) + " % of known cells"},
             {"collision steps (true robot disc on a wall or furniture)", std::to_string(r.collisions)},
             {"closest approach of the robot's centre to a wall or furniture",
              fmt(r.min_clearance_m, 3) + " m (robot radius 0.20 m)"},
             {"simulated time", fmt(r.sim_time_s, 1) + " s"},
             {"CPU time of the tour", fmt(r.cpu_s, 1) + " s"}});
  if (!r.missed.empty()) {
    std::string m;
    for (const auto& x : r.missed) m += (m.empty() ? "" : "; ") + x;
    rep.para("Not read: " + m + ".");
  }
  rep.heading("Approaches");
  std::vector<std::vector<std::string>> rows;
  for (std::size_t k = 0; k < r.approaches.size(); ++k) {
    const auto& a = r.approaches[k];
    rows.push_back({std::to_string(k + 1), s.label(a.landmark), std::to_string(a.attempt), sim::to_string(a.result.status),
                    a.read ? (a.payload_text == s.payload_text(a.landmark) ? "exact" : "WRONG") : "no",
                    fmt(1000 * a.result.final_position_error_m, 1), fmt(a.result.final_heading_error_deg, 2),
                    a.position_error_m >= 0 ? fmt(1000 * a.position_error_m, 1) : "-",
                    a.heading_error_deg >= 0 ? fmt(a.heading_error_deg, 2) : "-", fmt(a.result.sim_time_s, 1),
                    fmt(a.cpu_s, 2), std::to_string(a.result.frames_corner_outside)});
  }
  rep.table({"#", "landmark", "attempt", "status", "read", "reading-pose error (mm)", "(deg)", "map position error (mm)",
             "map facing error (deg)", "sim time (s)", "CPU (s)", "frames with a corner outside"},
            rows);
  rep.heading("Rooms");
  rows.clear();
  for (std::size_t v = 0; v < r.visits.size(); ++v) {
    const auto& vis = r.visits[v];
    auto mm = [](double x) { return x >= 0 ? fmt(1000 * x, 1) : std::string("-"); };
    auto dg = [](double x) { return x >= 0 ? fmt(x, 2) : std::string("-"); };
    rows.push_back({std::to_string(v + 1), s.rooms[vis.room].name, vis.name.empty() ? "-" : vis.name,
                    vis.localised ? "yes" : "no", std::to_string(vis.searches), mm(vis.localisation_error_m),
                    dg(vis.localisation_error_deg), mm(vis.drift_m), dg(vis.drift_deg), mm(vis.room_error_unsnapped_m),
                    mm(vis.room_error_m), dg(vis.room_error_deg)});
  }
  rep.table({"visit", "room (truth)", "room (read)", "localised", "searches", "localisation error (mm)", "(deg)",
             "odometry drift before it (mm)", "(deg)", "room placement error, odometry only (mm)",
             "after the door constraint (mm)", "(deg)"},
            rows);
  rep.para("Localisation error: the robot's pose in the map from the navigation landmark at its reading pose, against "
           "the truth. Drift: the odometry's belief just before that fix. Room placement: where the room's map was put "
           "in the global map {M} (the first room's frame), from odometry alone and after matching the door the robot "
           "came through in both rooms' payloads.");
  rep.heading("Semantic map");
  rows.clear();
  for (const auto& e : r.semantic.objects()) {
    const Eigen::Vector3d t = e.map_T_landmark ? Eigen::Vector3d(e.map_T_landmark->translation()) : Eigen::Vector3d::Constant(NAN);
    rows.push_back({std::to_string(e.object.id), e.object.name, e.object.room,
                    std::to_string(e.object.length_cm) + "x" + std::to_string(e.object.width_cm) + "x" +
                        std::to_string(e.object.height_cm),
                    fmt(t.x()) + ", " + fmt(t.y()) + ", " + fmt(t.z())});
  }
  rep.table({"id", "name", "room", "size (cm)", "position in {M} (m)"}, rows);
  if (plots) rep.image(dir, "tour_path.png", "The tour, top down (world frame)", 1000);
  if (r.home_grid) rep.image(dir, "maps/home.png", "The home grid merged from the navigation landmarks read ({M})", 900);
  for (const auto& f : room_files) rep.image(dir, "maps/" + f + ".png", "Room grid " + f + " (from its navigation landmark)", 420);
  rep.heading("Camera frames");
  for (std::size_t k = 0; k < r.frames.size(); ++k) {
    std::ostringstream n;
    n << "frames/" << (k + 1 < 10 ? "0" : "") << k + 1 << ".png";
    rep.image(dir, n.str(), html_escape(r.frames[k].caption), 420);
  }
  if (plots && !approach_dirs.empty()) {
    rep.heading("Approach plots");
    for (const auto& a : approach_dirs) {
      rep.image(dir, "approaches/" + a + "/top_down.png", a + ": top-down path", 420);
      rep.image(dir, "approaches/" + a + "/image_corners.png", a + ": image paths of the corners", 420);
    }
  }
  rep.heading("Files");
  rep.para("`semantic_map.json` (global semantic map), `tour.json` (all figures), `maps/` (ROS map_server YAML + PGM + "
           "PNG per room and merged), `landmarks/` (printable PDFs at true scale), `approaches/` (steps.csv, summary.json, "
           "plots per approach), `frames/` (annotated camera frames). docs/tour.md explains them.");
  rep.heading("Events");
  rep.md << "```\n";
  rep.html << "<pre>";
  for (const auto& e : r.events) {
    rep.md << e << "\n";
    rep.html << html_escape(e) << "\n";
  }
  rep.md << "```\n";
  rep.html << "</pre></body></html>\n";
  write_file_atomic(dir / "report.md", rep.md.str());
  write_file_atomic(dir / "report.html", rep.html.str());
}

struct DemoFlags {
  std::string out = "out/demo";
  std::string scenario;
  std::uint64_t seed = 1;
  bool no_plots = false;
  double odometry_scale = 1.0;
};

void run_demo(const DemoFlags& f) {
  const tour::Scenario scenario = f.scenario.empty() ? tour::default_scenario() : tour::load_scenario(f.scenario);
  // The output folder is prepared before the tour, so that a bad -o fails at once.
  const fs::path out = fs::absolute(f.out).lexically_normal();
  fs::path target = out;
  if (target.filename().empty()) target = target.parent_path();
  const fs::path partial = target.string() + ".partial-" + std::to_string(::getpid());
  fs::remove_all(partial);
  fs::create_directories(partial);
  std::cerr << "demo: scenario " << scenario.source << ": " << scenario.rooms.size() << " rooms, "
            << scenario.landmarks.size() << " landmarks\n";
  tour::TourOptions opt;
  opt.seed = f.seed;
  if (!(f.odometry_scale >= 0 && f.odometry_scale <= 10)) throw UsageError("--odometry-errors: must be in [0, 10]");
  opt.sim.odometry = opt.sim.odometry.scaled(f.odometry_scale);
  opt.progress = [](const std::string& line) { std::cerr << "demo: " << line << "\n"; };
  tour::TourResult result;
  try {
    result = tour::run(scenario, opt);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(partial, ec);
    throw;
  }
  // Everything into the fresh folder, renamed into place at the end.
  try {
    write_outputs(scenario, result, partial, !f.no_plots);
    const fs::path old = target.string() + ".old-" + std::to_string(::getpid());
    if (fs::exists(target)) fs::rename(target, old);
    fs::rename(partial, target);
    fs::remove_all(old);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(partial, ec);
    throw;
  }
  std::cerr << "demo: " << result.landmarks_read() << " of " << scenario.landmarks.size() << " landmarks read in "
            << fmt(result.wall_s, 1) << " s; report in " << (target / "report.md").string() << " and report.html\n";
}

const Registrar reg(0, [](CLI::App& root) {
  auto f = std::make_shared<DemoFlags>();
  CLI::App* sub = root.add_subcommand(
      "demo", "The intelligent-space tour: find, approach, read and map every landmark of a scenario (docs/tour.md)");
  sub->add_option("-o,--out", f->out, "Output folder")->capture_default_str();
  sub->add_option("--scenario", f->scenario, "Scenario YAML (default: the compiled-in home, scenarios/home.yaml)");
  sub->add_option("--seed", f->seed, "Seed of the image noise and the odometry errors")->capture_default_str();
  sub->add_flag("--no-plots", f->no_plots, "Skip the gnuplot figures");
  sub->add_option("--odometry-errors", f->odometry_scale,
                  "Scale of the simulated odometry errors (1: the sim stage's defaults, 0: perfect wheels)")
      ->capture_default_str();
  sub->callback([f] { run_demo(*f); });
});

}  // namespace
}  // namespace qrl::cli

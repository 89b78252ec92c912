// `qrlandmark map grid|build|query`: maps from landmark payloads (docs/maps.md).
//
// Exit codes: 0 done; 1 runtime failure (unreadable or malformed input, a payload of the wrong kind,
// a query that matches nothing, a failed write); 2 usage error (bad flag value).
#include <charconv>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/map.hpp"
#include "qrlandmark/payload.hpp"

namespace {

namespace mp = qrl::map;
namespace pl = qrl::payload;

double parse_number(const std::string& text, const std::string& what) {
  double v = 0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end || !std::isfinite(v)) {
    throw qrl::UsageError(what + ": '" + text + "' is not a number");
  }
  return v;
}

// Radians, or degrees with a "deg" suffix ("20deg").
double parse_angle(const std::string& text, const std::string& what) {
  const bool degrees = text.size() > 3 && text.compare(text.size() - 3, 3, "deg") == 0;
  const std::string number = degrees ? text.substr(0, text.size() - 3) : text;
  double v = 0;
  const char* end = number.data() + number.size();
  auto [ptr, ec] = std::from_chars(number.data(), end, v);
  if (number.empty() || ec != std::errc() || ptr != end || !std::isfinite(v)) {
    throw qrl::UsageError(what + ": '" + text +
                          "' is not an angle (radians, or degrees with a 'deg' suffix: 20deg)");
  }
  return degrees ? qrl::deg2rad(v) : v;
}

// "x,y,yaw": metres, metres, angle.
mp::FloorPose parse_floor_pose(const std::string& text, const std::string& what) {
  std::vector<std::string> parts;
  std::stringstream ss(text);
  for (std::string part; std::getline(ss, part, ',');) parts.push_back(part);
  if (parts.size() != 3 || text.back() == ',') {
    throw qrl::UsageError(what + ": '" + text + "' is not X,Y,YAW (metres, metres, radians or e.g. 90deg)");
  }
  return {parse_number(parts[0], what + " x"), parse_number(parts[1], what + " y"),
          parse_angle(parts[2], what + " yaw")};
}

// ---------------------------------------------------------------- map grid
struct GridFlags {
  std::string input;
  std::string output;
  mp::GridOptions grid;
  std::string robot;
  int pixels_per_cell = 0;
};

// A payload text is given as it is; anything else names a file holding one (one trailing newline ignored).
std::pair<std::string, std::string> payload_argument(const std::string& arg) {
  if (arg.rfind("xy:", 0) == 0 || arg.rfind("Ob_Mark:", 0) == 0) return {arg, "payload argument"};
  std::string text = qrl::read_file(arg);
  if (text.size() >= 2 && text.compare(text.size() - 2, 2, "\r\n") == 0) {
    text.resize(text.size() - 2);
  } else if (!text.empty() && text.back() == '\n') {
    text.pop_back();
  }
  return {text, arg};
}

void run_grid(const GridFlags& f) {
  if (auto why = f.grid.validate(); !why.empty()) throw qrl::UsageError(why);
  mp::PreviewOptions preview;
  preview.pixels_per_cell = f.pixels_per_cell;
  if (!f.robot.empty()) preview.robot = parse_floor_pose(f.robot, "--robot");
  if (auto why = preview.validate(); !why.empty()) throw qrl::UsageError(why);

  const auto [text, where] = payload_argument(f.input);
  const auto parsed = pl::parse(text);
  if (!parsed) throw qrl::Error(where + ": malformed payload: " + parsed.error.to_string());
  const auto* room = std::get_if<pl::NavigationLandmark>(&*parsed.value);
  if (!room)
    throw qrl::Error(where + ": an object landmark payload; `map grid` needs a navigation landmark (xy:...)");

  const mp::GridResult result = mp::build_grid(*room, f.grid);
  for (const auto& w : result.warnings) qrl::cli::warn(w);
  preview.map_T_landmark = result.map_T_landmark;
  preview.labels = result.labels;
  const mp::MapFiles files = mp::write_map(result.grid, f.output, preview);

  const auto& g = result.grid;
  const auto n = g.counts();
  std::cout << "grid " << g.width << "x" << g.height << " cells of " << g.resolution << " m, origin ("
            << g.origin.x() << ", " << g.origin.y() << "): " << n.free << " free, " << n.occupied
            << " occupied, " << n.unknown << " unknown\n";
  if (result.map_T_landmark) {
    const mp::FloorPose p = mp::project_to_floor(*result.map_T_landmark);
    const Eigen::Vector3d z = result.map_T_landmark->linear().col(2);
    std::cout << "landmark at (" << p.x << ", " << p.y << ", " << result.map_T_landmark->translation().z()
              << ") m facing " << qrl::rad2deg(std::atan2(z.y(), z.x())) << " deg\n";
  }
  std::cout << "wrote " << files.yaml.string() << ", " << files.pgm.string() << ", " << files.png.string()
            << "\n";
}

// ---------------------------------------------------------------- map build
struct BuildFlags {
  std::vector<std::string> inputs;
  std::string output;
  bool update = false;
  double approach_distance = 0.5;
  double position_tolerance = 0.3;
  std::string angle_tolerance = "20deg";
};

void run_build(const BuildFlags& f) {
  mp::MergeOptions options;
  options.approach_distance = f.approach_distance;
  options.position_tolerance = f.position_tolerance;
  options.angle_tolerance = parse_angle(f.angle_tolerance, "--angle-tolerance");
  if (auto why = options.validate(); !why.empty()) throw qrl::UsageError(why);

  mp::SemanticMap map;
  std::error_code ec;
  if (f.update && std::filesystem::exists(f.output, ec)) map = mp::load_semantic_map(f.output);
  // Readings without a stamp are stamped with the time of this run.
  const double now =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  int counts[4] = {0, 0, 0, 0};
  int total = 0;
  for (const auto& input : f.inputs) {
    const mp::ReadingsFile file = mp::read_readings(input);
    for (const auto& w : file.warnings) qrl::cli::warn(w);
    for (const auto& reading : file.readings) {
      const mp::MergeResult r = map.merge(reading, now, options);
      ++counts[static_cast<int>(r.outcome)];
      ++total;
      for (const auto& c : r.conflicts) qrl::cli::warn("conflict (" + c.source + "): " + c.message);
      for (const auto& w : r.warnings) qrl::cli::warn(w);
    }
  }
  mp::save_semantic_map(f.output, map);
  std::cout << total << " readings: " << counts[0] << " added, " << counts[1] << " updated, " << counts[2]
            << " duplicates, " << counts[3] << " conflicting; " << map.objects().size() << " objects and "
            << map.conflicts().size() << " conflicts in " << f.output << "\n";
}

// ---------------------------------------------------------------- map query
struct QueryFlags {
  std::string name;
  std::string map;
  int id = -1;
  bool all = false;
};

void run_query(const QueryFlags& f, bool id_given) {
  if (id_given && (f.id < 0 || f.id > 999)) throw qrl::UsageError("--id must be in 0..999");
  const mp::SemanticMap map = mp::load_semantic_map(f.map);
  std::vector<const mp::SemanticEntry*> matches = map.find_by_name(f.name);
  if (id_given) std::erase_if(matches, [&](const mp::SemanticEntry* e) { return e->object.id != f.id; });
  if (matches.empty()) {
    std::string names;
    for (const auto& e : map.objects()) names += (names.empty() ? "" : ", ") + e.object.name;
    throw qrl::Error("no object named '" + f.name + "'" +
                     (id_given ? " with id " + std::to_string(f.id) : "") + " in " + f.map +
                     " (objects: " + (names.empty() ? "none" : names) + ")");
  }
  if (matches.size() > 1 && !f.all) {
    std::string ids;
    for (const auto* e : matches) ids += (ids.empty() ? "" : ", ") + std::to_string(e->object.id);
    throw qrl::Error(std::to_string(matches.size()) + " objects are named '" + f.name + "' (ids " + ids +
                     "): give --id or --all");
  }
  nlohmann::json out;
  if (f.all) {
    out = nlohmann::json::array();
    for (const auto* e : matches) out.push_back(mp::to_json(*e));
  } else {
    out = mp::to_json(*matches.front());
  }
  std::cout << out.dump(2) << "\n";
}

const qrl::cli::Registrar registrar(60, [](CLI::App& root) {
  CLI::App& map = qrl::cli::group(root, "map", "Maps from landmark payloads");

  auto gf = std::make_shared<GridFlags>();
  CLI::App* grid = map.add_subcommand(
      "grid", "Occupancy grid of a navigation landmark: ROS map_server YAML + PGM and a PNG preview");
  grid->add_option("payload", gf->input, "Navigation payload text (xy:...) or a file holding one")
      ->required();
  grid->add_option("-o,--output", gf->output, "Output stem: writes STEM.yaml, STEM.pgm, STEM.png")
      ->required();
  grid->add_option("--resolution", gf->grid.resolution, "Cell side in metres")->capture_default_str();
  grid->add_option("--wall-thickness", gf->grid.wall_thickness,
                   "Wall thickness in metres, centred on each wall segment (>= the resolution)")
      ->capture_default_str();
  grid->add_option("--border", gf->grid.border_cells, "Unknown cells added around the map")
      ->capture_default_str();
  grid->add_option("--robot", gf->robot,
                   "Robot pose X,Y,YAW to draw in the preview (m, m, rad or e.g. 90deg)");
  grid->add_option("--preview-scale", gf->pixels_per_cell, "Preview pixels per cell (0 = automatic)")
      ->capture_default_str();
  grid->callback([gf] { run_grid(*gf); });

  auto bf = std::make_shared<BuildFlags>();
  CLI::App* build = map.add_subcommand(
      "build", "Global semantic map (JSON) from object landmark readings: payload text files or JSON lines");
  build->add_option("inputs", bf->inputs, "Reading files (format in docs/maps.md)")->required();
  build->add_option("-o,--output", bf->output, "Semantic map JSON to write")->required();
  build->add_flag("--update", bf->update, "Merge into the existing output file instead of starting empty");
  build
      ->add_option("--approach-distance", bf->approach_distance,
                   "Distance (m) of the approach pose in front of each landmark")
      ->capture_default_str();
  build
      ->add_option("--position-tolerance", bf->position_tolerance,
                   "A reading further (m) from the stored landmark pose is a conflict")
      ->capture_default_str();
  build
      ->add_option("--angle-tolerance", bf->angle_tolerance,
                   "Likewise for the orientation (rad, or degrees with a 'deg' suffix)")
      ->capture_default_str();
  build->callback([bf] { run_build(*bf); });

  auto qf = std::make_shared<QueryFlags>();
  CLI::App* query =
      map.add_subcommand("query", "Print an object's entry (room, size, pose, approach pose) as JSON");
  query->add_option("name", qf->name, "Object name (the full name or its 8-character payload form)")
      ->required();
  query->add_option("--map", qf->map, "Semantic map JSON")->required();
  auto* id_opt = query->add_option("--id", qf->id, "Only the object with this id");
  query->add_flag("--all", qf->all, "Print every match as a JSON array");
  query->callback([qf, id_opt] { run_query(*qf, id_opt->count() > 0); });
});

}  // namespace

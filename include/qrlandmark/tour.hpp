// qrlandmark tour stage: the intelligent-space tour of `qrlandmark demo`. A scenario (a home: rooms,
// walls, doors, furniture, landmarks, the robot and its camera) is read from strict YAML; the tour
// drives the simulated robot through it: it searches (turns and looks for rings), approaches each
// landmark it finds with the servo law (sim stage, the real detector on rendered images), reads it,
// localises from the rooms' navigation landmarks, plans through the grids it has read, passes the
// doors, and merges what it read into one global semantic map and one home grid.
//
// Ground truth is used only by the simulator (what the camera sees, how the wheels slip) and for
// scoring; the robot's decisions use only its images and its wheel odometry. docs/tour.md.
//
// Frames (REP-103, metres, radians): the world {W} of the scenario (ground truth); the robot's
// odometry frame {O} (its pose at the start is the identity); each room's frame (the navigation
// payload's: origin at its south-west corner, axis-aligned with the world in the scenario); the map
// frame {M} = the frame of the first room whose navigation landmark the robot read.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "qrlandmark/map.hpp"
#include "qrlandmark/payload.hpp"
#include "qrlandmark/robot.hpp"
#include "qrlandmark/servo.hpp"
#include "qrlandmark/sim.hpp"

namespace qrl::tour {

// ================================================================ the scenario
// A piece of furniture: an obstacle in its room's navigation payload (room frame, metres).
struct Obstacle {
  std::string name;                                 // its payload item is the name's initial ('W'/'D' for w/d)
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // room frame
  Eigen::Vector2d size = Eigen::Vector2d::Zero();    // length along x, width along y
  int line = 0;                                     // in the scenario file (1-based; 0 if built in code)
};

// An axis-aligned rectangular room with walls on its 4 sides.
struct Room {
  std::string name;                                  // 1..8 characters (the payload's room field)
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // world (x, y) of the south-west corner
  Eigen::Vector2d size = Eigen::Vector2d::Zero();    // length along x, width along y
  std::vector<Obstacle> obstacles;
  int line = 0;
  robot::Pose2 world_T_room() const { return {origin.x(), origin.y(), 0.0}; }
};

// An opening in the wall two rooms share.
struct Door {
  std::array<std::size_t, 2> rooms{};                // indices into Scenario::rooms
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // world, on the shared wall
  double width = 0.9;                                // m
  int line = 0;
};

struct LandmarkSpec {
  map::LandmarkKind kind = map::LandmarkKind::Object;
  std::size_t room = 0;          // index into Scenario::rooms
  robot::Pose2 world_T_floor;    // the floor point under its centre; yaw: where its face looks (into the room)
  payload::ObjectLandmark object;  // kind == Object (its room field is the room's name)
  int line = 0;
};

struct Scenario {
  std::string name;
  std::string source;               // file name (or "default scenario")
  servo::Setup setup;               // camera, camera mount, landmark height, printed geometry
  robot::Pose2 world_T_start;       // the robot's true start pose
  std::vector<Room> rooms;
  std::vector<Door> doors;
  std::vector<LandmarkSpec> landmarks;

  // The navigation payload of room r: its 4 walls, its doors, its furniture and the placement item of
  // its navigation landmark (cm, room frame). At most payload::kMaxNavItems items (checked on parse).
  payload::NavigationLandmark navigation_payload(std::size_t r) const;
  // The text printed on landmark i.
  std::string payload_text(std::size_t i) const;
  // A short name: the object's name, or "ROOM navigation".
  std::string label(std::size_t i) const;
  // The room whose rectangle holds the world point (nearest room when in a wall).
  std::size_t room_at(const Eigen::Vector2d& world_xy) const;
};

// Strict YAML (format in docs/tour.md). Unknown or missing keys, wrong types, a landmark outside its
// room or not facing into it, a door not on a wall two rooms share, overlapping rooms, a room without
// exactly one navigation landmark, a payload that does not fit the standard, a reading pose blocked by
// furniture: qrl::Error "SOURCE:LINE:COLUMN: landmarks[3].position: ...". `base_dir` resolves a
// camera_info file named in the scenario.
Scenario parse_scenario(std::string_view yaml_text, const std::string& source,
                        const std::filesystem::path& base_dir = {});
Scenario load_scenario(const std::filesystem::path& path);
std::string_view default_scenario_yaml();  // scenarios/home.yaml, compiled in
Scenario default_scenario();

// ================================================================ maps of the tour
// Grids merged into one in a common frame. Each source grid is placed by frame_T_grid (its map frame
// in the common frame); a cell takes the most significant class any source gives its centre:
// Object > Door > Wall > Free > Unknown (a door cuts the wall in both rooms' grids).
map::OccupancyGrid merge_grids(const std::vector<std::pair<const map::OccupancyGrid*, robot::Pose2>>& grids,
                               double resolution);
// The true home grid in the frame `world_T_frame` (from the scenario's payloads at their true places).
map::OccupancyGrid truth_grid(const Scenario& scenario, const robot::Pose2& world_T_frame, double resolution = 0.05);

// A* on a grid (8-connected, octile costs), cells within `clearance` of an occupied or unknown cell
// blocked (the start's own neighbourhood excepted), the path shortened by line-of-sight. Returns the
// waypoints in the grid's map frame from start to goal; nullopt when there is no path.
std::optional<std::vector<Eigen::Vector2d>> plan_path(const map::OccupancyGrid& grid, const Eigen::Vector2d& start,
                                                      const Eigen::Vector2d& goal, double clearance);

// ================================================================ the tour
struct TourOptions {
  sim::Options sim;                   // each approach (its setup is replaced by the scenario's)
  double search_step = deg2rad(20);   // rad between the views of a search turn
  double known_radius = 0.6;          // m: a candidate this close to a landmark already handled is that one
  double direct_range = 4.0;          // m: approach directly below this range ...
  double direct_view_angle = deg2rad(50);  // ... and this view angle; else go to a staging pose first
  double staging_distance = 1.8;      // m in front of the landmark
  double robot_radius = 0.20;         // m, the round base's radius: the collision count (true disc on a wall or furniture)
  double plan_margin = 0.05;          // m kept free beyond the radius by the planner
  double transit_speed = 0.35;        // m/s and rad/s of the open-loop moves
  double transit_turn_rate = 0.8;
  double door_inside = 0.6, door_beyond = 0.9;  // m: the door's way-points before and after it
  bool snap_doors = true;             // place a new room so that the door just passed matches in both rooms
  // Manhattan prior: the rooms of a home are square to each other, so a new room's yaw in {M} is
  // rounded to the nearest multiple of 90 deg when odometry puts it within manhattan_tolerance of one.
  bool manhattan = true;
  double manhattan_tolerance = deg2rad(15);
  int max_attempts = 2;               // approaches of one landmark
  int max_searches_per_room = 6;
  bool clutter = true;                // rendered backgrounds with procedural clutter (a fixed layout per room)
  int keep_frames = 2;                // annotated camera frames kept per approach (search view, read view)
  std::uint64_t seed = 1;
  std::function<void(const std::string&)> progress;  // one line per event (the demo prints it on stderr)
};

struct Frame {
  std::string caption;
  cv::Mat image;  // annotated, BGR
};

// One approach of one landmark.
struct Approach {
  std::size_t landmark = 0;       // scenario index of the landmark it turned out to be (scoring only)
  std::size_t room_visit = 0;     // index into TourResult::visits
  int attempt = 1;
  sim::Result result;
  bool read = false;              // decoded and parsed
  std::string payload_text;
  std::optional<payload::Payload> payload;
  std::string parse_error;        // the decoded text did not parse
  robot::Pose2 odom_T_robot;      // the robot's belief at the reading pose
  double read_time_s = 0;         // tour time of the reading
  Eigen::Isometry3d robot_T_landmark = Eigen::Isometry3d::Identity();  // from the last detection
  map::Matrix6d covariance = map::Matrix6d::Zero();                   // of robot_T_landmark
  std::optional<Eigen::Isometry3d> map_T_landmark;                     // in {M}, once placed
  double position_error_m = -1, heading_error_deg = -1;               // map_T_landmark against the truth
  double cpu_s = 0;
};

struct RoomVisit {
  std::size_t room = 0;               // the true room (scoring and rendering only)
  std::string name;                   // as read (the navigation landmark's room is unnamed: the objects' field)
  std::optional<payload::NavigationLandmark> navigation;  // as read
  std::optional<map::GridResult> grid;                     // built from it
  std::optional<robot::Pose2> map_T_room;                  // estimated placement in {M}
  std::optional<robot::Pose2> map_T_room_unsnapped;        // from odometry alone (before the door and Manhattan constraints)
  robot::Pose2 map_T_odom;            // the odometry frame in {M} from this room's localisation
  std::vector<std::pair<double, robot::Pose2>> fixes;  // (tour time, map_T_odom) of every fix in this visit
  bool localised = false;
  double localisation_error_m = -1, localisation_error_deg = -1;  // robot in {M} at the reading pose vs truth
  double drift_m = -1, drift_deg = -1;  // the belief just before this localisation vs truth (-1: first)
  double room_error_m = -1, room_error_deg = -1;                      // map_T_room vs truth
  double room_error_unsnapped_m = -1, room_error_unsnapped_deg = -1;  // map_T_room_unsnapped vs truth
  int searches = 0;
  int relocalisations = 0;            // fixes from re-seeing the navigation landmark in search views
};

struct TourResult {
  const Scenario* scenario = nullptr;
  std::vector<RoomVisit> visits;
  std::vector<Approach> approaches;
  map::SemanticMap semantic;          // the object landmarks in {M}
  std::optional<map::OccupancyGrid> home_grid;  // the rooms' grids merged in {M}
  map::OccupancyGrid home_truth;      // the true home in {M} (scoring)
  double grid_agreement = 0;          // share of cells known in either grid where both agree on occupancy
  robot::Pose2 world_T_map;           // the true pose of {M} (scoring)
  std::vector<robot::Pose2> true_path, believed_path;  // {W}; the belief mapped through {M} once known
  int collisions = 0;                 // steps (transit and approach frames) where the true robot disc touched a wall or furniture
  double min_clearance_m = 0;         // the smallest distance of the true robot centre to a wall or furniture
  std::vector<Frame> frames;
  std::vector<std::string> events;    // the progress lines
  std::vector<std::string> missed;    // landmarks never read, with why
  double sim_time_s = 0, cpu_s = 0, wall_s = 0;
  int landmarks_read() const;
};

// Runs the tour. Throws qrl::Error for invalid options; a landmark it cannot find or read is a result
// (TourResult::missed), not an error.
TourResult run(const Scenario& scenario, const TourOptions& options = {});

}  // namespace qrl::tour

// qrlandmark map stage: what the robot builds from the landmarks it reads (paper 1.1): occupancy grids
// from navigation landmarks (ROS map_server / nav2 files), the robot's pose from a landmark's
// placement, the global semantic map from object landmarks, and the landmark registry that turns a
// detected landmark pose into the robot's pose in the map. docs/maps.md has the frames, the grid
// rules, the file formats, the JSON schema and the merge policy.
//
// Conventions:
// - The map frame is the room frame of the navigation payload: x east along the room length, y north,
//   z up (REP-103), origin on the floor at the room's south-west corner. Metres and radians here
//   (payloads are in cm and whole degrees).
// - a_T_b maps b coordinates into a: p_a = a_T_b * p_b. The robot frame {R} is REP-103 (x forward,
//   y left, z up) with its origin on the floor unless FloorCheckOptions::robot_frame_height says
//   otherwise. The landmark frame {o} is the marker's (include/qrlandmark/marker.hpp): z out of the
//   print, x to the top of the print.
// - A 6x6 pose covariance is in REP-103 order (x, y, z, rot x, rot y, rot z), metres^2 / radians^2,
//   for the perturbation t = t_est + dt, R = Exp(dtheta) * R_est, both expressed in the parent frame
//   (the pose stage's convention, include/qrlandmark/pose.hpp).
//
// Malformed files throw qrl::Error naming the file and the place (line:column for YAML, the JSON
// pointer for JSON); data problems that still give a usable result are `warnings` or `conflicts`.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/payload.hpp"

namespace qrl::map {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// ================================================================ floor poses
// A pose on the floor of the map: position (m) and yaw (rad, counter-clockwise from +x).
struct FloorPose {
  double x = 0.0, y = 0.0, yaw = 0.0;
};

// Drops z, roll and pitch: (x, y) of the origin and the yaw of the body's x axis projected on the
// floor, atan2(R(1,0), R(0,0)).
FloorPose project_to_floor(const Eigen::Isometry3d& map_T_body);
// The 3-D pose of a floor pose at height z (level: z axis up).
Eigen::Isometry3d to_isometry(const FloorPose& pose, double z = 0.0);

// ================================================================ (1) occupancy grid
// What a cell holds. Free/Door cells are free space, Wall/Object cells are occupied.
enum class Cell : std::uint8_t { Unknown, Free, Wall, Door, Object };
enum class Occupancy : std::uint8_t { Unknown, Free, Occupied };
Occupancy occupancy(Cell cell);
const char* to_string(Cell cell);

struct GridOptions {
  double resolution = 0.05;      // m, side of a square cell
  double wall_thickness = 0.10;  // m, centred on each wall segment, square caps (walls close corners)
  int border_cells = 1;          // unknown cells added on every side beyond everything drawn
  std::string validate() const;  // empty when valid, else names the bad field
};

// Cell (ix, iy) covers [origin.x + ix r, origin.x + (ix + 1) r) x [origin.y + iy r, ...), r the
// resolution; iy = 0 is the southernmost row (y grows north, as in the map frame). The grid lattice
// is aligned with the room: the room's south-west corner (0, 0) is a cell corner.
struct OccupancyGrid {
  double resolution = 0.05;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // map (x, y) of the south-west corner of cell (0, 0)
  int width = 0;                                     // cells along x
  int height = 0;                                    // cells along y
  std::vector<Cell> cells;                           // width * height, index ix + iy * width

  bool contains(int ix, int iy) const { return ix >= 0 && iy >= 0 && ix < width && iy < height; }
  Cell at(int ix, int iy) const;  // throws qrl::Error outside the grid
  Occupancy occupancy_at(int ix, int iy) const { return occupancy(at(ix, iy)); }
  // The cell holding the map point (x, y); nullopt outside the grid.
  std::optional<std::array<int, 2>> cell_of(double x, double y) const;
  Eigen::Vector2d centre(int ix, int iy) const;

  struct Counts {
    std::size_t free = 0, occupied = 0, unknown = 0;
  };
  Counts counts() const;
};

// An item of the payload at its centre (map frame), for the preview.
struct GridLabel {
  std::string text;  // e.g. "d1", "b2"
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  Cell kind = Cell::Object;
};

struct GridResult {
  OccupancyGrid grid;
  std::optional<Eigen::Isometry3d> map_T_landmark;  // from the placement item, if the payload has one
  std::vector<GridLabel> labels;                    // one per door and object item
  std::vector<std::string> warnings;  // e.g. a door on no wall, an object that covers no cell centre
};

// The grid of one navigation landmark (rules in docs/maps.md), in this order:
//   1. every cell is Unknown;
//   2. Free if its centre lies in the room rectangle [0, L] x [0, W];
//   3. Wall if its centre lies in a wall: the segment widened to wall_thickness, centred on it, and
//      extended by half the thickness at both ends (square caps);
//   4. Door if its centre lies in a door's opening: the door width centred on the door centre, along
//      y for a north-south door (orientation 0000), along x for an east-west one (0001), across the
//      wall thickness centred on the wall it lies on (or on the door centre if it lies on no wall);
//   5. Object if its centre lies in an object's rectangle (centre +- half extents).
// "Lies in" includes the boundary (1e-9 m tolerance). The placement item is no obstacle.
// Throws qrl::Error for invalid options or a struct the payload parser would have refused (room
// size <= 0, a door orientation other than 0 or 1).
GridResult build_grid(const payload::NavigationLandmark& room, const GridOptions& options = {});

// ROS map_server / nav2 files.
struct MapFiles {
  std::filesystem::path yaml, pgm, png;
};
// stem.yaml, stem.pgm, stem.png; a .yaml/.yml/.pgm/.png extension on `stem` is dropped first.
MapFiles map_files(const std::filesystem::path& stem);
// P5 PGM as map_saver writes it: 254 free, 0 occupied, 205 unknown; the first row is the north edge.
std::string to_pgm(const OccupancyGrid& grid);
// image, resolution, origin [x, y, yaw] of the lower-left pixel, negate 0, occupied_thresh 0.65,
// free_thresh 0.196, mode trinary.
std::string to_map_yaml(const OccupancyGrid& grid, const std::string& image_file);

struct PreviewOptions {
  int pixels_per_cell = 0;                          // 0: automatic (long side about 600 px, 1..16)
  std::optional<Eigen::Isometry3d> map_T_landmark;  // red disc with an arrow along the landmark's z axis
  std::optional<FloorPose> robot;                   // blue disc with a heading line
  std::vector<GridLabel> labels;                    // item names drawn at their centres
  std::string validate() const;
};
// Colour preview (PNG bytes), north up like the PGM: unknown grey, free white, walls dark grey, doors
// green, objects orange.
std::vector<std::uint8_t> render_preview_png(const OccupancyGrid& grid, const PreviewOptions& preview = {});
// Writes the PGM, the PNG and the YAML as one atomic update (qrl::write_files_atomic: all three are
// written to temporary files first, then renamed, the YAML last so that a reader never finds a YAML
// whose image is missing). Returns the paths written.
MapFiles write_map(const OccupancyGrid& grid, const std::filesystem::path& stem,
                   const PreviewOptions& preview = {});

// ================================================================ (2) robot pose from the placement
// map_T_landmark of a placement item 'P' (x cm, y cm, height cm, facing deg): origin (x, y, height),
// z_o = (cos f, sin f, 0), x_o = (0, 0, 1) (the top of the print points up), y_o = z_o x x_o.
// Throws qrl::Error if `item` is not a placement item.
Eigen::Isometry3d placement_pose(const payload::NavItem& item);
// The pose of the payload's placement item, if it has one.
std::optional<Eigen::Isometry3d> find_placement(const payload::NavigationLandmark& room);

struct FloorCheckOptions {
  double robot_frame_height = 0.0;            // m: height of {R}'s origin above the floor
  double height_tolerance = 0.05;             // m: allowed |height_error|
  double tilt_tolerance = qrl::deg2rad(5.0);  // rad: allowed tilt of {R} against the map's z axis
  std::string validate() const;
};

struct RobotPose {
  Eigen::Isometry3d map_T_robot = Eigen::Isometry3d::Identity();
  FloorPose floor;            // map_T_robot projected on the floor
  double height_error = 0.0;  // m: z of {R} in the map minus robot_frame_height; for a level robot,
                              // the placement's height minus the landmark height the robot measured
  double tilt = 0.0;          // rad: angle between {R}'s z axis and the map's
  bool consistent = false;    // |height_error| and tilt within the tolerances
  std::string message;        // why it is inconsistent; empty when consistent
};

// map_T_robot = map_T_landmark * robot_T_landmark^-1, projected on the floor and checked: a robot on
// the floor must come out at floor height and level, otherwise the detection, the extrinsics or the
// placement disagree (a wrong planar-ambiguity branch shows up as a large tilt).
RobotPose robot_pose_from_landmark(const Eigen::Isometry3d& map_T_landmark,
                                   const Eigen::Isometry3d& robot_T_landmark,
                                   const FloorCheckOptions& options = {});

// ================================================================ pose algebra with covariance
struct PoseWithCovariance {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Matrix6d covariance = Matrix6d::Zero();  // convention at the top of this file
};

// The pose with the perturbation delta = (dt, dtheta) applied: (t + dt, Exp(dtheta) R).
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& pose, const Vector6d& delta);
// The perturbation taking `reference` to `pose`: (t - t_ref, Log(R R_ref^T)); inverse of perturbed().
Vector6d difference(const Eigen::Isometry3d& pose, const Eigen::Isometry3d& reference);

// First-order Jacobians of a_T_c = a_T_b * b_T_c with respect to the perturbations of each factor.
struct ComposeJacobians {
  Matrix6d wrt_a_T_b;  // [[I, -[R_ab t_bc]x], [0, I]]
  Matrix6d wrt_b_T_c;  // [[R_ab, 0], [0, R_ab]]
};
ComposeJacobians compose_jacobians(const Eigen::Isometry3d& a_T_b, const Eigen::Isometry3d& b_T_c);
// Jacobian of b_T_a = a_T_b^-1: [[-R^T, [t_ba]x R^T], [0, -R^T]].
Matrix6d inverse_jacobian(const Eigen::Isometry3d& a_T_b);
// Covariances propagated to first order; the two factors are independent.
PoseWithCovariance compose(const PoseWithCovariance& a_T_b, const PoseWithCovariance& b_T_c);
PoseWithCovariance inverse(const PoseWithCovariance& a_T_b);
// 3x3 covariance of project_to_floor(pose) in (x, y, yaw).
Eigen::Matrix3d floor_covariance(const PoseWithCovariance& map_T_body);

// Names what is wrong with a covariance (non-finite, asymmetric, not positive semi-definite); empty
// when valid.
std::string validate_covariance(const Matrix6d& covariance);

// ================================================================ (4) landmark registry
enum class LandmarkKind { Object, Navigation };
const char* to_string(LandmarkKind kind);  // "object", "navigation"

struct RegistryEntry {
  int id = 0;  // >= 0, unique in a registry
  LandmarkKind kind = LandmarkKind::Navigation;
  std::string name;  // optional; "" = none
  Eigen::Isometry3d map_T_landmark = Eigen::Isometry3d::Identity();
  std::optional<Matrix6d> covariance;  // of map_T_landmark (survey uncertainty)
  int line = 0;                        // 1-based line in its file; 0 if built in code
};

struct Registry {
  std::string frame = "map";  // name of the map frame
  std::vector<RegistryEntry> landmarks;
  const RegistryEntry* find(int id) const;  // nullptr when absent
  std::string validate() const;             // duplicate ids, negative ids, non-rigid poses, bad covariances
};

// YAML format in docs/maps.md. Strict: unknown keys, missing keys, wrong types, a quaternion whose
// norm is not 1 (+-1e-3), both or neither of quat/rpy, duplicate ids are errors
// "SOURCE:LINE:COLUMN: landmarks[2].map_T_landmark.quat: ..." (qrl::Error).
Registry parse_registry(std::string_view yaml_text, const std::string& source = "registry");
Registry read_registry(const std::filesystem::path& path);
std::string to_yaml(const Registry& registry);  // shortest exact doubles: xyz and covariance round-trip exactly
void write_registry(const std::filesystem::path& path, const Registry& registry);

struct Localization {
  PoseWithCovariance map_T_robot;  // covariance propagated to first order from both inputs
  Eigen::Matrix3d floor_covariance = Eigen::Matrix3d::Zero();  // of check.floor, (x, y, yaw)
  RobotPose check;  // the floor pose and the height/tilt consistency check
};

// map_T_robot = map_T_landmark * robot_T_landmark^-1 with its covariance: the detection's (robot frame)
// plus the registry entry's if it has one.
Localization localize(const PoseWithCovariance& robot_T_landmark, const RegistryEntry& entry,
                      const FloorCheckOptions& options = {});

// ================================================================ (3) semantic map
// One reading of an object landmark: its decoded payload and, if known, where it was.
struct ObjectReading {
  payload::ObjectLandmark object;
  std::optional<Eigen::Isometry3d> map_T_landmark;  // map_T_robot (when read) * robot_T_landmark (detected)
  std::optional<Matrix6d> covariance;               // of map_T_landmark
  std::optional<double> stamp;                      // s (Unix time) when it was read
  std::string source;                               // where the reading came from, e.g. "tour.jsonl:3"
};

struct SemanticEntry {
  payload::ObjectLandmark object;                   // the payload's fields (sizes in cm there)
  std::optional<Eigen::Isometry3d> map_T_landmark;  // fused pose estimate; none until a reading had one
  std::optional<Matrix6d> covariance;               // of the estimate, while every fused reading had one
  int pose_readings = 0;                            // readings fused into the pose
  std::optional<FloorPose> approach;         // floor pose in front of the landmark, facing it (none: no pose,
                                             // or the landmark faces too far up or down to have a front)
  double approach_distance = 0.0;            // m, the distance the approach pose was computed with
  int times_seen = 0;                        // readings merged (duplicates and conflicting readings excluded)
  double first_seen = 0.0, last_seen = 0.0;  // s, Unix time
  std::vector<double> stamps;                // the stamps of the stamped readings merged, ascending

  Eigen::Vector3d size_m() const;  // (length, width, height) in metres
};

// A reading that disagrees with the stored entry; the stored entry is left as it was.
struct Conflict {
  int id = 0;
  std::string name;    // the stored entry's name
  std::string field;   // "name", "size", "related", "room", "attributes" or "pose"
  std::string stored;  // the stored value, as text
  std::string read;    // the value read, as text
  std::optional<double> stamp;
  std::string source;
  std::string message;  // one line saying what differs and by how much
  bool operator==(const Conflict&) const = default;
};

struct MergeOptions {
  double approach_distance = 0.5;               // m, from the landmark along its z axis, on the floor
  double max_approach_tilt = qrl::deg2rad(60);  // rad: no approach pose if the z axis is further from
                                                // the horizontal (a landmark lying face up)
  double position_tolerance = 0.30;             // m: a reading further from the stored pose conflicts
  double angle_tolerance = qrl::deg2rad(20);    // rad: likewise for the orientation
  std::string validate() const;
};

enum class MergeOutcome {
  Added,      // a new entry
  Updated,    // an existing entry (same id and name) seen again; its pose re-estimated
  Duplicate,  // a stamped reading already merged (same id and stamp): nothing changed
  Conflict,   // disagrees with the stored entry: nothing changed, `conflicts` says why
};
const char* to_string(MergeOutcome outcome);

struct MergeResult {
  MergeOutcome outcome = MergeOutcome::Added;
  std::vector<Conflict> conflicts;  // for MergeOutcome::Conflict (also appended to the map's list)
  std::vector<std::string> warnings;  // an implausible but well-formed reading (e.g. a 0 cm or a 9.99 m size)
};

// Sizes (cm) beyond which an object landmark's size is implausible for an indoor object: merged (the
// payload is what it is), with a warning naming the landmark.
inline constexpr int kMaxPlausibleObjectSizeCm = 500;

// The global semantic map: one entry per object landmark id, sorted by id. Merge policy (docs/maps.md):
// the key is the id; a reading with the stored name and fields updates the entry (times seen, and the
// pose: covariance-weighted if both sides have a covariance, else the running mean of the readings);
// a reading that differs in any field, or whose pose is beyond the tolerances, is a conflict; a
// stamped reading already merged is a duplicate. Merging the same readings again changes nothing.
class SemanticMap {
 public:
  static constexpr int kVersion = 1;

  // `now` (s, Unix time) stands for the reading's stamp when it has none. Throws qrl::Error for a
  // reading the payload parser would have refused (a struct built in code), a non-finite or non-rigid
  // pose, or a bad covariance; an implausible size is merged with a warning.
  MergeResult merge(const ObjectReading& reading, double now, const MergeOptions& options = {});

  const std::vector<SemanticEntry>& objects() const { return objects_; }
  const std::vector<Conflict>& conflicts() const { return conflicts_; }
  const SemanticEntry* find(int id) const;
  // Entries whose name equals `name` or its payload abbreviation, ignoring case.
  std::vector<const SemanticEntry*> find_by_name(std::string_view name) const;

  // Schema in docs/maps.md. from_json is strict and throws qrl::Error "SOURCE: /objects/3/size/width:
  // expected a number, got string".
  nlohmann::json to_json() const;
  static SemanticMap from_json(const nlohmann::json& json, const std::string& source = "semantic map");

 private:
  MergeResult merge_checked(const ObjectReading& reading, double when, const MergeOptions& options);
  std::vector<SemanticEntry> objects_;
  std::vector<Conflict> conflicts_;
};

// JSON of one entry (the element of "objects"), also what `qrlandmark map query` prints.
nlohmann::json to_json(const SemanticEntry& entry);

SemanticMap load_semantic_map(const std::filesystem::path& path);  // syntax errors name the byte offset
void save_semantic_map(const std::filesystem::path& path, const SemanticMap& map);  // atomic

// Approach pose for a landmark pose (nullopt if its z axis is more than max_tilt from the horizontal).
std::optional<FloorPose> approach_pose(const Eigen::Isometry3d& map_T_landmark, double distance,
                                       double max_tilt = qrl::deg2rad(60));

// ================================================================ (5) inputs of `map build`
// A file of readings (format in docs/maps.md), detected from its first non-blank character:
// - '{': JSON lines, one object per line: {"payload": TEXT, "map_T_landmark": POSE} or
//   {"payload": TEXT, "map_T_robot": POSE, "robot_T_landmark": POSE}, optional "stamp" (s); POSE is
//   {"xyz": [3], "quat": [x, y, z, w]} or {"xyz": [3], "rpy": [3]} with an optional "covariance" [36].
//   Other keys are ignored with a warning (the detector's output carries more).
// - otherwise: decoded payload text, one payload per line (blank lines skipped), no pose.
// Navigation payloads are skipped with a warning. Errors: "SOURCE:LINE: /map_T_robot/xyz: ..."
struct ReadingsFile {
  std::vector<ObjectReading> readings;
  std::vector<std::string> warnings;
};
ReadingsFile parse_readings(std::string_view text, const std::string& source);
ReadingsFile read_readings(const std::filesystem::path& path);

// Pose JSON as above ({"xyz", "quat" | "rpy", optional "covariance"}). parse_pose_json throws
// qrl::Error "SOURCE: PATH/xyz: ..." with `path` a JSON pointer prefix.
struct PoseJson {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  std::optional<Matrix6d> covariance;
};
nlohmann::json pose_to_json(const Eigen::Isometry3d& pose, const std::optional<Matrix6d>& covariance = {});
PoseJson parse_pose_json(const nlohmann::json& json, const std::string& source, const std::string& path = "");

}  // namespace qrl::map

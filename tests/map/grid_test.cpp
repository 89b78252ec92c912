// Occupancy grid rules and the ROS map_server files.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "map_test_support.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {
namespace {

using test::test_room;

Cell cell_at(const OccupancyGrid& g, double x, double y) {
  auto c = g.cell_of(x, y);
  if (!c) throw std::runtime_error("point outside the grid");
  return g.at((*c)[0], (*c)[1]);
}

// Expected figures for the test room at 0.05 m, walls 0.10 m, border 1, worked out by hand:
// - extent: walls reach 0.05 m beyond the room ([-0.05, 4.05] x [-0.05, 3.05]), plus one border cell:
//   origin (-0.10, -0.10), 84 x 64 cells = 5376;
// - walls: the ring [-0.05, 4.05] x [-0.05, 3.05] minus [0.05, 3.95] x [0.05, 2.95]:
//   82 * 62 - 78 * 58 = 5084 - 4524 = 560 cells, 276 of them inside the room;
// - doors: d1 x in [1.55, 2.45] (18 columns) x 2 rows = 36; d2 y in [1.1, 1.9] (16 rows) x 2 columns = 32;
// - objects: b1 [0.5, 1.5] x [1.7, 2.3] = 20 * 12 = 240; t1 [2.6, 3.4] x [0.8, 1.2] = 16 * 8 = 128;
// occupied = 560 - 36 - 32 + 240 + 128 = 860; free = 4800 - 276 - 368 + 68 = 4224; unknown = 292.
TEST(Grid, TestRoomCountsAndCells) {
  const GridResult r = build_grid(test_room());
  const OccupancyGrid& g = r.grid;
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  EXPECT_EQ(g.width, 84);
  EXPECT_EQ(g.height, 64);
  EXPECT_NEAR(g.origin.x(), -0.10, 1e-12);
  EXPECT_NEAR(g.origin.y(), -0.10, 1e-12);
  EXPECT_DOUBLE_EQ(g.resolution, 0.05);
  const auto n = g.counts();
  EXPECT_EQ(n.occupied, 860u);
  EXPECT_EQ(n.free, 4224u);
  EXPECT_EQ(n.unknown, 292u);

  // Kinds of cell: count each.
  std::size_t walls = 0, doors = 0, objects = 0;
  for (Cell c : g.cells) {
    walls += c == Cell::Wall;
    doors += c == Cell::Door;
    objects += c == Cell::Object;
  }
  EXPECT_EQ(walls, 560u - 68u);
  EXPECT_EQ(doors, 68u);
  EXPECT_EQ(objects, 368u);

  // Specific cells (points chosen inside a cell, away from its edges).
  EXPECT_EQ(cell_at(g, 2.02, 0.02), Cell::Door);      // south door, inner half of the wall
  EXPECT_EQ(cell_at(g, 2.02, -0.02), Cell::Door);     // south door, outer half
  EXPECT_EQ(cell_at(g, 1.57, 0.02), Cell::Door);      // first door column
  EXPECT_EQ(cell_at(g, 1.52, 0.02), Cell::Wall);      // just west of the opening
  EXPECT_EQ(cell_at(g, 3.97, 1.52), Cell::Door);      // east door
  EXPECT_EQ(cell_at(g, 3.97, 1.07), Cell::Wall);      // just south of it
  EXPECT_EQ(cell_at(g, 1.02, 0.02), Cell::Wall);      // south wall
  EXPECT_EQ(cell_at(g, 1.02, -0.02), Cell::Wall);     // its outer half, outside the room
  EXPECT_EQ(cell_at(g, -0.03, -0.03), Cell::Wall);    // square cap closes the outer corner
  EXPECT_EQ(cell_at(g, 1.02, 2.02), Cell::Object);    // bed
  EXPECT_EQ(cell_at(g, 3.02, 1.02), Cell::Object);    // table
  EXPECT_EQ(cell_at(g, 2.02, 1.52), Cell::Free);      // middle of the room
  EXPECT_EQ(cell_at(g, 0.07, 1.52), Cell::Free);      // the placement hangs on the wall, not an obstacle
  EXPECT_EQ(cell_at(g, -0.08, 1.52), Cell::Unknown);  // border, outside the room
  EXPECT_EQ(cell_at(g, 2.02, -0.07), Cell::Unknown);  // beyond the door's outer edge
  EXPECT_EQ(g.occupancy_at(0, 0), Occupancy::Unknown);
  EXPECT_FALSE(g.cell_of(-0.11, 1.0).has_value());
  EXPECT_FALSE(g.cell_of(4.11, 1.0).has_value());
  EXPECT_THROW(g.at(84, 0), Error);

  // The placement item's pose and the labels of doors and objects.
  ASSERT_TRUE(r.map_T_landmark.has_value());
  EXPECT_TRUE(r.map_T_landmark->translation().isApprox(Eigen::Vector3d(0, 1.5, 1.2)));
  EXPECT_EQ(r.labels.size(), 4u);
}

TEST(Grid, SameRoomFromPayloadText) {
  const auto parsed = payload::parse_navigation(test::kTestRoomText);
  ASSERT_TRUE(parsed) << parsed.error.to_string();
  EXPECT_EQ(*parsed.value, test_room());
  EXPECT_EQ(build_grid(*parsed.value).grid.cells, build_grid(test_room()).grid.cells);
}

TEST(Grid, WallThicknessOption) {
  GridOptions o;
  o.wall_thickness = 0.20;
  const OccupancyGrid g = build_grid(test_room(), o).grid;
  EXPECT_EQ(cell_at(g, 1.02, 0.07), Cell::Wall);  // 0.075 is inside +-0.10
  EXPECT_EQ(cell_at(g, 1.02, 0.12), Cell::Free);
  EXPECT_EQ(cell_at(g, 1.02, -0.07), Cell::Wall);
  EXPECT_NEAR(g.origin.x(), -0.15, 1e-12);  // the walls reach 0.10 m out, plus the border
  EXPECT_EQ(g.width, 86);
  EXPECT_EQ(cell_at(build_grid(test_room()).grid, 1.02, 0.07), Cell::Free);
}

TEST(Grid, ResolutionAndBorderOptions) {
  GridOptions o;
  o.resolution = 0.10;
  o.border_cells = 3;
  const OccupancyGrid g = build_grid(test_room(), o).grid;
  // Walls reach [-0.05, 4.05]: cells [-0.1, 4.1] (42 columns) plus 3 on each side.
  EXPECT_EQ(g.width, 48);
  EXPECT_NEAR(g.origin.x(), -0.40, 1e-12);
  for (int iy = 0; iy < g.height; ++iy) {
    for (int ix : {0, 1, 2, g.width - 3, g.width - 2, g.width - 1}) ASSERT_EQ(g.at(ix, iy), Cell::Unknown);
  }
  o.border_cells = 0;
  EXPECT_EQ(build_grid(test_room(), o).grid.width, 42);
}

TEST(Grid, DoorCutsAcrossSplitWallAndSnapsToTheWall) {
  payload::NavigationLandmark room;
  room.room_length_cm = 400;
  room.room_width_cm = 300;
  // The south wall in two pieces around a 1 m door whose centre is written 3 cm north of the wall.
  room.items = {{'w', 1, {0, 0, 150, 0}}, {'w', 2, {250, 0, 400, 0}}, {'d', 1, {200, 3, 100, 1}}};
  const GridResult r = build_grid(room);
  EXPECT_TRUE(r.warnings.empty());
  const OccupancyGrid& g = r.grid;
  EXPECT_EQ(cell_at(g, 1.52, 0.02), Cell::Door);  // where the wall's square cap reached
  EXPECT_EQ(cell_at(g, 2.47, -0.02), Cell::Door);
  EXPECT_EQ(cell_at(g, 2.02, -0.02), Cell::Door);  // snapped: the whole thickness, not y in [-0.02, 0.08]
  EXPECT_EQ(cell_at(g, 2.02, 0.07), Cell::Free);   // room, not door
  EXPECT_EQ(cell_at(g, 1.47, 0.02), Cell::Wall);
  EXPECT_EQ(cell_at(g, 2.52, 0.02), Cell::Wall);
}

TEST(Grid, NorthSouthDoorNeedsAWallParallelToY) {
  payload::NavigationLandmark room;
  room.room_length_cm = 400;
  room.room_width_cm = 300;
  // A north-south door written on the south wall (parallel to x): it lies on no wall parallel to its
  // opening, so it is cut at its centre and reported.
  room.items = {{'w', 1, {0, 0, 400, 0}}, {'d', 1, {200, 0, 90, 0}}};
  const GridResult r = build_grid(room);
  ASSERT_EQ(r.warnings.size(), 2u);
  EXPECT_NE(r.warnings[0].find("d1"), std::string::npos);
  EXPECT_NE(r.warnings[0].find("north-south"), std::string::npos);
  // Its cut reaches 0.45 m south of the room: clipped at half a wall beyond it (docs/reliability.md).
  EXPECT_NE(r.warnings[1].find("door d1 reaches beyond the room"), std::string::npos);
  // The cut spans y in [-0.45, 0.45] and x in [1.95, 2.05]: the wall stays closed beside it.
  EXPECT_EQ(cell_at(r.grid, 2.02, 0.02), Cell::Door);
  EXPECT_EQ(cell_at(r.grid, 2.07, 0.02), Cell::Wall);
}

TEST(Grid, PlacementOnlyAndTinyObject) {
  payload::NavigationLandmark room;
  room.room_length_cm = 200;
  room.room_width_cm = 200;
  room.items = {{'P', 1, {100, 100, 80, 90}}, {'c', 1, {100, 50, 1, 1}}};
  const GridResult r = build_grid(room);
  EXPECT_EQ(cell_at(r.grid, 1.02, 1.02), Cell::Free);
  ASSERT_EQ(r.warnings.size(), 1u);  // the 2 cm object covers no cell centre
  EXPECT_NE(r.warnings[0].find("c1"), std::string::npos);
  EXPECT_EQ(r.grid.counts().occupied, 0u);
  ASSERT_TRUE(r.map_T_landmark);
}

TEST(Grid, InvalidInputsAreNamed) {
  GridOptions o;
  o.resolution = 0;
  EXPECT_NE(o.validate().find("resolution"), std::string::npos);
  EXPECT_THROW(build_grid(test_room(), o), Error);
  o = {};
  o.wall_thickness = 0.03;
  EXPECT_NE(o.validate().find("wall_thickness"), std::string::npos);
  o = {};
  o.border_cells = -1;
  EXPECT_NE(o.validate().find("border_cells"), std::string::npos);
  auto room = test_room();
  room.items[4].values[3] = 2;  // door orientation
  try {
    build_grid(room);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("d1"), std::string::npos);
  }
  room = test_room();
  room.room_width_cm = 0;
  EXPECT_THROW(build_grid(room), Error);
}

// ---------------------------------------------------------------- files
struct Pgm {
  int width = 0, height = 0, maxval = 0;
  std::string pixels;
};

// An independent P5 reader: magic, then width, height, maxval separated by whitespace, '#' comments
// to the end of the line, one whitespace byte, then the raster.
Pgm read_pgm(const std::string& bytes) {
  std::size_t pos = 0;
  auto token = [&] {
    for (;;) {
      while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
      if (pos < bytes.size() && bytes[pos] == '#') {
        while (pos < bytes.size() && bytes[pos] != '\n') ++pos;
        continue;
      }
      break;
    }
    const std::size_t start = pos;
    while (pos < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
    return bytes.substr(start, pos - start);
  };
  Pgm p;
  if (token() != "P5") throw std::runtime_error("not P5");
  p.width = std::stoi(token());
  p.height = std::stoi(token());
  p.maxval = std::stoi(token());
  ++pos;  // the single whitespace byte
  p.pixels = bytes.substr(pos);
  return p;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(MapFiles, YamlAndPgmFollowMapServer) {
  test::TempDir dir;
  const GridResult r = build_grid(test_room());
  const OccupancyGrid& g = r.grid;
  const MapFiles files = write_map(g, dir / "room");
  EXPECT_EQ(files.yaml, dir / "room.yaml");
  EXPECT_EQ(files.pgm, dir / "room.pgm");
  EXPECT_EQ(files.png, dir / "room.png");

  const YAML::Node y = YAML::LoadFile(files.yaml.string());
  EXPECT_EQ(y["image"].as<std::string>(), "room.pgm");
  EXPECT_EQ(y["mode"].as<std::string>(), "trinary");
  EXPECT_DOUBLE_EQ(y["resolution"].as<double>(), 0.05);
  ASSERT_EQ(y["origin"].size(), 3u);
  EXPECT_NEAR(y["origin"][0].as<double>(), -0.10, 1e-12);
  EXPECT_NEAR(y["origin"][1].as<double>(), -0.10, 1e-12);
  EXPECT_EQ(y["origin"][2].as<double>(), 0.0);
  EXPECT_EQ(y["negate"].as<int>(), 0);
  const double occupied_thresh = y["occupied_thresh"].as<double>(),
               free_thresh = y["free_thresh"].as<double>();
  EXPECT_DOUBLE_EQ(occupied_thresh, 0.65);
  EXPECT_DOUBLE_EQ(free_thresh, 0.196);
  EXPECT_NE(slurp(files.yaml).find("resolution: 0.05\n"), std::string::npos);  // no 0.05000000000000000277

  const Pgm p = read_pgm(slurp(files.pgm));
  ASSERT_EQ(p.width, g.width);
  ASSERT_EQ(p.height, g.height);
  EXPECT_EQ(p.maxval, 255);
  ASSERT_EQ(p.pixels.size(), static_cast<std::size_t>(g.width * g.height));
  // Only map_saver's three values, and map_server's trinary reading of them gives the grid back.
  for (int row = 0; row < p.height; ++row) {
    for (int col = 0; col < p.width; ++col) {
      const int v = static_cast<unsigned char>(p.pixels[static_cast<std::size_t>(row * p.width + col)]);
      ASSERT_TRUE(v == 0 || v == 205 || v == 254) << v;
      const double occ = (255.0 - v) / 255.0;  // negate 0
      const Occupancy read = occ > occupied_thresh ? Occupancy::Occupied
                             : occ < free_thresh   ? Occupancy::Free
                                                   : Occupancy::Unknown;
      // Row 0 of the image is the north edge: the lower-left pixel is the origin.
      ASSERT_EQ(read, g.occupancy_at(col, p.height - 1 - row)) << row << " " << col;
    }
  }
  // The row order, by cells near the north-west corner, located from the YAML's origin alone.
  const double ox = y["origin"][0].as<double>(), oy = y["origin"][1].as<double>();
  auto pixel = [&](double x, double yy) {
    const int col = static_cast<int>(std::floor((x - ox) / 0.05));
    const int row = p.height - 1 - static_cast<int>(std::floor((yy - oy) / 0.05));
    return static_cast<unsigned char>(p.pixels[static_cast<std::size_t>(row * p.width + col)]);
  };
  EXPECT_EQ(pixel(0.07, 2.93), 254);                        // inside the north-west corner
  EXPECT_EQ(pixel(-0.03, 3.03), 0);                         // the walls' corner
  EXPECT_EQ(pixel(-0.08, 3.08), 205);                       // the border
  EXPECT_EQ(static_cast<unsigned char>(p.pixels[0]), 205);  // top-left pixel: border
  EXPECT_EQ(static_cast<unsigned char>(p.pixels[static_cast<std::size_t>(p.width + 1)]),
            0);                       // the NW wall corner
  EXPECT_EQ(pixel(1.02, 2.02), 0);    // the bed is in the north half ...
  EXPECT_EQ(pixel(1.02, 0.98), 254);  // ... its mirror image in the south half is free
  EXPECT_EQ(pixel(2.02, 0.02), 254);  // the door is in the south wall ...
  EXPECT_EQ(pixel(2.02, 2.98), 0);    // ... not in the north wall
}

TEST(MapFiles, PreviewShowsKindsLandmarkAndRobot) {
  test::TempDir dir;
  const GridResult r = build_grid(test_room());
  PreviewOptions preview;
  preview.pixels_per_cell = 5;
  preview.map_T_landmark = r.map_T_landmark;
  preview.robot = FloorPose{2.0, 1.5, kPi};
  preview.labels = r.labels;
  const MapFiles files = write_map(r.grid, dir / "room.yaml", preview);  // the extension is dropped
  EXPECT_EQ(files.png, dir / "room.png");
  const cv::Mat img = cv::imread(files.png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 84 * 5);
  EXPECT_EQ(img.rows, 64 * 5);
  auto bgr = [&](double x, double y) {
    const int col = static_cast<int>((x - r.grid.origin.x()) / 0.05 * 5);
    const int row = static_cast<int>((r.grid.origin.y() + 64 * 0.05 - y) / 0.05 * 5);
    return img.at<cv::Vec3b>(row, col);
  };
  EXPECT_EQ(bgr(1.5775, -0.0225), cv::Vec3b(80, 180, 60));    // door: green
  EXPECT_EQ(bgr(3.0025, 3.0225), cv::Vec3b(50, 50, 50));      // wall
  EXPECT_EQ(bgr(0.5275, 1.7275), cv::Vec3b(0, 140, 255));     // object: orange
  EXPECT_EQ(bgr(-0.0725, 1.0025), cv::Vec3b(160, 160, 160));  // unknown
  EXPECT_EQ(bgr(3.0025, 2.5025), cv::Vec3b(255, 255, 255));   // free
  // Drawn marks are anti-aliased: compare with a tolerance.
  auto near = [](cv::Vec3b a, cv::Vec3b b) {
    return std::abs(a[0] - b[0]) <= 40 && std::abs(a[1] - b[1]) <= 40 && std::abs(a[2] - b[2]) <= 40;
  };
  EXPECT_TRUE(near(bgr(0.0, 1.5), cv::Vec3b(0, 0, 220)));    // the landmark: red disc
  EXPECT_TRUE(near(bgr(0.3, 1.5), cv::Vec3b(0, 0, 220)));    // its arrow points east (facing 0)
  EXPECT_TRUE(near(bgr(1.75, 1.5), cv::Vec3b(220, 90, 0)));  // the robot's heading line points west
  EXPECT_EQ(bgr(2.25, 1.5), cv::Vec3b(255, 255, 255));       // nothing east of the robot

  PreviewOptions bad;
  bad.pixels_per_cell = -1;
  EXPECT_THROW(render_preview_png(r.grid, bad), Error);
}

TEST(MapFiles, StemHandling) {
  EXPECT_EQ(map_files("out/room").yaml, "out/room.yaml");
  EXPECT_EQ(map_files("out/room.pgm").png, "out/room.png");
  EXPECT_EQ(map_files("out/room.v2").pgm, "out/room.v2.pgm");
  EXPECT_THROW(write_map(build_grid(test_room()).grid, "/nonexistent-folder/room"), Error);
}

}  // namespace
}  // namespace qrl::map

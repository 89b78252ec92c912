// Occupancy grid of a navigation landmark and its ROS map_server files (YAML + PGM) and PNG preview.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "detail.hpp"
#include "qrlandmark/map.hpp"

namespace qrl::map {

namespace {

// Boundary tolerance of the "cell centre inside the shape" rule: a centre exactly on an edge counts
// as inside, whatever the rounding of its coordinates.
constexpr double kInsideTolerance = 1e-9;

// An oriented rectangle: centre c, unit axis u, half extents along u and along v = u rotated +90 deg.
struct Rect {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  Eigen::Vector2d u = Eigen::Vector2d::UnitX();
  double half_u = 0, half_v = 0;

  Eigen::Vector2d v() const { return {-u.y(), u.x()}; }
  bool contains(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d d = p - c;
    return std::abs(d.dot(u)) <= half_u + kInsideTolerance &&
           std::abs(d.dot(v())) <= half_v + kInsideTolerance;
  }
  // Axis-aligned bounding box (min, max).
  std::pair<Eigen::Vector2d, Eigen::Vector2d> bounds() const {
    const Eigen::Vector2d e = (u * half_u).cwiseAbs() + (v() * half_v).cwiseAbs();
    return {c - e, c + e};
  }
};

std::string item_name(const payload::NavItem& item) {
  return std::string(1, item.kind) + std::to_string(item.number);
}

std::string metres(double v) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << v;
  return s.str();
}

Eigen::Vector2d cm(int x, int y) { return Eigen::Vector2d(x, y) / 100.0; }

// The wall rectangle: the segment widened to `thickness` and extended by thickness / 2 at both ends.
Rect wall_rect(const payload::NavItem& w, double thickness) {
  const Eigen::Vector2d a = cm(w.values[0], w.values[1]), b = cm(w.values[2], w.values[3]);
  Rect r;
  r.c = 0.5 * (a + b);
  const double len = (b - a).norm();
  r.u = len > 0 ? Eigen::Vector2d((b - a) / len) : Eigen::Vector2d::UnitX();
  r.half_u = 0.5 * len + 0.5 * thickness;
  r.half_v = 0.5 * thickness;
  return r;
}

class Painter {
 public:
  explicit Painter(OccupancyGrid& g) : g_(g) {}
  // Sets every cell whose centre lies in `r` to `value`; returns how many cells that was.
  std::size_t fill(const Rect& r, Cell value) {
    auto [lo, hi] = r.bounds();
    const int ix0 = std::max(0, static_cast<int>(std::floor((lo.x() - g_.origin.x()) / g_.resolution)) - 1);
    const int iy0 = std::max(0, static_cast<int>(std::floor((lo.y() - g_.origin.y()) / g_.resolution)) - 1);
    const int ix1 =
        std::min(g_.width - 1, static_cast<int>(std::floor((hi.x() - g_.origin.x()) / g_.resolution)) + 1);
    const int iy1 =
        std::min(g_.height - 1, static_cast<int>(std::floor((hi.y() - g_.origin.y()) / g_.resolution)) + 1);
    std::size_t n = 0;
    for (int iy = iy0; iy <= iy1; ++iy) {
      for (int ix = ix0; ix <= ix1; ++ix) {
        if (r.contains(g_.centre(ix, iy))) {
          g_.cells[static_cast<std::size_t>(ix) + static_cast<std::size_t>(iy) * g_.width] = value;
          ++n;
        }
      }
    }
    return n;
  }

 private:
  OccupancyGrid& g_;
};

}  // namespace

Occupancy occupancy(Cell cell) {
  switch (cell) {
    case Cell::Free:
    case Cell::Door:
      return Occupancy::Free;
    case Cell::Wall:
    case Cell::Object:
      return Occupancy::Occupied;
    case Cell::Unknown:
      break;
  }
  return Occupancy::Unknown;
}

const char* to_string(Cell cell) {
  switch (cell) {
    case Cell::Unknown:
      return "unknown";
    case Cell::Free:
      return "free";
    case Cell::Wall:
      return "wall";
    case Cell::Door:
      return "door";
    case Cell::Object:
      return "object";
  }
  return "?";
}

std::string GridOptions::validate() const {
  if (!(resolution > 0) || !(resolution <= 10.0)) return "resolution must be in (0, 10] m";
  if (!(wall_thickness >= resolution) || !std::isfinite(wall_thickness)) {
    // Thinner walls can fall between cell centres and leave holes a planner would drive through.
    return "wall_thickness (" + detail::format_double(wall_thickness) +
           " m) must be at least the resolution (" + detail::format_double(resolution) + " m)";
  }
  if (border_cells < 0 || border_cells > 1000) return "border_cells must be in 0..1000";
  return {};
}

Cell OccupancyGrid::at(int ix, int iy) const {
  if (!contains(ix, iy)) {
    throw Error("cell (" + std::to_string(ix) + ", " + std::to_string(iy) + ") is outside the " +
                std::to_string(width) + "x" + std::to_string(height) + " grid");
  }
  return cells[static_cast<std::size_t>(ix) + static_cast<std::size_t>(iy) * width];
}

std::optional<std::array<int, 2>> OccupancyGrid::cell_of(double x, double y) const {
  const double fx = std::floor((x - origin.x()) / resolution), fy = std::floor((y - origin.y()) / resolution);
  if (!(fx >= 0 && fy >= 0 && fx < width && fy < height)) return std::nullopt;
  return std::array<int, 2>{static_cast<int>(fx), static_cast<int>(fy)};
}

Eigen::Vector2d OccupancyGrid::centre(int ix, int iy) const {
  return origin + resolution * Eigen::Vector2d(ix + 0.5, iy + 0.5);
}

OccupancyGrid::Counts OccupancyGrid::counts() const {
  Counts c;
  for (Cell cell : cells) {
    switch (occupancy(cell)) {
      case Occupancy::Free:
        ++c.free;
        break;
      case Occupancy::Occupied:
        ++c.occupied;
        break;
      case Occupancy::Unknown:
        ++c.unknown;
        break;
    }
  }
  return c;
}

GridResult build_grid(const payload::NavigationLandmark& room, const GridOptions& options) {
  if (auto why = options.validate(); !why.empty()) throw Error("grid options: " + why);
  if (room.room_length_cm <= 0 || room.room_width_cm <= 0) {
    throw Error("room size " + std::to_string(room.room_length_cm) + "x" +
                std::to_string(room.room_width_cm) + " cm: both must be > 0");
  }
  // The struct may come from code rather than the parser: hold it to every rule of the payload
  // (points inside the room, value ranges, at most kMaxNavItems items, one placement).
  if (const auto encoded = payload::encode(room); !encoded) {
    std::string which;  // "item[4].values[3]" -> " (item d1)"
    std::size_t index = 0;
    if (std::sscanf(encoded.error.field.c_str(), "item[%zu]", &index) == 1 && index < room.items.size()) {
      which = " (item " + item_name(room.items[index]) + ")";
    }
    throw Error("navigation landmark refused" + which + ": " + encoded.error.to_string());
  }
  const double t = options.wall_thickness;
  GridResult out;
  const Rect room_rect{cm(room.room_length_cm, room.room_width_cm) / 2, Eigen::Vector2d::UnitX(),
                       room.room_length_cm / 200.0, room.room_width_cm / 200.0};

  // Shapes, in painting order per kind.
  std::vector<std::pair<const payload::NavItem*, Rect>> walls, doors, objects;
  for (const auto& item : room.items) {
    switch (item.item_kind()) {
      case payload::ItemKind::Wall:
        walls.emplace_back(&item, wall_rect(item, t));
        break;
      case payload::ItemKind::Object: {
        Rect r{cm(item.values[0], item.values[1]), Eigen::Vector2d::UnitX(), item.values[2] / 100.0,
               item.values[3] / 100.0};
        objects.emplace_back(&item, r);
        out.labels.push_back({item_name(item), r.c, Cell::Object});
        break;
      }
      case payload::ItemKind::Placement:
        out.map_T_landmark = placement_pose(item);
        break;
      case payload::ItemKind::Door:
        break;  // below, once the walls are known
    }
  }
  for (const auto& item : room.items) {
    if (item.item_kind() != payload::ItemKind::Door) continue;
    const int orientation = item.values[3];
    if (orientation != payload::kDoorNorthSouth && orientation != payload::kDoorEastWest) {
      throw Error("door " + item_name(item) + ": orientation " + std::to_string(orientation) +
                  " is neither 0000 (north-south) nor 0001 (east-west)");
    }
    const bool north_south = orientation == payload::kDoorNorthSouth;
    const Eigen::Vector2d centre = cm(item.values[0], item.values[1]);
    const double width = item.values[2] / 100.0;
    Rect r{centre, north_south ? Eigen::Vector2d::UnitY() : Eigen::Vector2d::UnitX(), width / 2, t / 2};
    // Centre the cut on the wall the door lies on: a wall parallel to the opening (within 1 deg) whose
    // thickness holds the door centre and whose extent the opening overlaps; the nearest such wall.
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [w, wr] : walls) {
      if (std::abs(wr.u.x() * r.u.y() - wr.u.y() * r.u.x()) > std::sin(deg2rad(1.0))) continue;
      const Eigen::Vector2d d = centre - wr.c;
      const double across = std::abs(d.dot(wr.v())), along = std::abs(d.dot(wr.u));
      if (across <= t / 2 + kInsideTolerance && along <= wr.half_u + width / 2 && across < best) {
        best = across;
        r.c = wr.c + d.dot(wr.u) * wr.u;
        r.u = wr.u;
      }
    }
    if (!std::isfinite(best)) {
      out.warnings.push_back("door " + item_name(item) + " at (" + metres(centre.x()) + ", " +
                             metres(centre.y()) + ") m lies on no wall parallel to its " +
                             (north_south ? "north-south" : "east-west") +
                             " opening: the opening is cut at the door centre");
    }
    doors.emplace_back(&item, r);
    out.labels.push_back({item_name(item), r.c, Cell::Door});
  }

  // Extent: the room and everything drawn, on a lattice aligned with the room's corner, plus the border.
  // A landmark is untrusted: a door or an object reaching more than half a wall thickness beyond the
  // room (a 99 m object in a 5 m room) is clipped there with a warning instead of growing the map.
  const Eigen::Vector2d room_hi = cm(room.room_length_cm, room.room_width_cm);
  const Eigen::Vector2d clip_lo = -Eigen::Vector2d::Constant(t / 2), clip_hi = room_hi + Eigen::Vector2d::Constant(t / 2);
  for (auto* list : {&doors, &objects}) {
    for (auto& [item, r] : *list) {
      auto [a, b] = r.bounds();
      if (!(a.array() < clip_lo.array() - kInsideTolerance).any() && !(b.array() > clip_hi.array() + kInsideTolerance).any()) {
        continue;
      }
      out.warnings.push_back(std::string(list == &doors ? "door " : "object ") + item_name(*item) +
                             " reaches beyond the room (" + metres(a.x()) + ".." + metres(b.x()) + " x " +
                             metres(a.y()) + ".." + metres(b.y()) + " m): clipped at the room's edge");
      const bool axis_aligned = std::abs(r.u.x()) < 1e-12 || std::abs(r.u.y()) < 1e-12;
      if (!axis_aligned) continue;  // a door on a diagonal wall: the grid's edge clips it
      a = a.cwiseMax(clip_lo);
      b = b.cwiseMin(clip_hi);
      r = Rect{(a + b) / 2, Eigen::Vector2d::UnitX(), std::max(0.0, (b - a).x() / 2), std::max(0.0, (b - a).y() / 2)};
    }
  }
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = room_hi;
  for (const auto* list : {&walls, &doors, &objects}) {
    for (const auto& [item, r] : *list) {
      auto [a, b] = r.bounds();
      lo = lo.cwiseMin(a);
      hi = hi.cwiseMax(b);
    }
  }
  const double res = options.resolution;
  const long ix_lo = static_cast<long>(std::floor(lo.x() / res + 1e-9)) - options.border_cells;
  const long iy_lo = static_cast<long>(std::floor(lo.y() / res + 1e-9)) - options.border_cells;
  const long ix_hi = static_cast<long>(std::ceil(hi.x() / res - 1e-9)) + options.border_cells;
  const long iy_hi = static_cast<long>(std::ceil(hi.y() / res - 1e-9)) + options.border_cells;
  const long cells = (ix_hi - ix_lo) * (iy_hi - iy_lo);
  if (cells > 100'000'000) {
    throw Error("grid of " + std::to_string(ix_hi - ix_lo) + "x" + std::to_string(iy_hi - iy_lo) +
                " cells is too large: use a coarser resolution");
  }
  OccupancyGrid& g = out.grid;
  g.resolution = res;
  g.origin = Eigen::Vector2d(static_cast<double>(ix_lo), static_cast<double>(iy_lo)) * res;
  g.width = static_cast<int>(ix_hi - ix_lo);
  g.height = static_cast<int>(iy_hi - iy_lo);
  g.cells.assign(static_cast<std::size_t>(cells), Cell::Unknown);

  // Steps 2-5 of the documented rule, in order.
  Painter paint(g);
  paint.fill(room_rect, Cell::Free);
  for (const auto* list : {&walls, &doors, &objects}) {
    for (const auto& [item, r] : *list) {
      const Cell value = list == &walls ? Cell::Wall : list == &doors ? Cell::Door : Cell::Object;
      if (paint.fill(r, value) == 0) {
        out.warnings.push_back(std::string(to_string(value)) + " " + item_name(*item) +
                               " covers no cell centre at resolution " + detail::format_double(res) + " m");
      }
    }
  }
  const bool diagonal = std::any_of(walls.begin(), walls.end(), [](const auto& w) {
    return std::abs(w.second.u.x()) > 1e-9 && std::abs(w.second.u.y()) > 1e-9;
  });
  if (diagonal && t < std::sqrt(2.0) * res) {
    out.warnings.push_back("a diagonal wall thinner than sqrt(2) x resolution may have diagonal gaps");
  }
  return out;
}

// ---------------------------------------------------------------- files
MapFiles map_files(const std::filesystem::path& stem) {
  std::filesystem::path base = stem;
  const std::string ext = base.extension().string();
  if (ext == ".yaml" || ext == ".yml" || ext == ".pgm" || ext == ".png") base.replace_extension();
  MapFiles f;
  f.yaml = base;
  f.yaml += ".yaml";
  f.pgm = base;
  f.pgm += ".pgm";
  f.png = base;
  f.png += ".png";
  return f;
}

std::string to_pgm(const OccupancyGrid& grid) {
  std::ostringstream out;
  out << "P5\n# CREATOR: qrlandmark map grid " << detail::format_double(grid.resolution) << " m/pix\n"
      << grid.width << " " << grid.height << "\n255\n";
  std::string bytes = out.str();
  bytes.reserve(bytes.size() + grid.cells.size());
  for (int iy = grid.height - 1; iy >= 0; --iy) {  // the first row is the north edge
    for (int ix = 0; ix < grid.width; ++ix) {
      switch (grid.occupancy_at(ix, iy)) {
        case Occupancy::Free:
          bytes.push_back(static_cast<char>(254));
          break;
        case Occupancy::Occupied:
          bytes.push_back(static_cast<char>(0));
          break;
        case Occupancy::Unknown:
          bytes.push_back(static_cast<char>(205));
          break;
      }
    }
  }
  return bytes;
}

std::string to_map_yaml(const OccupancyGrid& grid, const std::string& image_file) {
  using detail::format_double;
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "image" << YAML::Value << image_file;
  e << YAML::Key << "mode" << YAML::Value << "trinary";
  e << YAML::Key << "resolution" << YAML::Value << format_double(grid.resolution);
  e << YAML::Key << "origin" << YAML::Value << YAML::Flow << YAML::BeginSeq << format_double(grid.origin.x())
    << format_double(grid.origin.y()) << "0" << YAML::EndSeq;
  e << YAML::Key << "negate" << YAML::Value << 0;
  e << YAML::Key << "occupied_thresh" << YAML::Value << "0.65";
  e << YAML::Key << "free_thresh" << YAML::Value << "0.196";
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

std::string PreviewOptions::validate() const {
  if (pixels_per_cell < 0 || pixels_per_cell > 64) return "pixels_per_cell must be in 0..64 (0 = automatic)";
  if (robot && !(std::isfinite(robot->x) && std::isfinite(robot->y) && std::isfinite(robot->yaw))) {
    return "robot pose must be finite";
  }
  return {};
}

std::vector<std::uint8_t> render_preview_png(const OccupancyGrid& grid, const PreviewOptions& preview) {
  if (auto why = preview.validate(); !why.empty()) throw Error("preview options: " + why);
  if (grid.width <= 0 || grid.height <= 0) throw Error("preview of an empty grid");
  const int k =
      preview.pixels_per_cell > 0
          ? preview.pixels_per_cell
          : std::clamp(static_cast<int>(std::lround(600.0 / std::max(grid.width, grid.height))), 1, 16);
  const auto colour = [](Cell c) {
    switch (c) {
      case Cell::Free:
        return cv::Scalar(255, 255, 255);
      case Cell::Wall:
        return cv::Scalar(50, 50, 50);
      case Cell::Door:
        return cv::Scalar(80, 180, 60);  // green (BGR)
      case Cell::Object:
        return cv::Scalar(0, 140, 255);  // orange
      case Cell::Unknown:
        break;
    }
    return cv::Scalar(160, 160, 160);
  };
  cv::Mat img(grid.height * k, grid.width * k, CV_8UC3);
  for (int iy = 0; iy < grid.height; ++iy) {
    const int row = (grid.height - 1 - iy) * k;  // north up
    for (int ix = 0; ix < grid.width; ++ix) {
      img(cv::Rect(ix * k, row, k, k)).setTo(colour(grid.at(ix, iy)));
    }
  }
  // Map point -> pixel (OpenCV: pixel centres at integers), 4 fractional bits for cv drawing.
  constexpr int kShift = 4;
  const auto px = [&](const Eigen::Vector2d& p) {
    const double u = (p.x() - grid.origin.x()) / grid.resolution * k - 0.5;
    const double v = (grid.origin.y() + grid.height * grid.resolution - p.y()) / grid.resolution * k - 0.5;
    return cv::Point(static_cast<int>(std::lround(u * (1 << kShift))),
                     static_cast<int>(std::lround(v * (1 << kShift))));
  };
  const auto length_px = [&](double metres, int min_px) {
    return std::max(min_px, static_cast<int>(std::lround(metres / grid.resolution * k))) << kShift;
  };
  const double font = std::clamp(k / 12.0, 0.3, 0.6);
  for (const auto& label : preview.labels) {
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label.text, cv::FONT_HERSHEY_SIMPLEX, font, 1, &baseline);
    cv::Point at = px(label.position);
    at = cv::Point((at.x >> kShift) - size.width / 2, (at.y >> kShift) + size.height / 2);
    // Keep labels of items on the map's edge (doors in boundary walls) inside the image.
    at.x = std::clamp(at.x, 1, std::max(1, img.cols - size.width - 1));
    at.y = std::clamp(at.y, size.height + 1, std::max(size.height + 1, img.rows - baseline - 1));
    cv::putText(img, label.text, at, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  if (preview.map_T_landmark) {
    const Eigen::Vector3d t = preview.map_T_landmark->translation();
    const Eigen::Vector3d z = preview.map_T_landmark->linear().col(2);
    const Eigen::Vector2d p(t.x(), t.y());
    const cv::Scalar red(0, 0, 220);
    cv::circle(img, px(p), length_px(0.08, 3), red, cv::FILLED, cv::LINE_AA, kShift);
    const Eigen::Vector2d dir(z.x(), z.y());
    if (dir.norm() > 0.1) {
      cv::arrowedLine(img, px(p), px(p + 0.4 * dir.normalized()), red, std::max(2, k / 3), cv::LINE_AA,
                      kShift, 0.3);
    }
  }
  if (preview.robot) {
    const Eigen::Vector2d p(preview.robot->x, preview.robot->y);
    const Eigen::Vector2d dir(std::cos(preview.robot->yaw), std::sin(preview.robot->yaw));
    const cv::Scalar blue(220, 90, 0);
    cv::circle(img, px(p), length_px(0.18, 4), blue, std::max(2, k / 3), cv::LINE_AA, kShift);
    cv::line(img, px(p), px(p + 0.3 * dir), blue, std::max(2, k / 3), cv::LINE_AA, kShift);
  }
  std::vector<std::uint8_t> png;
  if (!cv::imencode(".png", img, png)) throw Error("PNG encoding of the preview failed");
  return png;
}

MapFiles write_map(const OccupancyGrid& grid, const std::filesystem::path& stem,
                   const PreviewOptions& preview) {
  const MapFiles files = map_files(stem);
  const std::vector<std::uint8_t> png = render_preview_png(grid, preview);
  // One update: a crash while writing leaves the old YAML, PGM and PNG together, never a new image
  // under an old YAML (whose resolution and origin would then be wrong).
  write_files_atomic({{files.pgm, to_pgm(grid)},
                      {files.png, std::string(png.begin(), png.end())},
                      {files.yaml, to_map_yaml(grid, files.pgm.filename().string())}});
  return files;
}

}  // namespace qrl::map

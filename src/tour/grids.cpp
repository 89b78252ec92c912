// The tour's grids: merging the rooms' grids into one home grid, the true home, and A* planning.
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "qrlandmark/tour.hpp"

namespace qrl::tour {

namespace {

int rank(map::Cell c) {
  switch (c) {
    case map::Cell::Unknown: return 0;
    case map::Cell::Free: return 1;
    case map::Cell::Wall: return 2;
    case map::Cell::Door: return 3;
    case map::Cell::Object: return 4;
  }
  return 0;
}

Eigen::Vector2d apply(const robot::Pose2& T, const Eigen::Vector2d& p) {
  const double c = std::cos(T.yaw), s = std::sin(T.yaw);
  return {T.x + c * p.x() - s * p.y(), T.y + s * p.x() + c * p.y()};
}

}  // namespace

map::OccupancyGrid merge_grids(const std::vector<std::pair<const map::OccupancyGrid*, robot::Pose2>>& grids,
                               double resolution) {
  if (!(resolution > 0)) throw Error("merge_grids: resolution must be > 0");
  if (grids.empty()) throw Error("merge_grids: no grids");
  // The bounding box of every source grid's corners in the common frame.
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const auto& [g, T] : grids) {
    const Eigen::Vector2d o = g->origin, e(g->width * g->resolution, g->height * g->resolution);
    for (const Eigen::Vector2d& c : {o, Eigen::Vector2d(o + Eigen::Vector2d(e.x(), 0)), Eigen::Vector2d(o + e),
                                     Eigen::Vector2d(o + Eigen::Vector2d(0, e.y()))}) {
      const Eigen::Vector2d w = apply(T, c);
      lo = lo.cwiseMin(w);
      hi = hi.cwiseMax(w);
    }
  }
  map::OccupancyGrid out;
  out.resolution = resolution;
  out.origin = {std::floor(lo.x() / resolution) * resolution, std::floor(lo.y() / resolution) * resolution};
  out.width = static_cast<int>(std::ceil((hi.x() - out.origin.x()) / resolution));
  out.height = static_cast<int>(std::ceil((hi.y() - out.origin.y()) / resolution));
  out.cells.assign(static_cast<std::size_t>(out.width) * out.height, map::Cell::Unknown);
  for (const auto& [g, T] : grids) {
    const robot::Pose2 inv = robot::inverse(T);
    for (int iy = 0; iy < out.height; ++iy) {
      for (int ix = 0; ix < out.width; ++ix) {
        const Eigen::Vector2d p = apply(inv, out.centre(ix, iy));
        const auto cell = g->cell_of(p.x(), p.y());
        if (!cell) continue;
        const map::Cell src = g->at((*cell)[0], (*cell)[1]);
        map::Cell& dst = out.cells[static_cast<std::size_t>(ix) + static_cast<std::size_t>(iy) * out.width];
        if (rank(src) > rank(dst)) dst = src;
      }
    }
  }
  return out;
}

map::OccupancyGrid truth_grid(const Scenario& s, const robot::Pose2& world_T_frame, double resolution) {
  std::vector<map::GridResult> rooms;
  map::GridOptions go;
  go.resolution = resolution;
  for (std::size_t r = 0; r < s.rooms.size(); ++r) rooms.push_back(map::build_grid(s.navigation_payload(r), go));
  std::vector<std::pair<const map::OccupancyGrid*, robot::Pose2>> placed;
  const robot::Pose2 frame_T_world = robot::inverse(world_T_frame);
  for (std::size_t r = 0; r < s.rooms.size(); ++r)
    placed.push_back({&rooms[r].grid, robot::compose(frame_T_world, s.rooms[r].world_T_room())});
  return merge_grids(placed, resolution);
}

std::optional<std::vector<Eigen::Vector2d>> plan_path(const map::OccupancyGrid& grid, const Eigen::Vector2d& start,
                                                      const Eigen::Vector2d& goal, double clearance) {
  const auto s = grid.cell_of(start.x(), start.y()), g = grid.cell_of(goal.x(), goal.y());
  if (!s || !g) return std::nullopt;
  const int W = grid.width, H = grid.height;
  auto idx = [W](int x, int y) { return static_cast<std::size_t>(x) + static_cast<std::size_t>(y) * W; };
  // Blocked: within `clearance` of an occupied or unknown cell (a disc of cells).
  std::vector<char> blocked(static_cast<std::size_t>(W) * H, 0);
  const int r = static_cast<int>(std::ceil(clearance / grid.resolution));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (grid.occupancy_at(x, y) == map::Occupancy::Free) continue;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
          if (dx * dx + dy * dy > r * r) continue;
          const int xx = x + dx, yy = y + dy;
          if (grid.contains(xx, yy)) blocked[idx(xx, yy)] = 1;
        }
    }
  // The robot may start (and end) a little inside the margin: free its own neighbourhood if free space.
  for (const auto& c : {*s, *g}) {
    if (grid.occupancy_at(c[0], c[1]) != map::Occupancy::Free) return std::nullopt;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const int xx = c[0] + dx, yy = c[1] + dy;
        if (grid.contains(xx, yy) && grid.occupancy_at(xx, yy) == map::Occupancy::Free &&
            dx * dx + dy * dy <= (r / 2) * (r / 2))
          blocked[idx(xx, yy)] = 0;
      }
  }
  std::vector<double> cost(blocked.size(), std::numeric_limits<double>::infinity());
  std::vector<int> parent(blocked.size(), -1);
  auto h = [&](int x, int y) {
    const double dx = std::abs(x - (*g)[0]), dy = std::abs(y - (*g)[1]);
    return std::max(dx, dy) + (std::sqrt(2.0) - 1.0) * std::min(dx, dy);
  };
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  cost[idx((*s)[0], (*s)[1])] = 0;
  open.push({h((*s)[0], (*s)[1]), static_cast<int>(idx((*s)[0], (*s)[1]))});
  const int goal_index = static_cast<int>(idx((*g)[0], (*g)[1]));
  while (!open.empty()) {
    const auto [f, i] = open.top();
    open.pop();
    if (i == goal_index) break;
    const int x = i % W, y = i / W;
    if (f - h(x, y) > cost[static_cast<std::size_t>(i)] + 1e-9) continue;  // stale entry
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy) continue;
        const int xx = x + dx, yy = y + dy;
        if (!grid.contains(xx, yy) || blocked[idx(xx, yy)]) continue;
        if (dx && dy && (blocked[idx(x + dx, y)] || blocked[idx(x, y + dy)])) continue;  // no corner cutting
        const double c = cost[static_cast<std::size_t>(i)] + ((dx && dy) ? std::sqrt(2.0) : 1.0);
        if (c < cost[idx(xx, yy)]) {
          cost[idx(xx, yy)] = c;
          parent[idx(xx, yy)] = i;
          open.push({c + h(xx, yy), static_cast<int>(idx(xx, yy))});
        }
      }
  }
  if (!std::isfinite(cost[static_cast<std::size_t>(goal_index)])) return std::nullopt;
  std::vector<std::array<int, 2>> cells;
  for (int i = goal_index; i != -1; i = parent[static_cast<std::size_t>(i)]) cells.push_back({i % W, i / W});
  std::reverse(cells.begin(), cells.end());
  // Line of sight on the blocked map (samples every half cell).
  auto clear = [&](const std::array<int, 2>& a, const std::array<int, 2>& b) {
    const double n = 2.0 * std::max(std::abs(a[0] - b[0]), std::abs(a[1] - b[1])) + 1;
    for (int k = 0; k <= n; ++k) {
      const double t = k / n;
      const int x = static_cast<int>(std::lround(a[0] + t * (b[0] - a[0])));
      const int y = static_cast<int>(std::lround(a[1] + t * (b[1] - a[1])));
      if (blocked[idx(x, y)]) return false;
    }
    return true;
  };
  std::vector<Eigen::Vector2d> out{start};
  std::size_t anchor = 0;
  while (anchor + 1 < cells.size()) {
    std::size_t next = anchor + 1;
    for (std::size_t k = cells.size() - 1; k > anchor + 1; --k)
      if (clear(cells[anchor], cells[k])) {
        next = k;
        break;
      }
    if (next + 1 < cells.size()) out.push_back(grid.centre(cells[next][0], cells[next][1]));
    anchor = next;
  }
  out.push_back(goal);
  return out;
}

int TourResult::landmarks_read() const {
  std::vector<std::size_t> read;
  for (const Approach& a : approaches)
    if (a.read && std::find(read.begin(), read.end(), a.landmark) == read.end()) read.push_back(a.landmark);
  return static_cast<int>(read.size());
}

}  // namespace qrl::tour

// The tour (docs/tour.md): search, approach, read, localise, plan, pass the doors, merge the maps.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <sstream>

#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/tour.hpp"

namespace qrl::tour {

using robot::compose;
using robot::inverse;
using robot::Pose2;
using robot::Twist2;
using robot::wrap_angle;

namespace {

Eigen::Vector2d xy(const Pose2& p) { return {p.x, p.y}; }
Eigen::Vector2d apply(const Pose2& T, const Eigen::Vector2d& p) {
  const double c = std::cos(T.yaw), s = std::sin(T.yaw);
  return {T.x + c * p.x() - s * p.y(), T.y + s * p.x() + c * p.y()};
}
std::string fmt(double v, int digits = 2) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

// A landmark seen in a search view, not yet handled.
struct Candidate {
  Eigen::Vector2d odom_xy = Eigen::Vector2d::Zero();  // its estimated position in {O}
  std::optional<double> facing;                      // yaw of its face's normal in {O} (frame stage)
  double range = 0;                                  // m from the camera when seen
  double view_angle = 0;                             // rad between the normal and the ray to the camera
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();   // ring centre in the view
  std::size_t truth = 0;                             // scene index it is (scoring only)
  bool has_pose = false;
};

struct Handled {
  Eigen::Vector2d odom_xy;
  bool read;
  int tries = 1;
};

class Tour {
 public:
  Tour(const Scenario& s, const TourOptions& o, TourResult& out)
      : s_(s), o_(o), out_(out), drive_(o.sim.approach.drive) {
    sim_ = o.sim;
    sim_.setup = s.setup;
    sim_.keep_steps = true;
    dop_.geometry = s.setup.geometry;
    dop_.decode = false;
    // The true walls (each room's 4 sides, cut at its doors) and furniture, in the world.
    for (const Room& r : s.rooms) {
      for (const auto& ob : r.obstacles) furniture_.push_back({r.origin + ob.centre, ob.size});
      const Eigen::Vector2d c[4] = {r.origin, r.origin + Eigen::Vector2d(r.size.x(), 0), r.origin + r.size,
                                    r.origin + Eigen::Vector2d(0, r.size.y())};
      for (int k = 0; k < 4; ++k) {
        std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> pieces{{c[k], c[(k + 1) % 4]}};
        for (const Door& d : s.doors) {
          std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> next;
          for (const auto& [a, b] : pieces) {
            const Eigen::Vector2d u = (b - a).normalized();
            const double along = (d.centre - a).dot(u), off = std::abs((d.centre - a).x() * u.y() - (d.centre - a).y() * u.x());
            if (off > 0.05 || along < 0 || along > (b - a).norm()) {
              next.push_back({a, b});
              continue;
            }
            if (along - d.width / 2 > 0) next.push_back({a, a + (along - d.width / 2) * u});
            if (along + d.width / 2 < (b - a).norm()) next.push_back({a + (along + d.width / 2) * u, b});
          }
          pieces = next;
        }
        walls_.insert(walls_.end(), pieces.begin(), pieces.end());
      }
    }
    truth_ = s.world_T_start;
    out_.min_clearance_m = clearance(truth_);
    out_.true_path.push_back(truth_);
  }

  void run();

 private:
  const Scenario& s_;
  const TourOptions& o_;
  TourResult& out_;
  sim::Options sim_;
  detect::Options dop_;
  robot::DiffDrive drive_;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> walls_;      // true wall centre lines (world)
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> furniture_;  // true furniture (centre, size)
  Pose2 truth_;                     // {W}, ground truth
  Pose2 belief_;                    // {O}, what the robot believes (odometry, starts at identity)
  double t_ = 0;
  std::uint64_t runs_ = 0;
  int turn_sign_ = 1;               // search turns alternate (the track-width error cancels)
  std::vector<Handled> handled_;
  std::optional<Pose2> map_T_odom_;
  std::optional<Eigen::Vector2d> entry_door_map_;
  std::vector<Eigen::Vector2d> used_doors_map_;
  std::size_t visit_ = 0;
  int fix_visit_ = -1;  // the visit in which map_T_odom_ was last fixed
  int frames_kept_in_visit_ = 0;

  void say(const std::string& line) {
    std::ostringstream s;
    s << "[" << fmt(t_, 1) << " s] " << line;
    out_.events.push_back(s.str());
    if (o_.progress) o_.progress(s.str());
  }
  RoomVisit& visit() const { return out_.visits[visit_]; }
  std::size_t room_now() const { return s_.room_at(xy(truth_)); }

  sim::Scene scene_of(std::size_t room, std::vector<std::size_t>* index = nullptr) const {
    sim::Scene scene;
    for (std::size_t i = 0; i < s_.landmarks.size(); ++i) {
      if (s_.landmarks[i].room != room) continue;
      scene.landmarks.push_back({s_.payload_text(i), s_.landmarks[i].world_T_floor});
      if (index) index->push_back(i);
    }
    return scene;
  }

  // The camera's still view at the true pose (walls are opaque: only the current room's landmarks).
  // The simulator's options in a room: its background clutter.
  sim::Options options_in(std::size_t room) const {
    sim::Options so = sim_;
    if (o_.clutter) {
      so.render.background = imaging::Background::Clutter;
      so.render.clutter_seed = o_.seed * 31 + room;
    }
    return so;
  }

  imaging::Rendered view(std::vector<std::size_t>& index) {
    const sim::Scene scene = scene_of(room_now(), &index);
    const sim::Options so = options_in(room_now());
    sim::Imaging imaging(sim_.setup, scene, so);
    return imaging.render(truth_, Twist2{}, o_.seed * 7777 + (++runs_));
  }

  Eigen::Isometry3d odom_T_cam() const { return belief_.to_isometry() * s_.setup.robot_T_cam; }

  std::optional<Pose2> robot_in_room() const {
    if (!map_T_odom_ || !visit().map_T_room) return std::nullopt;
    return compose(inverse(*visit().map_T_room), compose(*map_T_odom_, belief_));
  }

  // Distance from the true robot centre to the nearest wall (thickness 0.1 m) or piece of furniture.
  double clearance(const Pose2& p) const {
    const Eigen::Vector2d q = xy(p);
    double best = 1e300;
    for (const auto& [a, b] : walls_) {
      const Eigen::Vector2d ab = b - a;
      const double t = std::clamp((q - a).dot(ab) / std::max(1e-12, ab.squaredNorm()), 0.0, 1.0);
      best = std::min(best, (q - (a + t * ab)).norm() - 0.05);
    }
    for (const auto& [c, size] : furniture_) {
      const Eigen::Vector2d d = ((q - c).cwiseAbs() - size / 2).cwiseMax(0.0);
      best = std::min(best, d.norm());
    }
    return best;
  }
  void record(const Pose2& truth) {
    out_.true_path.push_back(truth);
    const double c = clearance(truth);
    out_.min_clearance_m = std::min(out_.min_clearance_m, c);
    if (c < o_.robot_radius) ++out_.collisions;
    if (map_T_odom_) out_.believed_path.push_back(compose(out_.world_T_map, compose(*map_T_odom_, belief_)));
  }

  // Open-loop moves on odometry: turn towards the goal, drive, stop (and turn to `yaw`, {O}).
  void move(const std::optional<Eigen::Vector2d>& goal, const std::optional<double>& yaw) {
    const double dt = 1.0 / sim_.frame_rate;
    robot::DiffDriveSimulator sim(drive_, sim_.odometry, o_.seed * 104729 + (++runs_), truth_);
    const Pose2 belief0 = belief_, truth0 = truth_;
    Twist2 current{};
    const double a = drive_.params().limits.max_accel;
    auto step = [&](const Twist2& cmd) {
      current = drive_.limit(cmd, current, dt);
      sim.step(drive_.to_wheels(current), dt);
      truth_ = sim.odom_T_base_true();
      belief_ = compose(belief0, compose(inverse(truth0), sim.odom_T_base()));
      t_ += dt;
      record(truth_);
    };
    if (goal) {
      bool driving = false;
      for (int k = 0; k < 3000; ++k) {
        const Eigen::Vector2d rel = apply(inverse(belief_), *goal);
        const double dist = rel.norm(), bearing = std::atan2(rel.y(), rel.x());
        if (dist < 0.03) break;
        Twist2 cmd;
        cmd.omega = std::clamp(2.0 * bearing, -o_.transit_turn_rate, o_.transit_turn_rate);
        if (std::abs(bearing) < (driving ? 0.6 : 0.15)) {
          driving = true;
          cmd.v = std::min({o_.transit_speed, 0.7 * std::sqrt(2.0 * a * dist), 0.05 + dist}) * std::cos(bearing);
        } else {
          driving = false;
        }
        step(cmd);
      }
    }
    if (yaw) {
      for (int k = 0; k < 1000; ++k) {
        const double err = wrap_angle(*yaw - belief_.yaw);
        if (std::abs(err) < 0.005 && std::abs(current.omega) < 0.05) break;
        const double w = std::copysign(std::min(o_.transit_turn_rate, std::sqrt(2.0 * 1.5 * std::abs(err)) * 0.8 + 0.02), err);
        step({0.0, std::abs(err) < 0.005 ? 0.0 : w});
      }
    }
    for (int k = 0; k < 60 && (std::abs(current.v) > 1e-4 || std::abs(current.omega) > 1e-4); ++k) step({});
  }

  // A path to the odometry point `goal`: through the current room's grid once it is known, else straight.
  void go_to(const Eigen::Vector2d& goal_odom, const std::optional<double>& yaw) {
    if (visit().grid && map_T_odom_) {
      if (const auto path = path_to(goal_odom)) {
        const Pose2 odom_T_room = compose(inverse(*map_T_odom_), *visit().map_T_room);
        for (std::size_t k = 1; k < path->size(); ++k) move(apply(odom_T_room, (*path)[k]), std::nullopt);
        move(std::nullopt, yaw);
        return;
      }
      const Eigen::Vector2d a = xy(*robot_in_room()), b = *in_room(goal_odom);
      say("no path on the room's grid from " + fmt(a.x()) + ", " + fmt(a.y()) + " to " + fmt(b.x()) + ", " + fmt(b.y()) +
          " (room frame): driving straight");
    }
    move(goal_odom, yaw);
  }

  double yaw_to(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d cam = (odom_T_cam().translation()).head<2>();
    return std::atan2(p.y() - cam.y(), p.x() - cam.x());
  }

  // What the detector says about one landmark of a view, in {O}.
  Candidate candidate_of(const detect::Landmark& l, const imaging::Rendered& img) const {
    Candidate c;
    const Eigen::Isometry3d oTc = odom_T_cam();
    c.pixel = l.ring_center_px;
    if (l.pose && l.pose->ok()) {
      const Eigen::Isometry3d oTl = oTc * l.pose->best.cam_T_landmark;
      c.odom_xy = oTl.translation().head<2>();
      const Eigen::Vector3d n = oTl.linear().col(2);
      c.facing = std::atan2(n.y(), n.x());
      c.range = l.pose->best.cam_T_landmark.translation().norm();
      const Eigen::Vector2d to_cam = oTc.translation().head<2>() - c.odom_xy;
      c.view_angle = std::abs(wrap_angle(std::atan2(to_cam.y(), to_cam.x()) - *c.facing));
      // A printed face is only seen from its front: a normal more than 80 deg from the ray to the
      // camera is a failed pose (grazing views), not a direction to stage on.
      c.has_pose = c.view_angle < deg2rad(80);
      if (!c.has_pose) c.facing.reset();
    } else {
      c.odom_xy = (oTc * (l.bearing.normalized() * l.range_m)).head<2>();
      c.range = l.range_m;
    }
    // Scoring only: which scene landmark this is (nearest true ring centre).
    double best = 1e300;
    for (std::size_t i = 0; i < img.truth.size(); ++i) {
      if (!img.truth[i].in_front) continue;
      const double d = (img.truth[i].ring_center_px - l.ring_center_px).norm();
      if (d < best) {
        best = d;
        c.truth = i;
      }
    }
    return c;
  }

  // Read already, or given up on (a landmark not read is tried again in a later search, up to
  // max_attempts times).
  bool handled(const Eigen::Vector2d& p) const {
    for (const Handled& h : handled_)
      if ((h.odom_xy - p).norm() < o_.known_radius && (h.read || h.tries >= o_.max_attempts)) return true;
    return false;
  }
  void give_up(const Eigen::Vector2d& p) {
    for (Handled& h : handled_)
      if (!h.read && (h.odom_xy - p).norm() < o_.known_radius) {
        ++h.tries;
        h.odom_xy = p;
        return;
      }
    handled_.push_back({p, false});
  }

  void keep_frame(const imaging::Rendered& img, const detect::Detections& d, const std::string& caption) {
    detect::Options ao = dop_;
    out_.frames.push_back({caption, detect::annotate(img.image, s_.setup.camera, d, ao)});
  }

  // A search turn: views every search_step, the landmarks not yet handled, nearest first.
  std::vector<Candidate> search() {
    ++visit().searches;
    const int n = static_cast<int>(std::ceil(2.0 * kPi / o_.search_step - 1e-9));
    std::vector<Candidate> found;
    int views_with = 0;
    // The room's navigation landmark (known in {M} from its own placement item) re-seen from a good
    // angle fixes the odometry drift: the robot's pose from it, as at the first fix.
    std::optional<Eigen::Isometry3d> nav_map;
    if (visit().localised && visit().grid && visit().grid->map_T_landmark)
      nav_map = visit().map_T_room->to_isometry() * *visit().grid->map_T_landmark;
    struct Fix {
      Pose2 map_T_robot, belief;
      double range;
    };
    std::optional<Fix> fix;
    for (int k = 0; k < n; ++k) {
      if (k > 0) move(std::nullopt, wrap_angle(belief_.yaw + turn_sign_ * o_.search_step));
      std::vector<std::size_t> index;
      const imaging::Rendered img = view(index);
      const detect::Detections d = detect::detect(img.image, s_.setup.camera, dop_);
      bool any_new = false;
      for (const detect::Landmark& l : d.landmarks) {
        Candidate c = candidate_of(l, img);
        if (nav_map && c.has_pose && !l.ambiguous && c.range <= 2.5 && c.view_angle >= deg2rad(10) &&
            c.view_angle <= deg2rad(65) && (!fix || c.range < fix->range)) {
          const Eigen::Vector2d expected = apply(inverse(*map_T_odom_), nav_map->translation().head<2>());
          if ((c.odom_xy - expected).norm() < o_.known_radius) {
            const map::RobotPose rp =
                map::robot_pose_from_landmark(*nav_map, s_.setup.robot_T_cam * l.pose->best.cam_T_landmark);
            if (rp.consistent) fix = Fix{{rp.floor.x, rp.floor.y, rp.floor.yaw}, belief_, c.range};
          }
        }
        if (c.range > 12.0 || handled(c.odom_xy) || outside_room(c.odom_xy)) continue;
        any_new = true;
        auto same = std::find_if(found.begin(), found.end(),
                                 [&](const Candidate& f) { return (f.odom_xy - c.odom_xy).norm() < o_.known_radius; });
        if (same == found.end()) {
          found.push_back(c);
        } else if (c.has_pose && (!same->has_pose || c.range < same->range)) {
          *same = c;
        }
      }
      if (any_new && views_with++ == 0 && frames_kept_in_visit_ < 1) {
        ++frames_kept_in_visit_;
        keep_frame(img, d, "search view in the " + s_.rooms[room_now()].name + " (visit " + std::to_string(visit_ + 1) + ")");
      }
    }
    turn_sign_ = -turn_sign_;
    if (fix) {
      const Pose2 before = compose(*map_T_odom_, fix->belief);
      map_T_odom_ = compose(fix->map_T_robot, inverse(fix->belief));
      fix_visit_ = static_cast<int>(visit_);
      ++visit().relocalisations;
      visit().fixes.push_back({t_, *map_T_odom_});
      say("relocalised on the room's navigation landmark seen at " + fmt(fix->range, 1) + " m: corrected " +
          fmt(1000 * (xy(before) - xy(fix->map_T_robot)).norm(), 1) + " mm, " +
          fmt(rad2deg(std::abs(wrap_angle(before.yaw - fix->map_T_robot.yaw))), 2) + " deg");
    }
    std::sort(found.begin(), found.end(), [](const Candidate& a, const Candidate& b) { return a.range < b.range; });
    std::ostringstream s;
    s << "search " << visit().searches << " in visit " << visit_ + 1 << ": " << found.size() << " new landmark"
      << (found.size() == 1 ? "" : "s");
    for (const Candidate& c : found) s << " [" << fmt(c.range, 1) << " m" << (c.has_pose ? "" : ", rings only") << "]";
    say(s.str());
    return found;
  }

  // Turns to the candidate and finds it again in a fresh view; nullopt when it is not there.
  std::optional<Candidate> reacquire(const Candidate& c) {
    move(std::nullopt, yaw_to(c.odom_xy));
    std::vector<std::size_t> index;
    const imaging::Rendered img = view(index);
    const detect::Detections d = detect::detect(img.image, s_.setup.camera, dop_);
    std::optional<Candidate> best;
    // The detection nearest the expected position, or else in its direction (a rings-only range
    // from afar can be off by metres; the bearing is not).
    const Eigen::Vector2d cam = odom_T_cam().translation().head<2>();
    auto bearing_off = [&](const Candidate& n) {
      const Eigen::Vector2d a = n.odom_xy - cam, b = c.odom_xy - cam;
      return std::abs(wrap_angle(std::atan2(a.y(), a.x()) - std::atan2(b.y(), b.x())));
    };
    double best_score = 1e300;
    for (const detect::Landmark& l : d.landmarks) {
      Candidate n = candidate_of(l, img);
      const double dist = (n.odom_xy - c.odom_xy).norm();
      if (handled(n.odom_xy)) continue;
      double score;
      if (dist <= 2.0 * o_.known_radius) score = dist;
      else if (bearing_off(n) < deg2rad(6)) score = 10.0 + bearing_off(n);
      else continue;
      if (score < best_score) {
        best_score = score;
        best = n;
      }
    }
    if (!best && std::getenv("QRL_TOUR_DEBUG")) {
      std::ostringstream m;
      m << "reacquire: expected " << c.odom_xy.transpose() << ", " << d.landmarks.size() << " detections:";
      for (const detect::Landmark& l : d.landmarks) {
        const Candidate n = candidate_of(l, img);
        m << " [" << n.odom_xy.transpose() << " pose " << n.has_pose << " handled " << handled(n.odom_xy) << "]";
      }
      say(m.str());
      out_.frames.push_back({"failed re-acquisition (debug)", detect::annotate(img.image, s_.setup.camera, d, dop_)});
    }
    return best;
  }

  std::optional<Eigen::Vector2d> in_room(const Eigen::Vector2d& odom) const;
  std::optional<std::vector<Eigen::Vector2d>> path_to(const Eigen::Vector2d& odom) const;
  bool outside_room(const Eigen::Vector2d& odom) const;
  std::optional<Eigen::Vector2d> staging_goal(const Candidate& c) const;
  std::vector<Candidate> pending_;  // seen in the last search, not yet handled
  void approach(Candidate c);
  void localise(Approach& a, const payload::NavigationLandmark& nav);
  bool pass_door();
  void place_objects();
};

// The room point of an odometry point, and the room's grid, once the room is mapped.
std::optional<Eigen::Vector2d> Tour::in_room(const Eigen::Vector2d& odom) const {
  if (!map_T_odom_ || !visit().map_T_room) return std::nullopt;
  return apply(compose(inverse(*visit().map_T_room), *map_T_odom_), odom);
}

std::optional<std::vector<Eigen::Vector2d>> Tour::path_to(const Eigen::Vector2d& odom) const {
  const auto rTr = robot_in_room();
  const auto goal = in_room(odom);
  if (!rTr || !goal || !visit().grid) return std::nullopt;
  return plan_path(visit().grid->grid, xy(*rTr), *goal, o_.robot_radius + o_.plan_margin);
}

bool Tour::outside_room(const Eigen::Vector2d& odom) const {
  const auto q = in_room(odom);
  if (!q || !visit().navigation) return false;
  const double L = visit().navigation->room_length_cm / 100.0, W = visit().navigation->room_width_cm / 100.0;
  return q->x() < -0.3 || q->y() < -0.3 || q->x() > L + 0.3 || q->y() > W + 0.3;
}

// Where to go to see the candidate well: in front of it (a free spot when the room is mapped), or
// closer along the line of sight when only its rings are known. nullopt: approach from here.
std::optional<Eigen::Vector2d> Tour::staging_goal(const Candidate& c) const {
  if (!visit().grid) {
    // The room is not mapped yet: the only space known to be free is the line of sight (the robot
    // sees the landmark through it), so only move along it, to direct range.
    if (c.range <= o_.direct_range) return std::nullopt;
    const Eigen::Vector2d dir = (c.odom_xy - xy(belief_)).normalized();
    return c.odom_xy - 0.8 * o_.direct_range * dir;
  }
  if (c.has_pose) {
    const Eigen::Vector2d n(std::cos(*c.facing), std::sin(*c.facing));
    for (double d : {o_.staging_distance, 1.4, 2.2, 1.1}) {
      const Eigen::Vector2d g = c.odom_xy + d * n;
      if (!visit().grid || path_to(g)) return g;
    }
    return std::nullopt;
  }
  if (c.range <= 2.5) return std::nullopt;
  const Eigen::Vector2d dir = (c.odom_xy - xy(belief_)).normalized();
  return c.odom_xy - std::min(2.5, c.range - 0.5) * dir;
}

void Tour::approach(Candidate c) {
  const double reading = sim_.reading_distance + s_.setup.robot_T_cam.translation().x();
  for (int attempt = 1; attempt <= o_.max_attempts; ++attempt) {
    // Get into the servo law's domain: in range, not too oblique, the landmark in view, and (once the
    // room is mapped) a straight way to the reading pose; else a staging pose first.
    std::optional<Candidate> now;
    bool staged = false;
    for (int hop = 0; hop < 4; ++hop) {
      now = reacquire(c);
      if (!now) break;
      c = *now;
      if (staged) break;
      bool direct = c.has_pose && c.range <= o_.direct_range && c.view_angle <= o_.direct_view_angle && attempt == 1;
      if (direct && visit().grid) {
        const auto straight = path_to(c.odom_xy + reading * Eigen::Vector2d(std::cos(*c.facing), std::sin(*c.facing)));
        direct = !straight || straight->size() <= 2;  // blocked or unreachable reading pose: staging cannot help
      }
      if (direct) break;
      const auto goal = staging_goal(c);
      if (!goal) break;
      say("staging " + fmt((*goal - xy(belief_)).norm()) + " m to see the landmark at " + fmt(c.range, 1) + " m" +
          (c.has_pose ? " from " + fmt(rad2deg(c.view_angle), 0) + " deg" : std::string(" (rings only)")));
      go_to(*goal, std::nullopt);
      staged = c.has_pose;
    }
    if (!now) {
      say("lost the landmark before approaching it");
      break;
    }
    std::vector<std::size_t> index;
    const sim::Scene scene = scene_of(room_now(), &index);
    sim::Options so = options_in(room_now());
    so.target_hint_px = c.pixel;
    so.seed = o_.seed * 1000 + (++runs_);
    const std::clock_t cpu0 = std::clock();
    Approach a;
    a.landmark = index.at(c.truth);
    a.room_visit = visit_;
    a.attempt = attempt;
    a.result = sim::approach(scene, c.truth, truth_, so);
    a.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
    for (const sim::Step& st : a.result.steps) record(st.world_T_robot);
    truth_ = a.result.world_T_end;
    belief_ = compose(belief_, a.result.start_T_end_odometry);
    t_ += a.result.sim_time_s;
    a.odom_T_robot = belief_;
    a.read_time_s = t_;
    a.payload_text = a.result.decoded_payload;
    if (a.result.status == sim::Status::Reached && a.result.last_cam_T_landmark) {
      auto parsed = payload::parse(a.payload_text);
      if (parsed) {
        a.payload = *parsed.value;
        a.read = true;
      } else {
        a.parse_error = parsed.error.to_string();
      }
      a.robot_T_landmark = s_.setup.robot_T_cam * *a.result.last_cam_T_landmark;
      map::PoseWithCovariance rTc{s_.setup.robot_T_cam, map::Matrix6d::Zero()};
      a.covariance = map::compose(rTc, {*a.result.last_cam_T_landmark, a.result.last_covariance}).covariance;
    }
    // The read frame (annotated, decoded) for the report.
    if (o_.keep_frames > 0) {
      std::vector<std::size_t> idx;
      const imaging::Rendered img = view(idx);
      detect::Options ro = dop_;
      ro.decode = true;
      keep_frame(img, detect::detect(img.image, s_.setup.camera, ro),
                 "reading pose of the " + s_.label(a.landmark) + " (" + sim::to_string(a.result.status) + ")");
    }
    std::ostringstream line;
    line << "approach " << out_.approaches.size() + 1 << " (" << s_.label(a.landmark) << ", attempt " << attempt
         << "): " << sim::to_string(a.result.status) << " in " << fmt(a.result.sim_time_s, 1) << " s, final error "
         << fmt(1000 * a.result.final_position_error_m, 1) << " mm";
    if (a.read) line << ", read \"" << a.payload_text << "\"";
    else if (!a.parse_error.empty()) line << ", payload refused: " << a.parse_error;
    say(line.str());
    const bool read = a.read;
    const Eigen::Vector2d where = (belief_.to_isometry() * a.robot_T_landmark).translation().head<2>();
    out_.approaches.push_back(std::move(a));
    Approach& stored = out_.approaches.back();
    if (read) {
      handled_.push_back({where, true});
      if (const auto* nav = std::get_if<payload::NavigationLandmark>(&*stored.payload)) {
        localise(stored, *nav);
      } else if (const auto* obj = std::get_if<payload::ObjectLandmark>(&*stored.payload)) {
        if (visit().name.empty()) visit().name = obj->room;
      }
      return;
    }
    // Recovery: one more attempt from a staging pose in front of it.
    if (!c.has_pose) break;
  }
  give_up(c.odom_xy);
}

void Tour::localise(Approach& a, const payload::NavigationLandmark& nav) {
  RoomVisit& v = visit();
  const auto placement = map::find_placement(nav);
  if (!placement) {
    say("navigation landmark without a placement item: cannot localise");
    return;
  }
  v.navigation = nav;
  v.grid = map::build_grid(nav);
  const map::RobotPose rp = map::robot_pose_from_landmark(*placement, a.robot_T_landmark);
  if (!rp.consistent) say("localisation check: " + rp.message);
  const Pose2 room_T_robot{rp.floor.x, rp.floor.y, rp.floor.yaw};
  const Pose2 world_T_room_true = s_.rooms[v.room].world_T_room();
  Pose2 map_T_room;
  if (!map_T_odom_) {
    out_.world_T_map = world_T_room_true;  // {M} is this room's frame
    map_T_room = {};
    v.map_T_room_unsnapped = map_T_room;
  } else {
    const Pose2 predicted = compose(*map_T_odom_, belief_);  // the robot in {M} by odometry since the last fix
    const Pose2 truth_map = compose(inverse(out_.world_T_map), truth_);
    v.drift_m = (xy(predicted) - xy(truth_map)).norm();
    v.drift_deg = std::abs(rad2deg(wrap_angle(predicted.yaw - truth_map.yaw)));
    map_T_room = compose(predicted, inverse(room_T_robot));
    v.map_T_room_unsnapped = map_T_room;
    if (o_.manhattan) {
      const double square = std::round(map_T_room.yaw / (kPi / 2)) * (kPi / 2);
      if (std::abs(wrap_angle(map_T_room.yaw - square)) < o_.manhattan_tolerance) {
        // Turn the room about the robot (where odometry puts it) to the square yaw.
        const Pose2 robot{predicted.x, predicted.y, wrap_angle(square + room_T_robot.yaw)};
        say("room squared to the map (Manhattan prior): turned " + fmt(rad2deg(wrap_angle(square - map_T_room.yaw)), 2) + " deg");
        map_T_room = compose(robot, inverse(room_T_robot));
      }
    }
    if (o_.snap_doors && entry_door_map_) {
      // The door just passed is in both rooms' payloads: move the new room so that they coincide.
      // The match: the new room's door nearest the one passed, within 1.5 m (the drift of a room's
      // crossing is a few tenths of a metre), and clearly nearer than any other door of the room.
      std::vector<std::pair<double, Eigen::Vector2d>> near;
      for (const payload::NavItem& it : nav.items) {
        if (it.kind != 'd') continue;
        const Eigen::Vector2d door_room(it.values[0] / 100.0, it.values[1] / 100.0);
        const Eigen::Vector2d d = *entry_door_map_ - apply(map_T_room, door_room);
        near.push_back({d.norm(), d});
      }
      std::sort(near.begin(), near.end(), [](const auto& p, const auto& q) { return p.first < q.first; });
      std::optional<Eigen::Vector2d> shift;
      double best = 0, second = 1e300;
      if (!near.empty() && near[0].first < 1.5) {
        best = near[0].first;
        shift = near[0].second;
        if (near.size() > 1) second = near[1].first;
      }
      if (shift && second < 2.0 * best) {
        say("two doors of the new room are as near the one passed: not placed by the door");
        shift.reset();
      }
      if (shift) {
        map_T_room.x += shift->x();
        map_T_room.y += shift->y();
        say("room placed by the door it shares with the previous room: shifted " + fmt(100 * shift->norm(), 1) + " cm");
      }
    }
  }
  v.map_T_room = map_T_room;
  map_T_odom_ = compose(compose(map_T_room, room_T_robot), inverse(belief_));
  fix_visit_ = static_cast<int>(visit_);
  v.map_T_odom = *map_T_odom_;
  v.fixes.push_back({t_, *map_T_odom_});
  v.localised = true;
  // Scores against the truth.
  const Pose2 est = compose(map_T_room, room_T_robot), truth_map = compose(inverse(out_.world_T_map), truth_);
  v.localisation_error_m = (xy(est) - xy(truth_map)).norm();
  v.localisation_error_deg = std::abs(rad2deg(wrap_angle(est.yaw - truth_map.yaw)));
  const Pose2 room_true = compose(inverse(out_.world_T_map), world_T_room_true);
  v.room_error_m = (xy(map_T_room) - xy(room_true)).norm();
  v.room_error_deg = std::abs(rad2deg(wrap_angle(map_T_room.yaw - room_true.yaw)));
  v.room_error_unsnapped_m = (xy(*v.map_T_room_unsnapped) - xy(room_true)).norm();
  v.room_error_unsnapped_deg = std::abs(rad2deg(wrap_angle(v.map_T_room_unsnapped->yaw - room_true.yaw)));
  say("localised in the room map: robot at " + fmt(room_T_robot.x) + ", " + fmt(room_T_robot.y) + " m, " +
      fmt(rad2deg(room_T_robot.yaw), 1) + " deg (error against the truth " + fmt(1000 * v.localisation_error_m, 1) +
      " mm, " + fmt(v.localisation_error_deg, 2) + " deg)");
}

bool Tour::pass_door() {
  RoomVisit& v = visit();
  if (!v.localised || !v.navigation) {
    say("this room's navigation landmark was not read: no map to find a door with; the tour ends here");
    return false;
  }
  const payload::NavigationLandmark& nav = *v.navigation;
  const double L = nav.room_length_cm / 100.0, W = nav.room_width_cm / 100.0;
  for (const payload::NavItem& it : nav.items) {
    if (it.kind != 'd') continue;
    const Eigen::Vector2d c(it.values[0] / 100.0, it.values[1] / 100.0);
    const Eigen::Vector2d c_map = apply(*v.map_T_room, c);
    bool used = false;
    for (const Eigen::Vector2d& u : used_doors_map_) used = used || (u - c_map).norm() < 0.6;
    if (entry_door_map_) used = used || (*entry_door_map_ - c_map).norm() < 0.6;
    if (used) continue;
    // The outward normal: a north-south door sits in the west or east wall, an east-west one in the south or north.
    Eigen::Vector2d n = it.values[3] == payload::kDoorNorthSouth ? Eigen::Vector2d(c.x() < L / 2 ? -1 : 1, 0)
                                                                 : Eigen::Vector2d(0, c.y() < W / 2 ? -1 : 1);
    const Pose2 odom_T_room = compose(inverse(*map_T_odom_), *v.map_T_room);
    const Eigen::Vector2d inside = apply(odom_T_room, c - o_.door_inside * n);
    const Eigen::Vector2d beyond = apply(odom_T_room, c + o_.door_beyond * n);
    say("to door d" + std::to_string(it.number) + " at " + fmt(c.x()) + ", " + fmt(c.y()) + " m of the room map");
    go_to(inside, std::nullopt);
    move(beyond, std::nullopt);
    used_doors_map_.push_back(c_map);
    entry_door_map_ = c_map;
    RoomVisit next;
    next.room = room_now();
    out_.visits.push_back(next);
    visit_ = out_.visits.size() - 1;
    frames_kept_in_visit_ = 0;
    say("through the door into the next room (visit " + std::to_string(visit_ + 1) + ")");
    return true;
  }
  say("no door left that the tour has not passed: the tour ends");
  return false;
}

void Tour::place_objects() {
  // Object readings: in {M} through the odometry fix of their room (or the latest one before them).
  std::optional<Pose2> latest;
  for (Approach& a : out_.approaches) {
    const RoomVisit& v = out_.visits[a.room_visit];
    if (v.localised) latest = v.map_T_odom;
    if (!a.read) continue;
    // The odometry frame in {M} at the reading: between the visit's fixes before and after it,
    // interpolated in time (the drift grows between fixes); the nearest fix when on one side only;
    // the latest earlier fix when the visit has none.
    std::optional<Pose2> at_read = latest;
    if (!v.fixes.empty()) {
      const auto after = std::find_if(v.fixes.begin(), v.fixes.end(), [&](const auto& f) { return f.first >= a.read_time_s; });
      if (after == v.fixes.begin()) at_read = after->second;
      else if (after == v.fixes.end()) at_read = v.fixes.back().second;
      else {
        const auto& f0 = *(after - 1);
        const auto& f1 = *after;
        const double w = (a.read_time_s - f0.first) / std::max(1e-9, f1.first - f0.first);
        at_read = Pose2{f0.second.x + w * (f1.second.x - f0.second.x), f0.second.y + w * (f1.second.y - f0.second.y),
                        wrap_angle(f0.second.yaw + w * wrap_angle(f1.second.yaw - f0.second.yaw))};
      }
    }
    const Pose2* map_T_odom = at_read ? &*at_read : nullptr;
    if (map_T_odom) {
      a.map_T_landmark = map_T_odom->to_isometry() * a.odom_T_robot.to_isometry() * a.robot_T_landmark;
      const Eigen::Isometry3d truth = inverse(out_.world_T_map).to_isometry() *
                                      s_.landmarks[a.landmark].world_T_floor.to_isometry() *
                                      servo::floor_T_landmark(s_.setup.landmark_height);
      a.position_error_m = (a.map_T_landmark->translation() - truth.translation()).head<2>().norm();
      const Eigen::Vector3d ne = a.map_T_landmark->linear().col(2), nt = truth.linear().col(2);
      a.heading_error_deg = std::abs(rad2deg(wrap_angle(std::atan2(ne.y(), ne.x()) - std::atan2(nt.y(), nt.x()))));
    }
    if (const auto* obj = std::get_if<payload::ObjectLandmark>(&*a.payload)) {
      map::ObjectReading r;
      r.object = *obj;
      r.map_T_landmark = a.map_T_landmark;
      if (a.map_T_landmark) {
        const Eigen::Isometry3d map_T_robot = map_T_odom->to_isometry() * a.odom_T_robot.to_isometry();
        r.covariance = map::compose({map_T_robot, map::Matrix6d::Zero()}, {a.robot_T_landmark, a.covariance}).covariance;
      }
      r.stamp = a.result.sim_time_s + static_cast<double>(&a - out_.approaches.data());
      r.source = "approach " + std::to_string(&a - out_.approaches.data() + 1);
      const map::MergeResult m = out_.semantic.merge(r, *r.stamp);
      for (const map::Conflict& cf : m.conflicts) say("semantic map conflict: " + cf.message);
    }
  }
}

void Tour::run() {
  RoomVisit first;
  first.room = room_now();
  out_.visits.push_back(first);
  say("start in the " + s_.rooms[first.room].name + " (ground truth; the robot knows nothing yet)");
  for (;;) {
    bool centre_done = false;
    for (int n = 0; n < o_.max_searches_per_room; ++n) {
      std::vector<Candidate> found = search();
      if (found.empty()) {
        // Nothing new from here: look again from the middle of the room once it is mapped.
        if (!centre_done && visit().localised) {
          centre_done = true;
          const Pose2 odom_T_room = compose(inverse(*map_T_odom_), *visit().map_T_room);
          const payload::NavigationLandmark& nav = *visit().navigation;
          // The reachable spot nearest the middle (the middle itself may hold furniture).
          const Eigen::Vector2d mid(nav.room_length_cm / 200.0, nav.room_width_cm / 200.0);
          std::optional<Eigen::Vector2d> spot;
          for (double r = 0; r <= 1.5 && !spot; r += 0.25)
            for (int k = 0; k < (r == 0 ? 1 : 12) && !spot; ++k) {
              const Eigen::Vector2d p = mid + r * Eigen::Vector2d(std::cos(k * kPi / 6), std::sin(k * kPi / 6));
              if (path_to(apply(odom_T_room, p))) spot = p;
            }
          if (!spot) break;
          say("nothing new in view: to the middle of the room to look again");
          go_to(apply(odom_T_room, *spot), std::nullopt);
          continue;
        }
        break;
      }
      // Every landmark of this search, nearest first from where the robot is now.
      pending_ = found;
      while (!pending_.empty()) {
        // Until the room is mapped, the landmarks the servo law can take from here come first
        // (one of them may be the navigation landmark, which maps the room for the others).
        auto direct = [&](const Candidate& c) {
          return visit().grid || (c.has_pose && c.range <= o_.direct_range && c.view_angle <= o_.direct_view_angle);
        };
        std::sort(pending_.begin(), pending_.end(), [&](const Candidate& a, const Candidate& b) {
          if (direct(a) != direct(b)) return direct(a);
          return (a.odom_xy - xy(belief_)).norm() < (b.odom_xy - xy(belief_)).norm();
        });
        const Candidate c = pending_.front();
        pending_.erase(pending_.begin());
        if (handled(c.odom_xy) || outside_room(c.odom_xy)) continue;
        approach(c);
      }
    }
    if (!pass_door()) break;
  }
  place_objects();
  // The home grid from the rooms' grids where they were placed.
  std::vector<std::pair<const map::OccupancyGrid*, Pose2>> placed;
  for (const RoomVisit& v : out_.visits)
    if (v.grid && v.map_T_room) placed.push_back({&v.grid->grid, *v.map_T_room});
  if (!placed.empty()) {
    out_.home_grid = merge_grids(placed, placed.front().first->resolution);
    out_.home_truth = truth_grid(s_, out_.world_T_map, out_.home_grid->resolution);
    // Agreement: cells known in either grid, sampled at the estimate's cell centres.
    std::size_t known = 0, agree = 0;
    const map::OccupancyGrid& g = *out_.home_grid;
    for (int iy = 0; iy < g.height; ++iy)
      for (int ix = 0; ix < g.width; ++ix) {
        const Eigen::Vector2d p = g.centre(ix, iy);
        const auto tc = out_.home_truth.cell_of(p.x(), p.y());
        const map::Occupancy e = g.occupancy_at(ix, iy);
        const map::Occupancy t = tc ? out_.home_truth.occupancy_at((*tc)[0], (*tc)[1]) : map::Occupancy::Unknown;
        if (e == map::Occupancy::Unknown && t == map::Occupancy::Unknown) continue;
        ++known;
        if (e == t) ++agree;
      }
    out_.grid_agreement = known ? static_cast<double>(agree) / known : 0.0;
  }
  for (std::size_t i = 0; i < s_.landmarks.size(); ++i) {
    bool read = false, tried = false;
    for (const Approach& a : out_.approaches) {
      if (a.landmark != i) continue;
      tried = true;
      read = read || a.read;
    }
    if (!read) out_.missed.push_back(s_.label(i) + (tried ? ": approached but not read" : ": never found"));
  }
  out_.sim_time_s = t_;
  say("tour done: " + std::to_string(out_.landmarks_read()) + " of " + std::to_string(s_.landmarks.size()) +
      " landmarks read, " + std::to_string(out_.visits.size()) + " room visits");
}

}  // namespace

TourResult run(const Scenario& scenario, const TourOptions& options) {
  if (std::string why = options.sim.validate(); !why.empty()) throw Error("tour: sim options: " + why);
  if (!(options.search_step > 0.05 && options.search_step <= kPi)) throw Error("tour: search_step must be in (0.05, pi] rad");
  if (!(options.robot_radius > 0.05 && options.robot_radius < 1.0)) throw Error("tour: robot_radius must be in (0.05, 1) m");
  const auto wall0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  TourResult out;
  out.scenario = &scenario;
  Tour tour(scenario, options, out);
  tour.run();
  out.cpu_s = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return out;
}

}  // namespace qrl::tour

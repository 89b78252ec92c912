// `eval detect`: the plan of cells, the scenes, and the evaluation of one image by every method.
#define ZX_USE_UTF8 1
#include <ZXing/ReadBarcode.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <ctime>
#include <cstring>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <csignal>
#include <unistd.h>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <span>

#include "eval_detect.hpp"
#include "eval_detect_apriltag.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::evaldetect {
namespace {

// Times are the CPU time of the calling thread (every method runs single-threaded in it): unlike
// wall time, it does not grow when the machine is shared.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}
struct Clock {
  using time_point = double;
  static double now() { return thread_cpu_ms(); }
};
double ms_since(double t0) { return thread_cpu_ms() - t0; }

std::uint64_t mix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Deterministic stream of uniform numbers (splitmix64).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() { return mix(state_++); }
  double uniform(double lo = 0.0, double hi = 1.0) { return lo + (hi - lo) * ((next() >> 11) * 0x1.0p-53); }
  int integer(int lo, int hi) { return lo + static_cast<int>(next() % static_cast<std::uint64_t>(hi - lo + 1)); }
  template <class T, std::size_t N>
  const T& pick(const T (&items)[N]) {
    return items[next() % N];
  }

 private:
  std::uint64_t state_;
};

// The seed of an image depends on the cell's parameters, not on its index, so that the same cell
// in the quick and the full plan (or with another subset) gets the same images.
std::uint64_t image_seed(std::uint64_t seed, const Series& s, double distance_m, int image) {
  std::uint64_t h = mix(seed);
  for (double v : {s.yaw_deg, s.blur_px, s.noise_sigma, s.clutter ? 1.0 : 0.0, distance_m}) {
    h = mix(h ^ static_cast<std::uint64_t>(std::llround(v * 1000.0)));
  }
  return mix(h ^ static_cast<std::uint64_t>(image));
}

// ------------------------------------------------------------------ payloads
struct RandomPayload {
  std::string text;
  std::string kind;
};

// Object payloads (93 bytes, QR version 6) or navigation payloads of 1-4 items (36-99 bytes,
// versions 3-6): every payload fits the paper's version-6 symbol or a coarser one.
RandomPayload random_payload(Rng& rng) {
  static const char* const kNames[] = {"fridge", "sofa", "bed", "table", "wardrobe", "desk", "armchair",
                                       "cabinet", "tv_stand", "bookcase", "washer", "oven", "dishwasher"};
  static const char* const kSmall[] = {"cup", "bottle", "milk", "book", "remote", "pillow", "lamp",
                                       "plate", "towel", "keys", "", ""};
  static const char* const kRooms[] = {"kitchen", "bedroom", "livingrm", "study", "bathroom", "hall", "diningrm"};
  static const char* const kAttrs[] = {"cold", "white", "tall", "wooden", "soft", "black", "metal", "heavy", ""};
  static const char kObjectKinds[] = {'b', 't', 's', 'c', 'f', 'k', 'r', 'a'};
  for (int attempt = 0; attempt < 50; ++attempt) {
    payload::Result<payload::Encoded> enc;
    std::string kind;
    if (rng.uniform() < 0.5) {
      payload::ObjectLandmark o;
      o.id = rng.integer(0, 999);
      o.name = rng.pick(kNames);
      o.length_cm = rng.integer(10, 300), o.width_cm = rng.integer(10, 300), o.height_cm = rng.integer(10, 250);
      for (auto& r : o.related) r = rng.pick(kSmall);
      o.room = rng.pick(kRooms);
      for (auto& a : o.attributes) a = rng.pick(kAttrs);
      enc = payload::encode(o);
      kind = "object";
    } else {
      payload::NavigationLandmark n;
      n.room_length_cm = rng.integer(300, 1200);
      n.room_width_cm = rng.integer(300, 1000);
      const int items = rng.integer(1, 4);
      auto x = [&] { return rng.integer(1, n.room_length_cm - 1); };
      auto y = [&] { return rng.integer(1, n.room_width_cm - 1); };
      for (int i = 0; i < items; ++i) {
        payload::NavItem it;
        it.number = i;
        switch (rng.integer(0, 2)) {
          case 0:
            it.kind = 'w';
            it.values = {x(), y(), x(), y()};
            break;
          case 1:
            it.kind = 'd';
            it.values = {x(), y(), rng.integer(70, 120), rng.integer(0, 1)};
            break;
          default:
            it.kind = rng.pick(kObjectKinds);
            it.values = {x(), y(), rng.integer(10, 100), rng.integer(10, 100)};
            break;
        }
        n.items.push_back(it);
      }
      enc = payload::encode(n);
      kind = "navigation";
    }
    if (enc) return {enc.value->text, kind};
  }
  throw Error("eval detect: could not draw a valid random payload");
}

// ------------------------------------------------------------------ poses
// view_pose's angles are about the optical axis; here they are about the line of sight, so that yaw
// is the viewing angle wherever the landmark lies in the image.
Eigen::Isometry3d scene_pose(const camera::Camera& cam, double distance, double yaw, double pitch, double roll,
                             const Eigen::Vector2d& offset_px) {
  const Eigen::Isometry3d axis_T_o = imaging::view_pose(distance, yaw, pitch, roll);
  const Eigen::Vector3d ray = cam.unproject(Eigen::Vector2d(cam.cx(), cam.cy()) + offset_px);
  Eigen::Isometry3d cam_T_axis = Eigen::Isometry3d::Identity();
  cam_T_axis.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), ray).toRotationMatrix();
  return cam_T_axis * axis_T_o;
}

// The ring's outer edge projected: its pixel box; false when part of it is behind the camera.
bool ring_box(const camera::Camera& cam, const Eigen::Isometry3d& cam_T_o, double radius, Eigen::Vector4d& box) {
  box = Eigen::Vector4d(1e300, 1e300, -1e300, -1e300);  // umin, vmin, umax, vmax
  for (int i = 0; i < 72; ++i) {
    const double a = 2 * kPi * i / 72;
    const Eigen::Vector3d p = cam_T_o * Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 0);
    if (p.z() <= 1e-6) return false;
    const Eigen::Vector2d px = cam.project(p);
    box = Eigen::Vector4d(std::min(box[0], px.x()), std::min(box[1], px.y()), std::max(box[2], px.x()),
                          std::max(box[3], px.y()));
  }
  return true;
}

bool ring_inside(const camera::Camera& cam, const Eigen::Isometry3d& cam_T_o, double radius) {
  Eigen::Vector4d b;
  return ring_box(cam, cam_T_o, radius, b) && cam.is_inside(b.head<2>(), 1.0) && cam.is_inside(b.tail<2>(), 1.0);
}

struct ScenePose {
  Eigen::Isometry3d cam_T_o;
  double pitch_deg, roll_deg;
  Eigen::Vector2d offset;
  bool ring_in_view;
};

// Random pitch +-5 deg, roll 0-360 deg, and a position in the image that keeps the ring inside; a
// landmark too large for the image is centred (and cropped).
ScenePose random_pose(Rng& rng, const camera::Camera& cam, double distance, double yaw_deg, double ring_radius) {
  ScenePose s;
  s.pitch_deg = rng.uniform(-5.0, 5.0);
  s.roll_deg = rng.uniform(0.0, 360.0);
  const double yaw = deg2rad(yaw_deg), pitch = deg2rad(s.pitch_deg), roll = deg2rad(s.roll_deg);
  const double ru = rng.uniform(), rv = rng.uniform();
  const Eigen::Isometry3d centred = scene_pose(cam, distance, yaw, pitch, roll, Eigen::Vector2d::Zero());
  Eigen::Vector4d b;
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();
  if (ring_box(cam, centred, ring_radius, b)) {
    // Room for the centre: the box's extents about the centre's image must stay 1 px inside.
    const Eigen::Vector2d c = cam.project(centred.translation());
    const double lo_u = -0.5 + 1.0 + (c.x() - b[0]), hi_u = cam.width - 1.5 - (b[2] - c.x());
    const double lo_v = -0.5 + 1.0 + (c.y() - b[1]), hi_v = cam.height - 1.5 - (b[3] - c.y());
    const Eigen::Vector2d pp(cam.cx(), cam.cy());
    if (lo_u <= hi_u) offset.x() = lo_u + ru * (hi_u - lo_u) - pp.x();
    if (lo_v <= hi_v) offset.y() = lo_v + rv * (hi_v - lo_v) - pp.y();
  }
  // Off-axis views are a little larger: pull the landmark towards the centre until the ring fits.
  for (int k = 0; k < 8 && !ring_inside(cam, scene_pose(cam, distance, yaw, pitch, roll, offset), ring_radius); ++k) {
    offset *= 0.7;
  }
  s.offset = offset;
  s.cam_T_o = scene_pose(cam, distance, yaw, pitch, roll, offset);
  s.ring_in_view = ring_inside(cam, s.cam_T_o, ring_radius);
  return s;
}

// ------------------------------------------------------------------ scoring
PoseOutcome pose_outcome(const Eigen::Isometry3d& est, const Eigen::Isometry3d& truth) {
  PoseOutcome p;
  p.has_pose = true;
  p.t_err_pct = 100.0 * pose::translation_error(est, truth) / truth.translation().norm();
  p.r_err_deg = rad2deg(pose::rotation_error(est, truth));
  const Eigen::Isometry3d mirror = pose::mirror_about_line_of_sight(truth);
  p.decidable = pose::rotation_error(mirror, truth) >= deg2rad(2.0);
  p.wrong_branch = p.decidable && pose::rotation_error(est, mirror) < pose::rotation_error(est, truth);
  return p;
}

template <class Corners>
double mean_side(const Corners& c) {
  double s = 0;
  for (int i = 0; i < 4; ++i) s += (c[i] - c[(i + 1) % 4]).norm();
  return s / 4;
}

// Frame and tag corners must all lie within max(1 px, 5% of the side) of the truth, in order.
double corner_tolerance(double side_px) { return std::max(1.0, 0.05 * side_px); }
// The ring centre within max(2 px, 10% of the ring's outer radius).
double ring_tolerance(double radius_px) { return std::max(2.0, 0.10 * radius_px); }

int stage_rank(detect::Stage s) { return s == detect::Stage::Rings ? 1 : s == detect::Stage::Frame ? 2 : 3; }

// zxing-cpp alone, as a user would call it (finder-pattern detector, try harder). Debian's zxing-cpp
// 1.4 keeps its assertions, and that detector aborts on some images (zxing-cpp issue #308), so it
// runs in a worker process: this program started again (posix_spawn + exec, safe from a threaded
// process, unlike fork) as `qrlandmark __zxing_worker`, one per evaluation thread, fed images over
// a pipe. An abort counts as not read and the worker is started again. `ms` is the worker's CPU
// time for the call.
namespace {
bool write_all(int fd, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = write(fd, p, n);
    if (w <= 0) return false;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}
bool read_all(int fd, void* data, std::size_t n) {
  char* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t r = read(fd, p, n);
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

class ZxingWorker {
 public:
  ~ZxingWorker() { stop(); }
  bool reads(const cv::Mat& gray, const std::string& text, double* ms) {
    *ms = std::numeric_limits<double>::quiet_NaN();
    if (pid_ <= 0 && !start()) throw Error("eval detect: cannot start the zxing-cpp worker process");
    const cv::Mat g = gray.isContinuous() ? gray : gray.clone();
    const std::int32_t head[3] = {g.cols, g.rows, static_cast<std::int32_t>(text.size())};
    char reply[1 + sizeof(double)];
    if (write_all(to_, head, sizeof head) && write_all(to_, g.data, g.total()) &&
        write_all(to_, text.data(), text.size()) && read_all(from_, reply, sizeof reply)) {
      std::memcpy(ms, reply + 1, sizeof(double));
      return reply[0] == '1';
    }
    stop();  // the worker died (zxing-cpp aborted): not read; a new one starts on the next call
    return false;
  }

 private:
  bool start() {
    // Close-on-exec: another evaluation thread's worker, spawned meanwhile, must not inherit these
    // ends (it would hold this worker's input open, and stop() would wait for an EOF that never
    // comes: an `eval detect --threads 2` hung so at exit). dup2 onto 0 and 1 clears the flag there.
    int in[2], out[2];
    if (pipe2(in, O_CLOEXEC) != 0) return false;
    if (pipe2(out, O_CLOEXEC) != 0) {
      close(in[0]);
      close(in[1]);
      return false;
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_addclose(&fa, in[1]);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    char arg0[] = "qrlandmark", arg1[] = "__zxing_worker";
    char* argv[] = {arg0, arg1, nullptr};
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(in[0]);
    close(out[1]);
    if (rc != 0) {
      close(in[1]);
      close(out[0]);
      return false;
    }
    pid_ = pid;
    to_ = in[1];
    from_ = out[0];
    return true;
  }
  void stop() {
    if (pid_ <= 0) return;
    close(to_);
    close(from_);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  pid_t pid_ = -1;
  int to_ = -1, from_ = -1;
};
}  // namespace

bool zxing_reads(const cv::Mat& gray, const std::string& text, double* ms) {
  static const bool sigpipe_ignored = [] {
    std::signal(SIGPIPE, SIG_IGN);  // a write to a worker that died must fail, not kill us
    return true;
  }();
  (void)sigpipe_ignored;
  thread_local ZxingWorker worker;
  return worker.reads(gray, text, ms);
}

void save_png(const std::filesystem::path& path, const cv::Mat& image) {
  std::vector<std::uint8_t> bytes;
  if (!cv::imencode(".png", image, bytes)) throw Error(path.string() + ": PNG encoding failed");
  write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

imaging::RenderOptions render_options(double blur, double noise, bool clutter, std::uint64_t seed,
                                      int optics_supersampling = 1) {
  imaging::RenderOptions o;  // ink 30, paper 220, background 128, supersampled (FIELD.md)
  o.defocus_sigma_px = blur;
  o.optics_supersampling = optics_supersampling;
  o.noise_sigma = noise;
  o.seed = seed;
  if (clutter) {
    o.background = imaging::Background::Clutter;
    o.clutter_seed = seed;
  }
  return o;
}

}  // namespace

// ------------------------------------------------------------------ plan
Plan make_plan(bool quick, int images_per_cell, int false_positive_images, std::uint64_t seed) {
  Plan p;
  p.images_per_cell = images_per_cell;
  p.false_positive_images = false_positive_images;
  p.seed = seed;
  auto series = [&](double yaw, double blur, double noise, bool clutter) {
    for (std::size_t i = 0; i < p.series.size(); ++i) {
      const Series& s = p.series[i];
      if (s.yaw_deg == yaw && s.blur_px == blur && s.noise_sigma == noise && s.clutter == clutter) {
        return static_cast<int>(i);
      }
    }
    auto num = [](double v) {
      std::string t = std::to_string(v);
      t.erase(t.find_last_not_of('0') + 1);
      if (t.back() == '.') t.pop_back();
      return t;
    };
    p.series.push_back({"yaw" + num(yaw) + "_blur" + num(blur) + "_noise" + num(noise) + (clutter ? "_clutter" : "_flat"),
                        yaw, blur, noise, clutter});
    return static_cast<int>(p.series.size() - 1);
  };
  const std::vector<double> yaws = quick ? std::vector<double>{0, 45} : std::vector<double>{0, 15, 30, 45, 60, 70};
  Group sharp{"yaw (sharp, no noise, flat)", "yaw_sharp", {}};
  for (double y : yaws) sharp.series.push_back(series(y, 0, 0, false));
  Group real{"yaw (blur 1 px, noise 4, clutter)", "yaw_realistic", {}};
  for (double y : quick ? std::vector<double>{30} : yaws) real.series.push_back(series(y, 1, 4, true));
  Group blur{"blur (no noise, flat)", "blur", {}};
  Group noise{"noise (sharp, flat)", "noise", {}};
  for (double y : quick ? std::vector<double>{0} : std::vector<double>{0, 30}) {
    for (double b : quick ? std::vector<double>{0, 2} : std::vector<double>{0, 1, 2}) blur.series.push_back(series(y, b, 0, false));
    for (double n : quick ? std::vector<double>{0, 8} : std::vector<double>{0, 4, 8}) noise.series.push_back(series(y, 0, n, false));
  }
  p.groups = {sharp, real, blur, noise};
  // ~12% steps beyond 1 m: with the interpolated crossing, each 90% range to ~5%.
  p.distances = quick ? std::vector<double>{0.7, 1.4, 4, 12}
                      : std::vector<double>{0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4,
                                            1.6, 1.8, 2.0, 2.25, 2.5, 2.8, 3.2, 3.6, 4.0, 4.5, 5.0, 5.6,
                                            6.3, 7.0, 8.0, 9.0, 10, 11, 12.5, 14, 16, 18, 20};
  for (std::size_t s = 0; s < p.series.size(); ++s) {
    for (double d : p.distances) p.cells.push_back({static_cast<int>(s), d});
  }
  return p;
}

// ------------------------------------------------------------------ evaluator
struct Evaluator::Impl {
  camera::Camera cam = camera::paper_camera();
  detect::Options options;
#ifdef QRL_HAVE_APRILTAG
  AprilTagDetector d2{2.0f, 1};
  AprilTagDetector d1{1.0f, 1};

  TagOutcome score_tag(const AprilTagDetector& det, const cv::Mat& img, int id, const std::array<Eigen::Vector2d, 4>& truth,
                       const Eigen::Isometry3d& cam_T_o, double side_m) const {
    TagOutcome out;
    const auto t0 = Clock::now();
    const std::vector<TagDetection> found = det.detect(img, &cam, side_m);
    out.ms = ms_since(t0);
    for (const TagDetection& d : found) {
      if (d.id != id) {
        ++out.false_detections;
        continue;
      }
      if (out.found) {  // a second detection of the same id is false too
        ++out.false_detections;
        continue;
      }
      out.found = true;
      double ss = 0, mx = 0;
      for (int i = 0; i < 4; ++i) {
        const double e = (d.corners_px[i] - truth[i]).norm();
        ss += e * e;
        mx = std::max(mx, e);
      }
      out.corner_rms_px = std::sqrt(ss / 4);
      out.corner_max_px = mx;
      out.ok = mx <= corner_tolerance(mean_side(truth));
      if (d.cam_T_landmark) out.pose = pose_outcome(*d.cam_T_landmark, cam_T_o);
    }
    return out;
  }
#endif
};

Evaluator::Evaluator() : impl_(std::make_unique<Impl>()) {}
Evaluator::~Evaluator() = default;

bool Evaluator::have_apriltag() {
#ifdef QRL_HAVE_APRILTAG
  return true;
#else
  return false;
#endif
}

ImageRecord Evaluator::evaluate(const Plan& plan, int cell_index, int image) {
  const Cell& cell = plan.cells[static_cast<std::size_t>(cell_index)];
  const Series& s = plan.series[static_cast<std::size_t>(cell.series)];
  const camera::Camera& cam = impl_->cam;
  const marker::Geometry& g = impl_->options.geometry;
  ImageRecord r;
  r.cell = cell_index;
  r.image = image;
  r.seed = image_seed(plan.seed, s, cell.distance_m, image);
  Rng rng(r.seed);

  // The scene: payload, pose, render options (shared by the landmark and the tag image).
  const RandomPayload payload = random_payload(rng);
  const marker::Pattern pattern(payload.text, g);
  r.payload_kind = payload.kind;
  r.payload_bytes = static_cast<int>(payload.text.size());
  r.qr_version = pattern.qr().version;
  const double ring_radius = g.s(g.ring_outer_radius);
  const ScenePose sp = random_pose(rng, cam, cell.distance_m, s.yaw_deg, ring_radius);
  r.pitch_deg = sp.pitch_deg, r.roll_deg = sp.roll_deg;
  r.offset_u_px = sp.offset.x(), r.offset_v_px = sp.offset.y();
  r.ring_in_view = sp.ring_in_view;
  const imaging::RenderOptions ropt = render_options(s.blur_px, s.noise_sigma, s.clutter, r.seed, plan.optics_supersampling);
  const imaging::SceneLandmark scene{&pattern, sp.cam_T_o};
  const imaging::Rendered rendered = imaging::render(cam, scene, ropt);
  const imaging::LandmarkTruth& truth = rendered.truth[0];
  r.frame_in_view = truth.in_view;
  r.ring_radius_px = cam.fx() * ring_radius / cell.distance_m;
  r.frame_side_px = mean_side(truth.corners_px);

  // Ours.
  auto t0 = Clock::now();
  const detect::Detections dets = detect::detect(rendered.image, cam, impl_->options);
  r.ms = ms_since(t0);
  const detect::Landmark* match = nullptr;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& lm : dets.landmarks) {
    const double e = (lm.ring_center_px - truth.ring_center_px).norm();
    if (e < best) best = e, match = &lm;
  }
  if (match && best > ring_tolerance(r.ring_radius_px)) match = nullptr;
  r.extra = static_cast<int>(dets.landmarks.size()) - (match ? 1 : 0);
  if (match) {
    r.ring_found = true;
    r.ring_center_err_px = best;
    r.stage = detect::to_string(match->stage);
    if (match->stage != detect::Stage::Rings) {
      r.has_corners = true;
      double ss = 0, mx = 0;
      for (int i = 0; i < 4; ++i) {
        const double e = (match->corners_px[i] - truth.corners_px[i]).norm();
        ss += e * e;
        mx = std::max(mx, e);
      }
      r.corner_rms_px = std::sqrt(ss / 4);
      r.corner_max_px = mx;
      r.frame_ok = mx <= corner_tolerance(r.frame_side_px);
    }
    r.decoded = match->payload_text == payload.text;
    if (match->pose && match->pose->ok()) {
      r.pose = pose_outcome(match->pose->best.cam_T_landmark, truth.cam_T_landmark);
      r.flagged = match->ambiguous;
    }
  }

  // zxing-cpp alone on the same image.
  r.zxing_ok = zxing_reads(rendered.image, payload.text, &r.zxing_ms);

#ifdef QRL_HAVE_APRILTAG
  // AprilTag: the tag at the same pose over the same background, then the renderer's blur and noise
  // with the same seed.
  r.tag_id = rng.integer(0, static_cast<int>(impl_->d1.family()->ncodes) - 1);
  const TagPattern tag(impl_->d1.family(), r.tag_id, g.side());
  const cv::Mat background = s.clutter ? imaging::make_clutter(cam.width, cam.height, ropt.clutter_seed, ropt.clutter_shapes)
                                       : cv::Mat(cam.height, cam.width, CV_8UC1, cv::Scalar(ropt.background_level));
  imaging::RenderOptions topt = ropt;
  topt.background = imaging::Background::Image;
  if (const int k = plan.optics_supersampling; k > 1 && s.blur_px > 0) {
    // The tag drawn on the renderer's finer grid too, over the background's pixels k x k each.
    cv::Mat fine_background;
    cv::resize(background, fine_background, cv::Size(cam.width * k, cam.height * k), 0, 0, cv::INTER_NEAREST);
    topt.background_image = render_tag(imaging::supersampled_camera(cam, k), tag, sp.cam_T_o, fine_background,
                                       ropt.ink_level, ropt.paper_level);
  } else {
    topt.background_image = render_tag(cam, tag, sp.cam_T_o, background, ropt.ink_level, ropt.paper_level);
  }
  const cv::Mat tag_image = imaging::render(cam, std::span<const imaging::SceneLandmark>{}, topt).image;
  std::array<Eigen::Vector2d, 4> tag_truth;
  const auto tag_corners = tag.corners_o();
  for (int i = 0; i < 4; ++i) tag_truth[i] = cam.project(sp.cam_T_o * tag_corners[i]);
  r.d2 = impl_->score_tag(impl_->d2, tag_image, r.tag_id, tag_truth, sp.cam_T_o, tag.side());
  r.d1 = impl_->score_tag(impl_->d1, tag_image, r.tag_id, tag_truth, sp.cam_T_o, tag.side());
  // Cross false positives: each method on the other's image.
  r.ours_on_tag = static_cast<int>(detect::detect(tag_image, cam, impl_->options).landmarks.size());
  r.apriltag_on_landmark = static_cast<int>(impl_->d2.detect(rendered.image).size());
#endif
  if (image < plan.save_images) {
    const std::string stem = "cell" + std::to_string(cell_index) + "_" + s.name + "_d" + std::to_string(cell.distance_m).substr(0, 5) +
                             "_img" + std::to_string(image);
    save_png(plan.save_dir / (stem + "_landmark.png"), rendered.image);
#ifdef QRL_HAVE_APRILTAG
    save_png(plan.save_dir / (stem + "_tag.png"), tag_image);
#endif
  }
  return r;
}

FalsePositiveRecord Evaluator::false_positive(const Plan& plan, int image) {
  FalsePositiveRecord f;
  f.image = image;
  f.clutter_seed = mix(mix(plan.seed ^ 0x636c7574746572ull) ^ static_cast<std::uint64_t>(image));
  f.blur_px = (image % 2) ? 1.0 : 0.0;
  f.noise_sigma = ((image / 2) % 2) ? 4.0 : 0.0;
  const imaging::RenderOptions o = render_options(f.blur_px, f.noise_sigma, true, f.clutter_seed, plan.optics_supersampling);
  const cv::Mat img = imaging::render(impl_->cam, std::span<const imaging::SceneLandmark>{}, o).image;
  auto t0 = Clock::now();
  const detect::Detections dets = detect::detect(img, impl_->cam, impl_->options);
  f.ms = ms_since(t0);
  f.ours = static_cast<int>(dets.landmarks.size());
  int top = 0;
  for (const auto& lm : dets.landmarks) top = std::max(top, stage_rank(lm.stage));
  f.ours_stage = top == 0 ? "" : top == 1 ? "rings" : top == 2 ? "frame" : "decoded";
#ifdef QRL_HAVE_APRILTAG
  t0 = Clock::now();
  f.apriltag_d2 = static_cast<int>(impl_->d2.detect(img).size());
  f.d2_ms = ms_since(t0);
  t0 = Clock::now();
  f.apriltag_d1 = static_cast<int>(impl_->d1.detect(img).size());
  f.d1_ms = ms_since(t0);
#endif
  return f;
}

// The worker's loop (`qrlandmark __zxing_worker`): images on stdin, one reply each on stdout.
int zxing_worker_main() {
  for (;;) {
    std::int32_t head[3];
    if (!read_all(0, head, sizeof head)) return 0;
    if (head[0] <= 0 || head[1] <= 0 || head[2] < 0 || head[0] > 20000 || head[1] > 20000) return 1;
    std::vector<std::uint8_t> pixels(static_cast<std::size_t>(head[0]) * static_cast<std::size_t>(head[1]));
    std::string text(static_cast<std::size_t>(head[2]), '\0');
    if (!read_all(0, pixels.data(), pixels.size()) || !read_all(0, text.data(), text.size())) return 1;
    timespec a{}, b{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    ZXing::DecodeHints hints;
    hints.setFormats(ZXing::BarcodeFormat::QRCode).setTryHarder(true);
    const ZXing::ImageView view(pixels.data(), head[0], head[1], ZXing::ImageFormat::Lum, head[0]);
    const ZXing::Result res = ZXing::ReadBarcode(view, hints);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    const auto& bytes = res.bytes();
    const bool ok = res.isValid() && std::string(bytes.begin(), bytes.end()) == text;
    const double ms = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
    char reply[1 + sizeof(double)];
    reply[0] = ok ? '1' : '0';
    std::memcpy(reply + 1, &ms, sizeof(double));
    if (!write_all(1, reply, sizeof reply)) return 1;
  }
}

}  // namespace qrl::evaldetect

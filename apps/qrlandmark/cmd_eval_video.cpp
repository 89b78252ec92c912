// `qrlandmark eval video`: the temporal filter on a rendered video. Renders a sequence (first half: a
// static camera; second half: a smooth motion in distance, yaw and image position) with fresh sensor
// noise per frame, writes it to a video file, reads it back through OpenCV videoio and runs the detector
// on every frame, with and without the detect stage's TemporalFilter. Reports the frame rate, the jitter
// (standard deviation of the pose residual against the truth, per segment) and the wrong-branch counts;
// writes frames.csv (one row per frame) and summary.csv. docs/video.md, docs/results.md.
//
// Exit codes: 0 done; 1 runtime failure (no video writer, a failed write); 2 usage error.
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <opencv2/videoio.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "video.hpp"

namespace {

namespace fs = std::filesystem;
using qrl::deg2rad;
using qrl::rad2deg;

struct Flags {
  std::string output = "out/eval_video";
  double seconds = 60;
  double fps = 30;
  double distance_m = 2.0;
  double yaw_deg = 12;
  double noise = 3;
  std::string codec = "auto";
  bool decode = true;
  double alpha = qrl::detect::TemporalOptions{}.alpha;
  double beta = qrl::detect::TemporalOptions{}.beta;
};

const char* kPayload =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

// The camera's view at time s: static for the first half, then a smooth motion.
Eigen::Isometry3d truth_at(double s, const Flags& f, const qrl::camera::Camera& cam) {
  const double half = f.seconds / 2;
  if (s < half) return qrl::imaging::view_pose(f.distance_m, deg2rad(f.yaw_deg), deg2rad(4), 0, {}, &cam);
  const double u = s - half;
  const double w = 2 * qrl::kPi / 20.0;  // a 20 s period
  const double dist = f.distance_m + 0.3 * std::sin(w * u);
  const double yaw = deg2rad(f.yaw_deg + 10 * std::sin(0.5 * w * u));
  const Eigen::Vector2d off(60 * std::sin(0.75 * w * u), 30 * (1 - std::cos(w * u)));
  return qrl::imaging::view_pose(dist, yaw, deg2rad(4), deg2rad(5 * std::sin(w * u)), off, &cam);
}

// est (-) truth in the pose stage's perturbation: (dt m, dtheta rad).
Eigen::Matrix<double, 6, 1> residual(const Eigen::Isometry3d& est, const Eigen::Isometry3d& truth) {
  Eigen::Matrix<double, 6, 1> r;
  r.head<3>() = est.translation() - truth.translation();
  const Eigen::AngleAxisd aa(est.linear() * truth.linear().transpose());
  r.tail<3>() = aa.angle() * aa.axis();
  return r;
}

struct Stats {  // running mean and variance of 6-vectors (Welford)
  int n = 0;
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero(),
                              m2 = Eigen::Matrix<double, 6, 1>::Zero();
  int wrong_branch = 0, with_alternative = 0, missed = 0;
  void add(const Eigen::Matrix<double, 6, 1>& x) {
    ++n;
    const Eigen::Matrix<double, 6, 1> d = x - mean;
    mean += d / n;
    m2 += d.cwiseProduct(x - mean);
  }
  double jitter_t_mm() const { return n > 1 ? 1e3 * std::sqrt(m2.head<3>().sum() / (n - 1)) : 0; }
  double jitter_r_deg() const { return n > 1 ? rad2deg(std::sqrt(m2.tail<3>().sum() / (n - 1))) : 0; }
};

void run(const Flags& f) {
  if (!(f.seconds >= 2)) throw qrl::UsageError("--seconds must be >= 2");
  if (!(f.fps > 0 && f.fps <= 120)) throw qrl::UsageError("--fps must be in (0, 120]");
  if (!(f.distance_m >= 0.5 && f.distance_m <= 5)) throw qrl::UsageError("--distance must be in [0.5, 5] m");
  if (!(f.noise >= 0)) throw qrl::UsageError("--noise must be >= 0");
  qrl::detect::TemporalOptions topt;
  topt.alpha = f.alpha;
  topt.beta = f.beta;
  if (std::string why = topt.validate(); !why.empty()) throw qrl::UsageError("--alpha/--beta: " + why);
  std::string codec = f.codec;
  if (codec == "auto")
    codec = qrl::cli::can_write_video("FFV1", ".avi") ? "FFV1" : "MJPG";
  else if (!qrl::cli::can_write_video(codec, ".avi"))
    throw qrl::Error("--codec " + codec + ": this OpenCV build cannot write it into an .avi file (try MJPG)");
  std::error_code ec;
  fs::create_directories(f.output, ec);
  if (ec) throw qrl::Error("cannot create '" + f.output + "': " + ec.message());

  const qrl::camera::Camera cam = qrl::camera::paper_camera();
  const qrl::marker::Pattern pattern(kPayload);
  const int frames = static_cast<int>(std::lround(f.seconds * f.fps));
  const fs::path video = fs::path(f.output) / "sequence.avi";
  std::vector<Eigen::Isometry3d> truth(frames);
  using Clock = std::chrono::steady_clock;

  // step 1: render and write the video
  {
    const auto t0 = Clock::now();
    qrl::cli::AtomicVideoWriter writer(video, f.fps, codec);
    for (int i = 0; i < frames; ++i) {
      truth[i] = truth_at(i / f.fps, f, cam);
      qrl::imaging::RenderOptions ro;
      ro.color = true;  // video codecs store colour
      ro.background = qrl::imaging::Background::Clutter;
      ro.defocus_sigma_px = 0.6;
      ro.noise_sigma = f.noise;
      ro.seed = static_cast<std::uint64_t>(i) + 1;
      writer.write(qrl::imaging::render(cam, qrl::imaging::SceneLandmark{&pattern, truth[i]}, ro).image);
      if ((i + 1) % 300 == 0) qrl::cli::warn("eval video: rendered " + std::to_string(i + 1) + " frames");
    }
    writer.commit();
    std::fprintf(stderr, "qrlandmark: eval video: %d frames (%s) rendered and written in %.1f s\n", frames,
                 codec.c_str(), std::chrono::duration<double>(Clock::now() - t0).count());
  }

  // step 2: read back, detect, filter
  cv::VideoCapture cap(video.string());
  if (!cap.isOpened()) throw qrl::Error("cannot open the video just written: " + video.string());
  qrl::detect::Options dopt;
  dopt.decode = f.decode;
  qrl::detect::TemporalFilter filter(topt);
  Stats raw[2], filtered[2];
  std::ostringstream csv;
  csv << "frame,time_s,segment,found,truth_x,truth_y,truth_z,raw_x,raw_y,raw_z,raw_rot_err_deg,raw_wrong_"
         "branch,"
         "ambiguous,alternative_probability,filtered_x,filtered_y,filtered_z,filtered_rot_err_deg,"
         "filtered_wrong_branch,took_alternative,new_track,detect_ms\n";
  cv::Mat frame;
  int read = 0;
  double detect_ms = 0;
  const auto t0 = Clock::now();
  while (read < frames && cap.read(frame)) {
    const int seg = read < frames / 2 ? 0 : 1;
    const Eigen::Isometry3d& T = truth[read];
    auto d = qrl::detect::detect(frame, cam, dopt);
    detect_ms += d.timing.total;
    const qrl::detect::Landmark* lm = nullptr;
    for (const auto& l : d.landmarks)
      if (l.pose && l.pose->ok()) lm = &l;
    auto out = filter.update(lm ? &*lm->pose : nullptr, 1.0 / f.fps);
    char buf[512];
    if (!lm || !out) {
      ++raw[seg].missed;
      ++filtered[seg].missed;
      std::snprintf(buf, sizeof buf, "%d,%.4f,%d,0,%.6f,%.6f,%.6f,,,,,,,,,,,,,,,%.3f\n", read, read / f.fps,
                    seg, T.translation().x(), T.translation().y(), T.translation().z(), d.timing.total);
      csv << buf;
      ++read;
      continue;
    }
    const auto& est = *lm->pose;
    // A branch is wrong when the other branch of the same frame is nearer the truth.
    auto wrong = [&](const Eigen::Isometry3d& taken) {
      if (!est.alternative) return false;
      const Eigen::Isometry3d& other = qrl::pose::rotation_error(taken, est.best.cam_T_landmark) < 1e-12
                                           ? est.alternative->cam_T_landmark
                                           : est.best.cam_T_landmark;
      return qrl::pose::rotation_error(taken, T) > qrl::pose::rotation_error(other, T);
    };
    const bool raw_wrong = wrong(est.best.cam_T_landmark), filt_wrong = wrong(out->measured);
    raw[seg].add(residual(est.best.cam_T_landmark, T));
    filtered[seg].add(residual(out->cam_T_landmark, T));
    raw[seg].with_alternative += est.alternative.has_value();
    filtered[seg].with_alternative += est.alternative.has_value();
    raw[seg].wrong_branch += raw_wrong;
    filtered[seg].wrong_branch += filt_wrong;
    const auto& rt = est.best.cam_T_landmark.translation();
    const auto& ft = out->cam_T_landmark.translation();
    std::snprintf(
        buf, sizeof buf,
        "%d,%.4f,%d,1,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f,%d,%d,%.4g,%.6f,%.6f,%.6f,%.4f,%d,%d,%d,%.3f\n",
        read, read / f.fps, seg, T.translation().x(), T.translation().y(), T.translation().z(), rt.x(),
        rt.y(), rt.z(), rad2deg(qrl::pose::rotation_error(est.best.cam_T_landmark, T)), raw_wrong,
        lm->ambiguous, est.alternative_probability, ft.x(), ft.y(), ft.z(),
        rad2deg(qrl::pose::rotation_error(out->cam_T_landmark, T)), filt_wrong, out->took_alternative,
        out->new_track, d.timing.total);
    csv << buf;
    ++read;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (read != frames)
    throw qrl::Error("read back " + std::to_string(read) + " of " + std::to_string(frames) + " frames from " +
                     video.string());

  std::ostringstream sum;
  sum << "segment,filter,frames,missed,jitter_t_mm,jitter_rot_deg,bias_t_mm,frames_with_alternative,wrong_"
         "branch\n";
  const char* seg_name[2] = {"static", "moving"};
  std::printf(
      "eval video: %d frames %.0f fps %s, %s; read + detect %.1f frames/s (detection %.2f ms/frame)\n",
      frames, f.fps, codec.c_str(), f.decode ? "decoding" : "no decoding", read / wall, detect_ms / read);
  std::printf(
      "| segment | filter | frames | missed | jitter t (mm) | jitter rot (deg) | bias t (mm) | wrong branch "
      "|\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (int s = 0; s < 2; ++s) {
    for (int k = 0; k < 2; ++k) {
      const Stats& st = k == 0 ? raw[s] : filtered[s];
      const char* name = k == 0 ? "none" : "temporal";
      char buf[256];
      std::snprintf(buf, sizeof buf, "%s,%s,%d,%d,%.3f,%.4f,%.3f,%d,%d\n", seg_name[s], name,
                    st.n + st.missed, st.missed, st.jitter_t_mm(), st.jitter_r_deg(),
                    1e3 * st.mean.head<3>().norm(), st.with_alternative, st.wrong_branch);
      sum << buf;
      std::printf("| %s | %s | %d | %d | %.2f | %.3f | %.2f | %d of %d |\n", seg_name[s], name,
                  st.n + st.missed, st.missed, st.jitter_t_mm(), st.jitter_r_deg(),
                  1e3 * st.mean.head<3>().norm(), st.wrong_branch, st.with_alternative);
    }
  }
  qrl::write_file_atomic(fs::path(f.output) / "frames.csv", csv.str());
  qrl::write_file_atomic(fs::path(f.output) / "summary.csv", sum.str());
  std::printf("wrote %s, frames.csv, summary.csv in %s\n", video.filename().c_str(), f.output.c_str());
}

const qrl::cli::Registrar registrar(81, [](CLI::App& root) {
  CLI::App& eval = qrl::cli::group(root, "eval", "Evaluations writing CSV");
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = eval.add_subcommand(
      "video",
      "The temporal filter on a rendered video (static then moving camera): frame rate, pose jitter and "
      "wrong-branch counts with and without it; CSV per frame and a summary");
  cmd->add_option("-o,--output", f->output, "Output folder (sequence.avi, frames.csv, summary.csv)")
      ->capture_default_str();
  cmd->add_option("--seconds", f->seconds, "Length of the sequence (s)")->capture_default_str();
  cmd->add_option("--fps", f->fps, "Frame rate (frames/s)")->capture_default_str();
  cmd->add_option("--distance", f->distance_m, "Distance of the static view (m)")->capture_default_str();
  cmd->add_option("--yaw", f->yaw_deg, "Yaw of the static view (deg)")->capture_default_str();
  cmd->add_option("--noise", f->noise, "Sensor read noise (grey levels, std dev)")->capture_default_str();
  cmd->add_option("--codec", f->codec, "FourCC of the video (auto: FFV1 when OpenCV can write it, else MJPG)")
      ->capture_default_str();
  cmd->add_option("--alpha", f->alpha, "Temporal filter position gain")->capture_default_str();
  cmd->add_option("--beta", f->beta, "Temporal filter velocity gain")->capture_default_str();
  cmd->add_flag("!--no-decode", f->decode, "Do not read the QR codes (pose only)");
  cmd->callback([f] { run(*f); });
});

}  // namespace

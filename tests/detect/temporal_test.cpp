// The temporal filter on synthetic pose sequences (known truth, seeded noise), and on rendered frames.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"

namespace {

using qrl::detect::TemporalFilter;
using qrl::detect::TemporalOptions;

constexpr double kDt = 1.0 / 30.0;

Eigen::Isometry3d noisy(const Eigen::Isometry3d& T, std::mt19937& rng, double sigma_t, double sigma_r) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d w(n(rng), n(rng), n(rng));
  Eigen::Isometry3d out = T;
  out.translation() += sigma_t * Eigen::Vector3d(n(rng), n(rng), n(rng));
  out.linear() = Eigen::AngleAxisd(sigma_r * w.norm(), w.normalized()).toRotationMatrix() * T.linear();
  return out;
}

// An estimate whose best branch is `best` and whose alternative is `alt`, with the given probability.
qrl::pose::PoseEstimate estimate(const Eigen::Isometry3d& best, const Eigen::Isometry3d& alt, double p_alt) {
  qrl::pose::PoseEstimate e;
  e.best.cam_T_landmark = best;
  qrl::pose::Solution s;
  s.cam_T_landmark = alt;
  e.alternative = s;
  e.alternative_probability = p_alt;
  e.ambiguous = p_alt > 0.01;
  return e;
}

double std_of(const std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x;
  m /= v.size();
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}

const Eigen::Isometry3d kTruth = qrl::imaging::view_pose(2.0, 0.25, 0.05);

}  // namespace

TEST(Temporal, SmoothingCutsTheJitterOfAStaticPose) {
  std::mt19937 rng(7);
  TemporalFilter f;
  std::vector<double> raw_x, filtered_x;
  for (int i = 0; i < 600; ++i) {
    const Eigen::Isometry3d z = noisy(kTruth, rng, 0.005, 0.01);
    qrl::pose::PoseEstimate e;
    e.best.cam_T_landmark = z;
    auto out = f.update(&e, kDt);
    ASSERT_TRUE(out.has_value());
    EXPECT_EQ(out->new_track, i == 0);
    if (i < 60) continue;  // settling
    raw_x.push_back(z.translation().x());
    filtered_x.push_back(out->cam_T_landmark.translation().x());
  }
  // alpha-beta with alpha 0.3, beta 0.02: the variance falls to about a fifth (std ~0.45x).
  EXPECT_LT(std_of(filtered_x), 0.6 * std_of(raw_x));
  EXPECT_GT(std_of(filtered_x), 0.2 * std_of(raw_x));  // it smooths, it does not freeze
}

TEST(Temporal, ConstantVelocityIsTrackedWithoutLag) {
  TemporalFilter f;
  const Eigen::Vector3d v(0.3, -0.1, 0.2);  // m/s
  const Eigen::Vector3d w(0.0, 0.2, 0.0);   // rad/s
  std::optional<qrl::detect::TemporalEstimate> out;
  Eigen::Isometry3d T = kTruth;
  for (int i = 0; i < 300; ++i) {
    T.translation() = kTruth.translation() + v * (i * kDt);
    T.linear() = Eigen::AngleAxisd(w.norm() * i * kDt, w.normalized()).toRotationMatrix() * kTruth.linear();
    qrl::pose::PoseEstimate e;
    e.best.cam_T_landmark = T;
    out = f.update(&e, kDt);
    ASSERT_TRUE(out);
    ASSERT_FALSE(i > 0 && out->new_track) << i;
  }
  EXPECT_LT(qrl::pose::translation_error(out->cam_T_landmark, T), 1e-4);
  EXPECT_LT(qrl::pose::rotation_error(out->cam_T_landmark, T), 1e-4);
}

TEST(Temporal, ThePriorPicksTheBranchWhenTheImageCannot) {
  std::mt19937 rng(3);
  std::bernoulli_distribution flip(0.3);
  const Eigen::Isometry3d mirror = qrl::pose::mirror_about_line_of_sight(kTruth);
  ASSERT_GT(qrl::pose::rotation_error(mirror, kTruth), 0.3);
  TemporalFilter f;
  int wrong_raw = 0, wrong_filtered = 0;
  for (int i = 0; i < 300; ++i) {
    const bool wrong = i > 0 && flip(rng);  // the first frame starts on the right branch
    const Eigen::Isometry3d a = noisy(kTruth, rng, 0.002, 0.005), b = noisy(mirror, rng, 0.002, 0.005);
    auto e = wrong ? estimate(b, a, 0.4) : estimate(a, b, 0.4);
    auto out = f.update(&e, kDt);
    ASSERT_TRUE(out);
    wrong_raw += wrong;
    wrong_filtered += qrl::pose::rotation_error(out->measured, kTruth) > 0.15;
    EXPECT_EQ(out->took_alternative, wrong) << i;
  }
  EXPECT_GT(wrong_raw, 50);
  EXPECT_EQ(wrong_filtered, 0);
}

TEST(Temporal, AConfidentImageRestartsATrackOnTheWrongBranch) {
  const Eigen::Isometry3d mirror = qrl::pose::mirror_about_line_of_sight(kTruth);
  TemporalFilter f;
  auto e0 = estimate(mirror, kTruth, 0.4);  // starts on the wrong branch
  ASSERT_TRUE(f.update(&e0, kDt)->new_track);
  auto e1 = estimate(kTruth, mirror, 1e-6);  // the image is now sure
  const int n = f.options().switch_frames;
  for (int i = 1; i < n; ++i) {  // not yet: the track keeps its branch
    auto keep = f.update(&e1, kDt);
    ASSERT_TRUE(keep);
    EXPECT_TRUE(keep->took_alternative) << i;
    EXPECT_FALSE(keep->new_track) << i;
  }
  auto out = f.update(&e1, kDt);
  ASSERT_TRUE(out);
  EXPECT_TRUE(out->new_track);
  EXPECT_FALSE(out->took_alternative);
  EXPECT_LT(qrl::pose::rotation_error(out->cam_T_landmark, kTruth), 1e-12);
}

TEST(Temporal, AnIsolatedSureContradictionDoesNotSwitchTheBranch) {
  const Eigen::Isometry3d mirror = qrl::pose::mirror_about_line_of_sight(kTruth);
  TemporalFilter f;
  auto right = estimate(kTruth, mirror, 1e-6), wrong = estimate(mirror, kTruth, 1e-9);
  f.update(&right, kDt);
  for (int i = 0; i < 30; ++i) {
    auto out = f.update(i % 3 == 1 ? &wrong : &right, kDt);
    ASSERT_TRUE(out);
    EXPECT_FALSE(out->new_track) << i;
    EXPECT_LT(qrl::pose::rotation_error(out->measured, kTruth), 1e-12) << i;
  }
}

TEST(Temporal, AJumpBeyondTheGateStartsANewTrack) {
  TemporalFilter f;
  qrl::pose::PoseEstimate e;
  e.best.cam_T_landmark = kTruth;
  f.update(&e, kDt);
  f.update(&e, kDt);
  e.best.cam_T_landmark.translation() += Eigen::Vector3d(0.5, 0, 0);
  auto out = f.update(&e, kDt);
  ASSERT_TRUE(out);
  EXPECT_TRUE(out->new_track);
  EXPECT_LT(qrl::pose::translation_error(out->cam_T_landmark, e.best.cam_T_landmark), 1e-12);
}

TEST(Temporal, MissedFramesCoastThenDropTheTrack) {
  TemporalOptions o;
  o.max_missed_frames = 3;
  TemporalFilter f(o);
  qrl::pose::PoseEstimate e;
  e.best.cam_T_landmark = kTruth;
  f.update(&e, kDt);
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(f.update(nullptr, kDt));
    EXPECT_TRUE(f.tracking());
  }
  EXPECT_FALSE(f.update(nullptr, kDt));
  EXPECT_FALSE(f.tracking());
  EXPECT_TRUE(f.update(&e, kDt)->new_track);
}

TEST(Temporal, BadOptionsAndDtAreNamed) {
  TemporalOptions o;
  o.alpha = 0;
  EXPECT_NE(o.validate().find("alpha"), std::string::npos);
  EXPECT_THROW(TemporalFilter{o}, qrl::Error);
  o = {};
  o.prior_min_alternative_probability = 0.7;
  EXPECT_NE(o.validate().find("prior_min_alternative_probability"), std::string::npos);
  TemporalFilter f;
  qrl::pose::PoseEstimate e;
  try {
    f.update(&e, 0.0);
    FAIL() << "no throw";
  } catch (const qrl::Error& err) {
    EXPECT_NE(std::string(err.what()).find("dt"), std::string::npos);
  }
}

TEST(Temporal, RenderedStaticFramesAreSmoothed) {
  const qrl::camera::Camera cam = qrl::camera::paper_camera();
  const qrl::marker::Pattern pattern(
      "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000");
  const qrl::imaging::SceneLandmark scene{&pattern, qrl::imaging::view_pose(1.5, 0.3, 0.1, 0.0, {}, &cam)};
  qrl::detect::Options dopt;
  dopt.decode = false;
  TemporalFilter f;
  std::vector<double> raw, filtered;
  for (int i = 0; i < 40; ++i) {
    qrl::imaging::RenderOptions ro;
    ro.noise_sigma = 4;
    ro.seed = static_cast<std::uint64_t>(i + 1);
    auto r = qrl::imaging::render(cam, scene, ro);
    auto d = qrl::detect::detect(r.image, cam, dopt);
    ASSERT_EQ(d.landmarks.size(), 1u);
    ASSERT_TRUE(d.landmarks[0].pose);
    auto out = f.update(d.landmarks[0], kDt);
    ASSERT_TRUE(out);
    if (i < 10) continue;
    raw.push_back(d.landmarks[0].pose->best.cam_T_landmark.translation().z());
    filtered.push_back(out->cam_T_landmark.translation().z());
  }
  EXPECT_LT(std_of(filtered), 0.8 * std_of(raw));
}

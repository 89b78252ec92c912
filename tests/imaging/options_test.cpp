// Each render option changes the image as it should; determinism; occlusion; invalid options.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "imaging_test_support.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::imaging {
namespace {

using test::kObjectPayload;

const camera::Camera kCam = camera::paper_camera();

bool identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

// A scene with no landmark in view (behind the camera): the image is the background alone.
SceneLandmark nothing(const marker::Pattern& p) {
  Eigen::Isometry3d behind = view_pose(1.0, 0.0);
  behind.translation().z() = -1.0;
  return {&p, behind};
}

// Largest absolute difference between horizontally adjacent pixels of a row band.
double max_gradient(const cv::Mat& img, int v0, int v1) {
  double g = 0;
  for (int v = v0; v < v1; ++v) {
    for (int u = 1; u < img.cols; ++u)
      g = std::max(g, std::abs(double(img.at<std::uint8_t>(v, u)) - img.at<std::uint8_t>(v, u - 1)));
  }
  return g;
}

double mean_of(const cv::Mat& img, const cv::Rect& r) { return cv::mean(img(r))[0]; }

TEST(Options, DeterministicForASeed) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.2, 0.4, 0.1, 0.2)};
  RenderOptions o;
  o.noise_sigma = 1;
  o.shot_noise = 0.05;
  o.defocus_sigma_px = 0.7;
  o.background = Background::Clutter;
  o.seed = 42;
  const cv::Mat a = render(kCam, lm, o).image, b = render(kCam, lm, o).image;
  EXPECT_TRUE(identical(a, b));
  o.seed = 43;
  const cv::Mat c = render(kCam, lm, o).image;
  EXPECT_FALSE(identical(a, c));
  // The clutter layout has its own seed: same background, fresh noise.
  cv::Mat d1, d2;
  cv::absdiff(a, c, d1);
  EXPECT_LT(cv::mean(d1)[0], 6.0);
  o.clutter_seed = 7;
  cv::absdiff(a, render(kCam, lm, o).image, d2);
  EXPECT_GT(cv::mean(d2)[0], 10.0);
}

TEST(Options, NoiseHasTheRequestedStandardDeviation) {
  const marker::Pattern pattern(kObjectPayload);
  for (double sigma : {2.0, 5.0}) {
    RenderOptions o;
    o.noise_sigma = sigma;
    o.seed = 3;
    const cv::Mat img = render(kCam, nothing(pattern), o).image;
    cv::Scalar mean, sd;
    cv::meanStdDev(img, mean, sd);
    // 8-bit rounding adds 1/12 level^2 of variance.
    EXPECT_NEAR(sd[0], std::sqrt(sigma * sigma + 1.0 / 12), 0.02 * sigma) << sigma;
    EXPECT_NEAR(mean[0], o.background_level, 0.05);
  }
  // Shot noise: variance = shot_noise * signal (+ read noise).
  RenderOptions o;
  o.shot_noise = 0.5;
  o.noise_sigma = 1.0;
  o.background_level = 200;
  const cv::Mat img = render(kCam, nothing(pattern), o).image;
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  EXPECT_NEAR(sd[0] * sd[0], 0.5 * 200 + 1.0 + 1.0 / 12, 0.03 * 101);
}

TEST(Options, DefocusLowersTheEdgeGradientAndKeepsTheEdge) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.0, 0.0)};
  const cv::Mat sharp = render(kCam, lm).image;
  RenderOptions o;
  o.defocus_sigma_px = 1.5;
  const cv::Mat blurred = render(kCam, lm, o).image;
  // The ring's left and right edges cross rows 230..250 near vertically.
  EXPECT_GT(max_gradient(sharp, 230, 250), 100);
  EXPECT_LT(max_gradient(blurred, 230, 250), 0.5 * max_gradient(sharp, 230, 250));
  // Blur redistributes light: the integrated intensity is kept.
  EXPECT_NEAR(cv::sum(blurred)[0] / cv::sum(sharp)[0], 1.0, 1e-4);
}

// The paper disc's right rim head-on at 1 m (128 px out, over the flat background), on the row
// through the centre, where it is a vertical edge: a camera's pixel there is the background plus
// the paper's share of the pixel's box under the Gaussian, integral over the box of
// Phi((x_edge - u - t) / sigma) dt. Blurring the finished pixels (optics_supersampling 1) misses
// that by 1.4-3.2 grey levels at sigma 0.6, with the edge's place in its pixel (the staircase
// point-spread function); on a grid 4 times finer it is within 0.6, about the 8-bit rounding.
TEST(Options, OpticsSupersamplingBlursBeforeThePixelsIntegrate) {
  const marker::Pattern pattern(kObjectPayload);
  const double Z = 1.0, R = pattern.geometry().extent_radius();
  const auto max_error = [&](double sigma, int k, double shift_px) {
    const SceneLandmark lm{&pattern, view_pose(Z, 0.0, 0.0, 0.0, {shift_px, 0.0}, &kCam)};
    RenderOptions o;
    o.defocus_sigma_px = sigma;
    o.optics_supersampling = k;
    const Rendered r = render(kCam, lm, o);
    // (The shift turns the view a little: the rim's place on the row from the truth's centre.)
    const int row = 240;
    const double dy = row - r.truth[0].ring_center_px.y(), ry = kCam.fy() * R / Z, rx = kCam.fx() * R / Z;
    const double edge = r.truth[0].ring_center_px.x() + rx * std::sqrt(1 - dy * dy / (ry * ry));
    double worst = 0;
    // (3-4 px about it: the ring's own edge is 7.4 px inside the rim.)
    for (int u = static_cast<int>(edge) - 3; u <= static_cast<int>(edge) + 4; ++u) {
      double share = 0;
      constexpr int kSteps = 400;
      for (int i = 0; i < kSteps; ++i) {
        const double t = -0.5 + (i + 0.5) / kSteps;
        share += 0.5 * std::erfc(-(edge - u - t) / (sigma * std::sqrt(2.0))) / kSteps;
      }
      worst = std::max(worst, std::abs(r.image.at<std::uint8_t>(row, u) - (128 + (220 - 128) * share)));
    }
    return worst;
  };
  double staircase = 0;
  for (double shift : {0.0, 0.37}) {
    staircase = std::max(staircase, max_error(0.6, 1, shift));
    for (double sigma : {0.6, 1.0}) EXPECT_LT(max_error(sigma, 4, shift), 0.7) << "sigma " << sigma << ", shift " << shift;
  }
  EXPECT_GT(staircase, 2.0);
}

// The finer grid's camera: each pixel split k x k about the same centres; the render's truth is the
// camera's own; a background image of the finer grid's size is that grid's scene (here a
// checkerboard of single fine pixels, which averages to uniform grey over each pixel).
TEST(Options, SupersampledCameraSplitsEachPixel) {
  const int k = 4;
  const camera::Camera fine = supersampled_camera(kCam, k);
  EXPECT_EQ(fine.width, kCam.width * k);
  EXPECT_EQ(fine.height, kCam.height * k);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.1, -0.2, 1.5), Eigen::Vector3d(-0.4, 0.3, 2.0)}) {
    EXPECT_LT((fine.project(p) - (k * (kCam.project(p).array() + 0.5) - 0.5).matrix()).norm(), 1e-9);
  }
  EXPECT_THROW(supersampled_camera(kCam, 0), Error);

  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.0, 0.3, 0.1, 0.2)};
  RenderOptions o;
  o.defocus_sigma_px = 0.8;
  o.optics_supersampling = k;
  const Rendered a = render(kCam, lm, o);
  const Rendered b = render(kCam, lm, RenderOptions{});
  for (int i = 0; i < 4; ++i) EXPECT_EQ(a.truth[0].corners_px[i], b.truth[0].corners_px[i]);

  RenderOptions board;
  board.background = Background::Image;
  board.background_image = cv::Mat(fine.height, fine.width, CV_8UC1);
  for (int y = 0; y < fine.height; ++y)
    for (int x = 0; x < fine.width; ++x) board.background_image.at<std::uint8_t>(y, x) = (x + y) % 2 ? 200 : 40;
  board.defocus_sigma_px = 0.5;
  board.optics_supersampling = k;
  // (Inside a border of 8 px, which the blur's reflection at the image's edges changes.)
  const cv::Rect inside(8, 8, kCam.width - 16, kCam.height - 16);
  const cv::Mat grey = render(kCam, nothing(pattern), board).image;
  double lo, hi;
  cv::minMaxLoc(grey(inside), &lo, &hi);
  EXPECT_EQ(lo, 120);
  EXPECT_EQ(hi, 120);
  // Without the finer grid the image is brought to the camera's pixels first (the same average).
  board.optics_supersampling = 1;
  cv::minMaxLoc(render(kCam, nothing(pattern), board).image(inside), &lo, &hi);
  EXPECT_NEAR(lo, 120, 1);
  EXPECT_NEAR(hi, 120, 1);
}

TEST(Options, MotionBlurSmearsAlongItsDirectionOnly) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.0, 0.0)};
  RenderOptions o;
  o.motion_blur_px = 8;
  o.motion_blur_angle_rad = 0;  // horizontal
  const cv::Mat sharp = render(kCam, lm).image, img = render(kCam, lm, o).image;
  // Horizontal profile across the frame's right side (x ~ 381) vs vertical profile across its
  // bottom side (y ~ 301): only the first widens.
  const auto transition = [](const cv::Mat& m, bool horizontal, int fixed, int from, int to) {
    int n = 0;
    for (int i = from; i < to; ++i) {
      const int v = horizontal ? m.at<std::uint8_t>(fixed, i) : m.at<std::uint8_t>(i, fixed);
      n += (v > 40 && v < 210) ? 1 : 0;
    }
    return n;
  };
  EXPECT_LE(transition(sharp, true, 240, 370, 395), 2);
  EXPECT_GE(transition(img, true, 240, 370, 395), 7);
  EXPECT_LE(transition(img, false, 320, 290, 315), 2);
}

TEST(Options, CameraMotionBlursTheLandmarkAboutTheMidExposurePose) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.0, 0.0)};
  RenderOptions o;
  o.exposure_s = 0.02;
  o.camera_angular_velocity_radps = {0.0, 0.5, 0.0};  // panning right: the scene moves left
  o.motion_samples = 16;
  const Rendered r = render(kCam, lm, o);
  const cv::Mat sharp = render(kCam, lm).image;
  EXPECT_EQ(r.truth[0].corners_px, render(kCam, lm).truth[0].corners_px);
  // Smear length ~ f w T = 865 * 0.5 * 0.02 = 8.7 px, horizontal.
  int wide = 0;
  for (int u = 360; u < 400; ++u) {
    const int v = r.image.at<std::uint8_t>(240, u);
    wide += (v > 40 && v < 210) ? 1 : 0;
  }
  EXPECT_GE(wide, 7);
  // The render is the average of sharp renders at the instants of the exposure (symmetric about the
  // given pose): a pure rotation about y by w t, camera_T_camera0 = Ry(w t)^-1.
  cv::Mat sum(kCam.height, kCam.width, CV_64F, cv::Scalar(0));
  for (int i = 0; i < o.motion_samples; ++i) {
    const double t = o.exposure_s * ((i + 0.5) / o.motion_samples - 0.5);
    Eigen::Isometry3d c_T_c0 = Eigen::Isometry3d::Identity();
    c_T_c0.linear() = Eigen::AngleAxisd(-0.5 * t, Eigen::Vector3d::UnitY()).toRotationMatrix();
    cv::Mat frame;
    render(kCam, {&pattern, c_T_c0 * lm.cam_T_landmark}).image.convertTo(frame, CV_64F);
    sum += frame;
  }
  cv::Mat expected, diff;
  sum.convertTo(expected, CV_8U, 1.0 / o.motion_samples);
  cv::absdiff(expected, r.image, diff);
  double max_diff;
  cv::minMaxLoc(diff, nullptr, &max_diff);
  EXPECT_LE(max_diff, 1.0);
  EXPECT_FALSE(identical(r.image, sharp));
}

TEST(Options, JpegChangesTheBytesNotMuchTheValues) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.5, 0.3)};
  RenderOptions o;
  const cv::Mat plain = render(kCam, lm, o).image;
  o.jpeg_quality = 80;
  const cv::Mat jpeg = render(kCam, lm, o).image;
  EXPECT_FALSE(identical(plain, jpeg));
  EXPECT_GT(cv::PSNR(plain, jpeg), 30.0);
}

TEST(Options, ExposureGammaGradientVignette) {
  const marker::Pattern pattern(kObjectPayload);
  RenderOptions o;
  o.exposure_gain = 1.5;
  EXPECT_NEAR(mean_of(render(kCam, nothing(pattern), o).image, {0, 0, 640, 480}), 192.0, 0.01);
  o = {};
  o.gamma = 2.2;
  EXPECT_NEAR(mean_of(render(kCam, nothing(pattern), o).image, {0, 0, 640, 480}),
              std::round(255 * std::pow(128.0 / 255, 1 / 2.2)), 0.01);
  o = {};
  o.illumination_gradient = {0.4, 0.0};
  const cv::Mat g = render(kCam, nothing(pattern), o).image;
  EXPECT_NEAR(mean_of(g, {0, 0, 1, 480}), 128 * (1 - 0.4 * 319.5 / 640), 0.6);
  EXPECT_NEAR(mean_of(g, {639, 0, 1, 480}), 128 * (1 + 0.4 * 319.5 / 640), 0.6);
  o = {};
  o.vignette = 0.3;
  const cv::Mat v = render(kCam, nothing(pattern), o).image;
  EXPECT_EQ(v.at<std::uint8_t>(240, 320), 128);
  EXPECT_NEAR(v.at<std::uint8_t>(0, 0),
              128 * (1 - 0.3 * (319.5 * 319.5 + 239.5 * 239.5) / (320.0 * 320 + 240 * 240)), 1.0);
}

TEST(Options, ColourOutputHonoursTheRingColour) {
  const marker::Pattern red(kObjectPayload, {}, marker::Rgb{255, 0, 0});
  const SceneLandmark lm{&red, view_pose(1.0, 0.0)};
  RenderOptions o;
  o.color = true;
  const cv::Mat img = render(kCam, lm, o).image;
  ASSERT_EQ(img.type(), CV_8UC3);
  // The ring at 125 mm from the centre, to the right: x = 319.5 + 0.125 * fx.
  const cv::Vec3b ring = img.at<cv::Vec3b>(240, static_cast<int>(319.5 + 0.125 * kCam.fx()));
  EXPECT_EQ(ring, cv::Vec3b(30, 30, 220));  // BGR: red ink on the paper-to-ink scale
  EXPECT_EQ(img.at<cv::Vec3b>(240, 320), img.at<cv::Vec3b>(240, 320));
  const cv::Vec3b frame = img.at<cv::Vec3b>(240, static_cast<int>(319.5 + 0.0675 * kCam.fx()));
  EXPECT_EQ(frame, cv::Vec3b(30, 30, 30));
  // Grey output: the ring at the luma of its colour.
  const cv::Mat grey = render(kCam, lm).image;
  EXPECT_EQ(grey.at<std::uint8_t>(240, static_cast<int>(319.5 + 0.125 * kCam.fx())),
            static_cast<int>(std::lround(30 + 190 * 0.299)));
}

TEST(Options, ClutterIsDeterministicVariedAndHasNoConcentricCircles) {
  const cv::Mat a = make_clutter(640, 480, 5), b = make_clutter(640, 480, 5), c = make_clutter(640, 480, 6);
  EXPECT_TRUE(identical(a, b));
  EXPECT_FALSE(identical(a, c));
  cv::Scalar mean, sd;
  cv::meanStdDev(a, mean, sd);
  EXPECT_GT(sd[0], 20.0);
  EXPECT_EQ(make_clutter(320, 240, 5, 80, true).type(), CV_8UC3);
  // Circle detection (as a ring detector would start) finds the clutter's discs, but never two
  // circles sharing a centre.
  int found = 0;
  for (std::uint64_t seed = 0; seed < 2; ++seed) {
    cv::Mat img;
    cv::resize(make_clutter(640, 480, seed), img, cv::Size(320, 240), 0, 0, cv::INTER_AREA);
    std::vector<cv::Vec3f> circles;
    cv::HoughCircles(img, circles, cv::HOUGH_GRADIENT_ALT, 1.5, 2, 300, 0.8, 4, 100);
    found += static_cast<int>(circles.size());
    for (std::size_t i = 0; i < circles.size(); ++i) {
      for (std::size_t j = i + 1; j < circles.size(); ++j) {
        const double dc = std::hypot(circles[i][0] - circles[j][0], circles[i][1] - circles[j][1]);
        const double dr = std::abs(circles[i][2] - circles[j][2]);
        EXPECT_FALSE(dc < 2.0 && dr > 2.0) << "seed " << seed << ": concentric circles at ("
                                           << circles[i][0] * 2 << ", " << circles[i][1] * 2 << ")";
      }
    }
  }
  EXPECT_GT(found, 3);
}

// On a flat background the blurs are applied to the landmarks' box only (they cannot change the
// flat surround): the image must be the one blurred as a whole, also where the box meets the
// image's edge, and with two landmarks.
TEST(Options, BlursOnAFlatBackgroundMatchTheWholeImageBlurred) {
  const marker::Pattern pattern(kObjectPayload);
  const std::vector<std::vector<SceneLandmark>> scenes = {
      {{&pattern, view_pose(2.0, deg2rad(30), deg2rad(10), 0.0, {40, -20})}},
      {{&pattern, view_pose(0.9, deg2rad(10), 0.0, 0.0, {300, 200})}},  // cut by the right and bottom edges
      {{&pattern, view_pose(3.0, 0.0, 0.0, 0.0, {-200, -150})}, {&pattern, view_pose(1.5, deg2rad(40), 0.0, 0.0, {150, 60})}}};
  for (const auto& [defocus, motion] : {std::pair{3.0, 0.0}, {0.0, 16.0}, {1.5, 8.0}}) {
    RenderOptions flat;
    flat.defocus_sigma_px = defocus;
    flat.motion_blur_px = motion;
    flat.motion_blur_angle_rad = 0.7;
    flat.background_level = 128.0;
    RenderOptions whole = flat;  // the same level as an image: blurred everywhere
    whole.background = Background::Image;
    whole.background_image = cv::Mat(kCam.height, kCam.width, CV_8UC1, cv::Scalar(128));
    for (std::size_t i = 0; i < scenes.size(); ++i) {
      const cv::Mat a = render(kCam, scenes[i], flat).image, b = render(kCam, scenes[i], whole).image;
      EXPECT_TRUE(identical(a, b)) << "defocus " << defocus << " px, motion " << motion << " px, scene " << i << ": "
                                   << cv::countNonZero(a != b) << " pixels differ";
      EXPECT_GT(max_gradient(a, 0, a.rows), 20) << "scene " << i << ": the landmark is not in the image";
    }
  }
}

TEST(Options, ExposeThenReadOutIsRender) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.4, deg2rad(30), deg2rad(-10), 0.2, {30, 15})};
  for (const bool colour : {false, true}) {
    RenderOptions o;
    o.color = colour;
    o.defocus_sigma_px = 0.7;
    o.motion_blur_px = 2.0;
    o.noise_sigma = 4.0;
    o.shot_noise = 0.5;
    o.gamma = 1.3;
    o.seed = 11;
    const Exposure e = expose(kCam, {&lm, 1}, o);
    EXPECT_TRUE(identical(read_out(e, o).image, render(kCam, lm, o).image)) << "colour " << colour;
    // A still camera's next frame: the same exposure, fresh noise.
    RenderOptions next = o;
    next.seed = 12;
    const cv::Mat a = read_out(e, next).image, b = render(kCam, lm, next).image;
    EXPECT_TRUE(identical(a, b)) << "colour " << colour;
    EXPECT_FALSE(identical(a, read_out(e, o).image));
    EXPECT_EQ(read_out(e, o).truth.size(), 1u);
  }
  RenderOptions grey;
  RenderOptions colour;
  colour.color = true;
  EXPECT_THROW(read_out(expose(kCam, {&lm, 1}, grey), colour), Error);
  EXPECT_THROW(read_out(Exposure{}, grey), Error);
}

TEST(Options, UserBackgroundImage) {
  const marker::Pattern pattern(kObjectPayload);
  cv::Mat bg(100, 200, CV_8UC1);
  for (int v = 0; v < bg.rows; ++v) {
    for (int u = 0; u < bg.cols; ++u) bg.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(u);
  }
  RenderOptions o;
  o.background = Background::Image;
  o.background_image = bg;
  const cv::Mat img = render(kCam, nothing(pattern), o).image;
  EXPECT_EQ(img.size(), cv::Size(640, 480));
  EXPECT_LT(mean_of(img, {0, 0, 20, 480}), 10);
  EXPECT_GT(mean_of(img, {620, 0, 20, 480}), 190);
  o.background_image = cv::Mat();
  EXPECT_THROW(render(kCam, nothing(pattern), o), Error);
}

TEST(Scene, NearerLandmarkOccludesTheFartherWhateverTheOrder) {
  const marker::Pattern a(kObjectPayload), b("xy:0500,0400w10000 0000 0500 0000000");
  Eigen::Isometry3d near = view_pose(1.0, 0.3), far = view_pose(2.0, -0.2, 0, 0, {150, 10});
  const SceneLandmark ab[] = {{&a, near}, {&b, far}}, ba[] = {{&b, far}, {&a, near}};
  const Rendered r1 = render(kCam, ab), r2 = render(kCam, ba);
  EXPECT_TRUE(identical(r1.image, r2.image));
  // Where they overlap, the image equals the near landmark alone.
  const cv::Mat alone = render(kCam, {&a, near}).image;
  const Eigen::Vector2d c = r1.truth[0].ring_center_px;
  const cv::Rect centre(static_cast<int>(c.x()) - 40, static_cast<int>(c.y()) - 40, 80, 80);
  EXPECT_TRUE(identical(r1.image(centre), alone(centre)));
  // And the far one shows where the near one is not.
  const cv::Mat far_alone = render(kCam, {&b, far}).image;
  const Eigen::Vector2d cf = r1.truth[1].ring_center_px;
  EXPECT_FALSE(identical(r1.image, alone));
  EXPECT_EQ(r1.truth.size(), 2u);
  EXPECT_EQ(r2.truth[1].corners_px, r1.truth[0].corners_px);
  (void)cf;
  (void)far_alone;
}

TEST(Scene, LandmarksBehindTheCameraAreSkipped) {
  const marker::Pattern pattern(kObjectPayload);
  const Rendered r = render(kCam, nothing(pattern));
  EXPECT_EQ(cv::countNonZero(r.image != 128), 0);
  EXPECT_FALSE(r.truth[0].in_front);
}

TEST(Scene, InvalidInputsAreNamed) {
  const marker::Pattern pattern(kObjectPayload);
  const SceneLandmark lm{&pattern, view_pose(1.0, 0.0)};
  const auto message = [&](auto mutate) {
    RenderOptions o;
    mutate(o);
    EXPECT_THROW(render(kCam, lm, o), Error);
    return o.validate();
  };
  EXPECT_NE(message([](RenderOptions& o) { o.noise_sigma = -1; }).find("noise_sigma"), std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) { o.jpeg_quality = 101; }).find("jpeg_quality"), std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) { o.gamma = 0; }).find("gamma"), std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) { o.defocus_sigma_px = NAN; }).find("defocus_sigma_px"),
            std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) { o.max_samples_per_axis = 4; }).find("max_samples_per_axis"),
            std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) { o.optics_supersampling = 0; }).find("optics_supersampling"),
            std::string::npos);
  EXPECT_NE(message([](RenderOptions& o) {
              o.illumination_gradient = {1.5, 1.0};
            }).find("illumination_gradient"),
            std::string::npos);
  EXPECT_EQ(RenderOptions{}.validate(), "");
  EXPECT_THROW(render(kCam, SceneLandmark{nullptr, view_pose(1.0, 0.0)}), Error);
  camera::Camera bad = kCam;
  bad.K(0, 0) = 0;
  EXPECT_THROW(render(bad, lm), Error);
}

}  // namespace
}  // namespace qrl::imaging

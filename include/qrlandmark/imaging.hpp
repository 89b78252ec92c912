// qrlandmark imaging stage: the paper's Imaging module (section 4.1). Renders camera images of
// landmarks with exact anti-aliasing and known ground truth.
//
// How (docs/imaging.md): for every pixel of a landmark's projected region, rays through the pixel
// (lens distortion removed through the camera model) are intersected with the landmark plane and the
// analytic ink marker::Pattern::ink evaluated there. A pixel whose corners agree takes one value; a
// pixel crossed by one edge gets its exact coverage (edge crossings and sagitta by bisection); other
// pixels are supersampled (correlated multi-jittered, s x s, s adapted to the pixel's footprint on
// the plane relative to the pattern's finest feature). The result is the pixel's area average of the
// printed pattern at any distance. Optics, lighting and sensor effects follow in the order:
// illumination gradient (scene), defocus and motion blur (optics), vignette, exposure gain, shot +
// read noise (sensor), gamma, 8-bit quantisation, JPEG.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::imaging {

struct SceneLandmark {
  const marker::Pattern* pattern = nullptr;  // not owned; must outlive the render call
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();  // p_cam = cam_T_landmark * p_o
};

enum class Background {
  Flat,     // background_level everywhere
  Clutter,  // procedural clutter (make_clutter), deterministic for clutter_seed
  Image,    // background_image, resized to the camera when its size differs
};

// Every option has a unit; levels are 8-bit grey levels (0..255) of the final image when gain = 1
// and gamma = 1. Defaults: a clean, sharp grey render with the levels of FIELD.md's peer figures.
struct RenderOptions {
  // --- scene
  double ink_level = 30.0;          // black ink (frame, QR modules; the rings when they are black)
  double paper_level = 220.0;       // white paper
  double background_level = 128.0;  // flat background
  // Ring colour comes from the Pattern. A colour channel c in [0, 255] (reflectance) renders as
  // ink_level + (paper_level - ink_level) * c / 255; in grey output, c = the Rec. 601 luma.
  bool color = false;  // BGR 8-bit output instead of grey
  Background background = Background::Flat;
  cv::Mat background_image;        // for Background::Image: CV_8UC1 or CV_8UC3 (BGR), any size
  int clutter_shapes = 80;         // number of clutter shapes
  std::uint64_t clutter_seed = 1;  // clutter layout (kept apart from `seed` so a sequence of frames
                                   // can share a background and still have fresh noise)

  // --- anti-aliasing: a pixel that is not one clean edge gets s x s samples, s from min to max as the
  // pixel's footprint on the landmark plane grows relative to the pattern's finest feature.
  int min_samples_per_axis = 8;
  int max_samples_per_axis = 32;

  // --- optics
  double defocus_sigma_px = 0.0;       // Gaussian point-spread function, standard deviation (px)
  double motion_blur_px = 0.0;         // linear motion blur over the exposure: length of the path (px)
  double motion_blur_angle_rad = 0.0;  // its direction in the image, from +x (right) towards +y (down)
  // The two blurs above on a grid this many times finer than the pixels, which then average it: as
  // in a camera, whose lens blurs the image before each pixel integrates it. At 1 they filter the
  // finished pixels, so the point-spread function is a staircase (the Gaussian's value at whole
  // pixels, spread over each pixel): up to 3 grey levels off a camera's Gaussian-times-pixel at 1 px
  // of defocus (docs/imaging.md). Costs up to its square in rendering time where a blur is on.
  int optics_supersampling = 1;
  // Camera motion during the exposure (optical frame, the camera's own velocity): the landmarks are
  // rendered at `motion_samples` instants spread over [-exposure/2, +exposure/2] about the given
  // pose and averaged (exact, spatially varying blur); the background gets the linear blur of a
  // scene at infinity at the principal point. Off when exposure_s = 0.
  Eigen::Vector3d camera_velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d camera_angular_velocity_radps = Eigen::Vector3d::Zero();
  double exposure_s = 0.0;
  int motion_samples = 8;

  // --- lighting and sensor
  // Illumination gradient: relative brightness change across the image, factor
  // 1 + gx (u - uc) / width + gy (v - vc) / height about the image centre (uc, vc).
  Eigen::Vector2d illumination_gradient = Eigen::Vector2d::Zero();
  double vignette = 0.0;       // relative fall-off at the image corners: 1 - vignette (r / r_corner)^2
  double exposure_gain = 1.0;  // multiplies the signal (1 = the levels above)
  double noise_sigma = 0.0;    // Gaussian read noise, standard deviation (grey levels)
  double shot_noise = 0.0;     // shot noise: variance = shot_noise * signal (grey levels; 0 = off)
  double gamma = 1.0;          // tone curve out = 255 (in / 255)^(1 / gamma) (1 = linear)
  int jpeg_quality = 0;        // 1..100: round trip through JPEG at this quality; 0 = off
  std::uint64_t seed = 0;      // noise (same seed and options -> identical image)

  // Names the first invalid option (field, value and the valid range); empty when valid.
  std::string validate() const;
};

struct LandmarkTruth {
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();  // at the middle of the exposure
  std::array<Eigen::Vector2d, 4> corners_px{};               // P1..P4 (Geometry::corners()), distorted pixels
  Eigen::Vector2d ring_center_px = Eigen::Vector2d::Zero();  // projection of the origin of {o}
  bool in_front = false;  // the frame's 4 corners are in front of the camera (z > 0)
  bool in_view = false;   // in_front and all 4 corners inside the image
};

struct Rendered {
  cv::Mat image;                     // CV_8UC1, or CV_8UC3 (BGR) when options.color
  std::vector<LandmarkTruth> truth;  // one per scene landmark, same order
};

// Renders the landmarks (nearest wins per sample: occlusion by depth; behind the camera: not
// drawn). Deterministic for the options' seeds. Throws qrl::Error for an invalid camera, invalid
// options or a landmark without a pattern.
Rendered render(const camera::Camera& camera, std::span<const SceneLandmark> landmarks,
                const RenderOptions& options = {});
Rendered render(const camera::Camera& camera, const SceneLandmark& landmark,
                const RenderOptions& options = {});

// The same in two steps, for a camera that holds still: the scene through the optics (float
// levels 0..255 after the illumination, the blurs, vignette and gain) and then the sensor (noise
// from options.seed, 8 bits, JPEG). read_out(expose(c, l, o), o) is render(c, l, o); a still
// camera's frames are one exposure read out with fresh seeds. read_out throws qrl::Error for an
// empty exposure or one whose channels do not match options.color.
struct Exposure {
  cv::Mat levels;                    // CV_32FC1, or CV_32FC3 (BGR)
  std::vector<LandmarkTruth> truth;
};
Exposure expose(const camera::Camera& camera, std::span<const SceneLandmark> landmarks,
                const RenderOptions& options = {});
Rendered read_out(const Exposure& exposure, const RenderOptions& options = {});

// Ground truth alone (no image): corners and centre projected with distortion.
LandmarkTruth ground_truth(const camera::Camera& camera, const SceneLandmark& landmark);

// The camera with each pixel split k x k (RenderOptions::optics_supersampling's grid): k times the
// size and focal lengths, fine pixel j's centre at (j + 0.5) / k - 0.5 of the camera's pixels; the
// same lens. A Background::Image of this camera's size is taken by a render with optics_supersampling
// k as that grid's own (a scene drawn finer than the pixels); any other size is brought to the
// camera's pixels first and each pixel then fills its k x k.
camera::Camera supersampled_camera(const camera::Camera& camera, int k);

// Procedural clutter, width x height, CV_8UC1 (or CV_8UC3 when color): filled rectangles (some
// rotated), squares, discs, straight thick lines and text-like rows of blocks at several levels,
// anti-aliased; never rings or concentric shapes. Deterministic for the seed.
cv::Mat make_clutter(int width, int height, std::uint64_t seed, int shapes = 80, bool color = false);

// A pose for evaluations. The landmark's origin lies at range `distance_m` (|t| = distance) on the
// ray through the pixel principal point + offset_px (of `camera`, the paper camera if null; the
// offset needs a camera). All angles 0: head-on, the landmark parallel to the image plane with z_o
// towards the camera, x_o = image up, y_o = image left, i.e. cam_R_o = [(0,-1,0) (-1,0,0) (0,0,-1)]
// (columns). Then cam_R_o = R0 * Rx(yaw) * Ry(pitch) * Rz(roll): yaw turns the landmark about its own
// vertical axis x_o (positive yaw turns the printed face towards the image's right, +x_c), pitch
// about its (turned) y_o (positive pitch turns the face towards the image's top, -y_c), roll about
// its normal z_o.
Eigen::Isometry3d view_pose(double distance_m, double yaw_rad, double pitch_rad = 0.0, double roll_rad = 0.0,
                            const Eigen::Vector2d& offset_px = Eigen::Vector2d::Zero(),
                            const camera::Camera* camera = nullptr);

}  // namespace qrl::imaging

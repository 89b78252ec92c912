// qrlandmark detect stage: finds landmarks in an image and reads them (paper sections 1.2 and 4.2).
//
//   step 1 (far)  rings:   concentric ellipses of the black ring, sub-pixel, perspective-corrected
//                          centre, coarse range and bearing; works where the frame is too small
//   step 2 (near) frame:   sub-pixel edge points of the square frame's 4 sides, robust line fits,
//                          corners as line intersections, P1..P4 from the ring's orientation notch
//   step 3        pose:    both planar-ambiguity branches (pose stage), the branch chosen by the
//                          rings' edges, flagged where it cannot be told
//   step 4 (read) decode:  QR modules sampled through the frame homography, decoded with zxing-cpp
//                          (and the raw region), payload parsed strictly
//
// Images are 8-bit grey (CV_8UC1) or BGR (CV_8UC3, converted to grey). Pixel convention: OpenCV's
// (pixel centres at integer coordinates), as the camera stage. docs/detect.md explains the design.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"
#include "qrlandmark/pose.hpp"

namespace qrl::detect {

struct Options {
  marker::Geometry geometry;        // the printed landmark (scale!)
  // step 1
  double min_ring_radius_px = 2.5;  // smallest outer ring radius searched (px)
  // Largest outer ring radius searched (px; 0 = no limit). With min_ring_radius_px, a tracker that
  // knows the ring's size from the last pose narrows the search: pyramid levels whose ring sizes lie
  // wholly outside [min, max] are skipped.
  double max_ring_radius_px = 0.0;
  double ring_ratio_tolerance = 0.07;  // |measured inner/outer radius ratio - standard| / standard
  // A candidate whose outer edge is found at under 75% of its samples (but at least half) is tried
  // once more about the ellipse fitted to the points found: over clutter a far ring's coarse ellipse
  // is often a few pixels off, and its outer edge partly outside the search window. In the detector
  // sweep (seeds 2, 3, 5) 9-10 more of 7000 landmark images found, none lost, no false detection
  // more; costs 4-13% (0.5-0.9 ms) on a 640x480 frame over clutter with noise 4, where many clutter
  // candidates find half their edge in noise, and nothing measurable on a sharp one (docs/detect.md,
  // "A second try about the edge found").
  bool recentre_rings = true;
  // A candidate whose outer edge fails (too few points, not an ellipse, or the fitted ring fails the
  // band tests) is tried once more about the ellipse fitted to the ring's own profile on rays from
  // its centre: a rising step with the falling step of the ring's inner edge at the standard's ratio.
  // Off-axis over clutter the coarse ellipses are often far too wide across the minor axis (docs/
  // detect.md, "A try about the ring's profile"); in the detector sweep (seeds 2, 3, 5) 36-40 more of
  // 7000 landmark images found (one frame lost), no false detection more; costs 1-8% (0.1-0.7 ms)
  // on a 640x480 frame over clutter with noise 4, nothing measurable on a sharp one.
  bool ring_profile_retry = true;
  // A candidate whose outer edge, measured again in a window reaching 0.35 of its radius outside the
  // fitted ellipse, swings 4 times about it by more than 0.08 of the radius is a square border's (an
  // AprilTag's, blurred: the fit's narrow window took only the sides' points, the corners lie
  // outside it) and is rejected (docs/detect.md, "A square border's corners"). In the detector sweep
  // (seeds 2, 3, 5) 7 of our 8 detections in the 3 x 7000 AprilTag images were such borders.
  bool reject_square_borders = true;
  // Level 0 also gives candidates from the ring as thin dark arcs (a black-hat of the smoothed image,
  // thresholded): off-axis over clutter far away the ring, a pixel or two across its minor axis,
  // merges at every threshold with the frame inside it and the clutter outside, and no contour is
  // its own; the black-hat keeps the thin ring apart from broad dark clutter (docs/detect.md,
  // "Thin dark arcs"). In the detector sweep (seeds 2, 3, 5) 8 / 12 / 14 more of 7000 landmark images
  // found, none lost, no false detection more; costs about 0.4-0.5 ms (5%) a landmark image.
  bool ring_arcs = true;
  // step 2
  // A frame whose fitted corners' unforeshortened side (the longer pair of opposite sides' mean) is
  // under min_frame_side_px is reported only where its pose is within max_frontal_tilt of frontal
  // (the angle between the landmark's normal and the line of sight), down to
  // min_frontal_frame_side_px; elsewhere the landmark stops at the rings. Under 8 px the pose's
  // branch cannot be told from the image, and it only does not matter where the two branches, each
  // the other's mirror about the line of sight, lie within twice the tilt of each other
  // (docs/detect.md, "Step 2, near: the frame").
  double min_frame_side_px = 8.0;
  double min_frontal_frame_side_px = 6.0;
  double max_frontal_tilt = 10.0 * M_PI / 180;  // rad
  // A ring fully in view whose semi-minor axis is at least this (px) and whose frame is not found is
  // not reported (0: every ring is, with or without its frame). At that size the frame is always
  // found on a landmark (the detector sweep, seeds 2, 3 and 5: none of the 5300 rings found with a
  // foreshortened radius of 14-40 px stopped at the rings), while the black square border of an
  // AprilTag, rounded into an ellipse by blur, passes every test of the ring stage, and so does a
  // QR finder pattern seen close (docs/detect.md, "A ring without its frame").
  double max_frameless_ring_px = 16.0;
  double min_notch_contrast = 0.12; // orientation notch: (notch - ring) / (paper - ink) at least
  // Close up, where the ring runs out of view (under about 0.55 m with the paper's camera): frames
  // found by their own outline, with a side of at least close_up_min_side_px, labelled by the code's
  // read (docs/detect.md, "Close up"). Only a frame whose code reads is reported.
  bool close_up = true;
  double close_up_min_side_px = 150.0;
  // step 3
  double corner_sigma_px = 0.0;     // corner noise for the covariance; 0 = from the line-fit residuals
  // step 4
  bool decode = true;
  // When the QR modules are under 3 px and sampling them one by one fails: solve for all modules
  // jointly, modelling each pixel as the blurred area average of the modules it covers (blur
  // estimated from the ring's edge). Reads 1.2-1.7x further; costs ~10-30 ms per landmark where it
  // runs (1.3-2.5 m with the paper's camera). A video loop that only needs the pose can turn it off.
  bool joint_read = true;
  // Step 3: refine the pose on the pixels of the printed disc (its known pattern, blurred by a
  // fitted Gaussian) rather than on edge points, where these are biased: for rings under 80 px
  // (beyond ~1.5 m with the paper's camera), and nearer where the blur reaches across the thinnest
  // band or the disc runs out of the image; under 40 px (~3 m) both branches, and that fit chooses
  // the branch (docs/detect.md, "photometric pose"). Costs 1-6 ms a landmark where it runs.
  bool photometric_pose = true;
  // The most pixels that fit uses (those nearest the pattern's edges, or a fixed sample of them):
  // above 1200 it converges on 1200 and then takes one step on all. 4800 against 1200: the median
  // rotation error 10-50% lower from 0.5 to 4 m in the detector sweep; BM_Detect at 3 m 1.5 ms
  // (sharp) to 2.6 ms (noise 4) more. A loop that needs the speed more can set 1200.
  int photometric_max_pixels = 4800;
  // Far away (rings under 20 px, ~6.5 m with the paper's camera), where the two branches' fits
  // leave the branch open, each is started once more from the other's, mirrored about the line of
  // sight: the edge fit's poses from a frame of a few pixels can start a branch too far off for its
  // iterations, and the wrong branch then wins. Wrong branch at yaw >= 15 deg in the detector
  // sweep 21 -> 15 of 3832 poses (seed 2; seeds 3, 4: 33 -> 28, 30 -> 29; docs/results.md, session
  // 18), at 2-3 ms where it runs.
  bool photometric_mirror_starts = true;
  // Where the image is sharp (the ring's blur estimate under 0.3 px), the fit models each pixel as
  // its square blurred rather than as a Gaussian of the same variance: the square's ramp is up to 6%
  // of the contrast off the Gaussian's. Rotation error beyond 8 m in the sharp series of the
  // detector sweep 0.11 -> 0.06 deg at yaw >= 15 (seeds 2-4), wrong branches there 15 -> 1; the
  // photometric pose of a sharp frame costs 1.5 ms more (docs/results.md, session 20).
  bool photometric_pixel_box = true;
  // debugging
  bool keep_rejected = false;       // fill Detections::rejected
  std::string validate() const;     // empty when valid, else names the bad field
};

enum class Stage { Rings, Frame, Decoded };
const char* to_string(Stage stage);

struct Ellipse {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // px (distorted image)
  double semi_major = 0, semi_minor = 0;             // px
  double angle = 0;                                  // rad, of the major axis from +u
  double fit_rms_px = 0;                             // edge points' distance to the ellipse
  int points = 0;
};

struct Landmark {
  Stage stage = Stage::Rings;
  // step 1
  Eigen::Vector2d ring_center_px = Eigen::Vector2d::Zero();  // image of the rings' centre
  Ellipse outer, inner;                                      // the ring's two edges
  double range_m = 0;                                        // coarse, from the ring size
  Eigen::Vector3d bearing = Eigen::Vector3d::UnitZ();        // unit ray to the centre (optical frame)
  // step 2
  std::array<Eigen::Vector2d, 4> corners_px{};  // P1..P4, distorted image pixels
  double notch_contrast = 0;
  double line_fit_rms_px = 0;
  // step 3
  std::optional<pose::PoseEstimate> pose;  // best = the chosen branch
  bool ambiguous = false;
  double ring_rms_best_px = 0, ring_rms_alternative_px = 0;  // ring edges against each branch
  bool photometric = false;  // the pose (and branch) comes from the photometric refinement
  // step 4
  std::string payload_text;                // decoded text (empty if not decoded)
  std::optional<payload::Payload> fields;  // parsed payload
  std::string read_error;                  // why reading failed, or the payload's parse error
  int qr_version = 0;
};

struct Rejected {
  Eigen::Vector2d where = Eigen::Vector2d::Zero();
  std::string reason;
};

struct Timing {  // milliseconds per step
  double prepare = 0, rings = 0, frame = 0, pose = 0, read = 0, total = 0;
};

struct Detections {
  std::vector<Landmark> landmarks;
  std::vector<Rejected> rejected;  // only with Options::keep_rejected
  Timing timing;
};

// Finds every landmark in `image` (one driver calling the steps in order). Throws qrl::Error for an
// empty image, an unsupported type, or a camera whose size does not match the image.
Detections detect(const cv::Mat& image, const camera::Camera& camera, const Options& options = {});

// Draws the rings, the labelled corners, the axes and the decoded text on a BGR copy of `image`.
cv::Mat annotate(const cv::Mat& image, const camera::Camera& camera, const Detections& detections,
                 const Options& options = {});

// ---------------------------------------------------------------- temporal filter (video input)
// For a sequence of frames of one landmark (docs/video.md). Per frame:
//   1. branch: when the frame cannot tell the two planar-ambiguity branches apart (the other branch's
//      posterior probability, PoseEstimate::alternative_probability, is at least
//      prior_min_alternative_probability), the branch whose rotation is nearer the predicted pose is
//      taken; when the image is sure of the other branch than the track's in switch_frames frames in a
//      row, the track restarts at the image's choice (before that the prior's branch is taken: the
//      detector's branch evidence is overconfident at range, docs/video.md);
//   2. gate: a measurement further from the prediction than the gates starts a new track at it;
//   3. smoothing: an alpha-beta (constant-velocity) filter on the 6-vector of the pose stage's
//      perturbation (dt, dtheta in the camera frame, R = Exp(dtheta) R_pred):
//        predict  t- = t + v_t dt,  R- = Exp(v_w dt) R
//        residual r  = (t_meas - t-, Log(R_meas R-^T))
//        update   x  = x- (+) alpha r,  v += (beta / dt) r
//      alpha = 1, beta = 0 passes the measurement through (branch choice only).
struct TemporalOptions {
  double alpha = 0.3;                         // position gain, (0, 1]
  double beta = 0.02;                         // velocity gain, [0, 1)
  double gate_translation_m = 0.15;           // |t_meas - t-| beyond this starts a new track (m)
  double gate_rotation_rad = 0.35;            // angle of R_meas R-^T beyond this starts a new track (rad)
  double prior_min_alternative_probability = 1e-3;  // the prior decides the branch from this up, [0, 0.5]
  int switch_frames = 4;                      // consecutive sure contradictions that switch the branch
  int max_missed_frames = 15;                 // frames without a pose before the track is dropped
  std::string validate() const;               // empty when valid, else names the bad field
};

struct TemporalEstimate {
  Eigen::Isometry3d cam_T_landmark = Eigen::Isometry3d::Identity();  // smoothed
  Eigen::Isometry3d measured = Eigen::Isometry3d::Identity();        // the branch taken this frame
  bool took_alternative = false;  // the prior chose the detector's alternative branch
  bool new_track = false;         // the track (re)started on this frame: first, after a gap or a gate
  int track_frames = 0;           // frames in the current track, this one included
};

class TemporalFilter {
 public:
  // Throws qrl::Error when the options are invalid (names the field).
  explicit TemporalFilter(const TemporalOptions& options = {});
  // One frame, dt_s seconds after the previous one (> 0). A failed or absent estimate is a missed
  // frame: returns nullopt (and drops the track after max_missed_frames). Throws for dt_s <= 0.
  std::optional<TemporalEstimate> update(const pose::PoseEstimate* estimate, double dt_s);
  // The landmark's pose (none at the Rings stage: a missed frame).
  std::optional<TemporalEstimate> update(const Landmark& landmark, double dt_s);
  void reset();
  bool tracking() const { return tracking_; }
  const TemporalOptions& options() const { return options_; }

 private:
  TemporalOptions options_;
  bool tracking_ = false;
  Eigen::Isometry3d pose_ = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 1> velocity_ = Eigen::Matrix<double, 6, 1>::Zero();  // (m/s, rad/s)
  int missed_ = 0, frames_ = 0, contradictions_ = 0;
};

}  // namespace qrl::detect

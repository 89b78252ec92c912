// Internals of the imaging stage shared between its source files.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>

#include "qrlandmark/imaging.hpp"

namespace qrl::imaging::detail {

// splitmix64: decorrelates user seeds into independent streams.
std::uint64_t mix(std::uint64_t x);

// Correlated multi-jittered sample positions (Kensler 2013) in [0, 1)^2: s x s points, one per cell
// of the s x s grid and, as an n-rooks pattern, one per row and column of the s^2 x s^2 grid (so an
// edge aligned with the pixel grid is resolved to 1/s^2). `variant` picks one of kPatternVariants
// scrambles; patterns are cached, so the returned span stays valid for the program's lifetime.
inline constexpr int kPatternVariants = 16;
std::span<const Eigen::Vector2f> cmj_pattern(int s, int variant);

// Post-processing of the float image (levels 0..255, 1 or 3 channels) in place: the scene's light
// and the optics (illumination gradient, defocus, motion blur, vignette, gain), then the sensor's
// noise.
// `blur_region`: the part of the image that the defocus and motion blurs can change; outside it the
// image is one flat level before them (a flat background around the landmarks), which a blur
// leaves as it is. Empty = the whole image.
cv::Mat linear_blur_kernel(double length_px, double angle_rad);
void apply_optics(cv::Mat& image, const camera::Camera& camera, const RenderOptions& options,
                  const cv::Rect& blur_region = {});
void apply_sensor(cv::Mat& image, const RenderOptions& options);
cv::Mat to_8bit(const cv::Mat& image, double gamma);
cv::Mat jpeg_round_trip(const cv::Mat& image8, int quality);

}  // namespace qrl::imaging::detail

// RenderOptions::validate: the first invalid option, named with its value and valid range.
#include <cmath>
#include <sstream>

#include "qrlandmark/imaging.hpp"

namespace qrl::imaging {
namespace {

std::string bad(const char* field, double value, const char* range) {
  std::ostringstream s;
  s << "option " << field << " = " << value << " is out of range (" << range << ")";
  return s.str();
}

bool finite_in(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

}  // namespace

std::string RenderOptions::validate() const {
  if (!finite_in(ink_level, 0, 255)) return bad("ink_level", ink_level, "0..255 grey levels");
  if (!finite_in(paper_level, 0, 255)) return bad("paper_level", paper_level, "0..255 grey levels");
  if (!finite_in(background_level, 0, 255))
    return bad("background_level", background_level, "0..255 grey levels");
  if (background == Background::Image) {
    if (background_image.empty()) return "option background_image is empty although background = Image";
    if (background_image.depth() != CV_8U ||
        (background_image.channels() != 1 && background_image.channels() != 3)) {
      return "option background_image must be 8-bit grey or BGR";
    }
  }
  if (clutter_shapes < 0 || clutter_shapes > 100000)
    return bad("clutter_shapes", clutter_shapes, "0..100000");
  if (min_samples_per_axis < 2 || min_samples_per_axis > 64) {
    return bad("min_samples_per_axis", min_samples_per_axis, "2..64");
  }
  if (max_samples_per_axis < min_samples_per_axis || max_samples_per_axis > 64) {
    return bad("max_samples_per_axis", max_samples_per_axis, "min_samples_per_axis..64");
  }
  if (!finite_in(defocus_sigma_px, 0, 100)) return bad("defocus_sigma_px", defocus_sigma_px, "0..100 px");
  if (!finite_in(motion_blur_px, 0, 500)) return bad("motion_blur_px", motion_blur_px, "0..500 px");
  if (optics_supersampling < 1 || optics_supersampling > 8) {
    return bad("optics_supersampling", optics_supersampling, "1..8");
  }
  if (!std::isfinite(motion_blur_angle_rad))
    return bad("motion_blur_angle_rad", motion_blur_angle_rad, "finite");
  if (!camera_velocity_mps.allFinite()) return "option camera_velocity_mps is not finite";
  if (!camera_angular_velocity_radps.allFinite()) return "option camera_angular_velocity_radps is not finite";
  if (!finite_in(exposure_s, 0, 10)) return bad("exposure_s", exposure_s, "0..10 s");
  if (motion_samples < 1 || motion_samples > 256) return bad("motion_samples", motion_samples, "1..256");
  if (!illumination_gradient.allFinite() ||
      std::abs(illumination_gradient.x()) + std::abs(illumination_gradient.y()) >= 2.0) {
    return "option illumination_gradient must be finite with |gx| + |gy| < 2 (the light stays positive)";
  }
  if (!finite_in(vignette, 0, 0.99)) return bad("vignette", vignette, "0..0.99");
  if (!(exposure_gain > 0) || !std::isfinite(exposure_gain) || exposure_gain > 100) {
    return bad("exposure_gain", exposure_gain, "> 0 and <= 100");
  }
  if (!finite_in(noise_sigma, 0, 255)) return bad("noise_sigma", noise_sigma, "0..255 grey levels");
  if (!finite_in(shot_noise, 0, 255)) return bad("shot_noise", shot_noise, "0..255 grey levels");
  if (!(gamma > 0) || !std::isfinite(gamma) || gamma > 10) return bad("gamma", gamma, "> 0 and <= 10");
  if (jpeg_quality < 0 || jpeg_quality > 100) return bad("jpeg_quality", jpeg_quality, "0 = off, 1..100");
  return {};
}

}  // namespace qrl::imaging

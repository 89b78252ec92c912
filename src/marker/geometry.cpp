// The standard's geometry: corners and consistency checks.
#include <cmath>
#include <cstdio>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

std::string mm(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f mm", metres * 1000.0);
  return buf;
}

}  // namespace

std::array<Eigen::Vector3d, 4> Geometry::corners() const {
  const double h = side() / 2.0;
  // P1 bottom-right, P2 bottom-left, P3 top-left, P4 top-right (x up, y left).
  return {Eigen::Vector3d(-h, -h, 0), Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0),
          Eigen::Vector3d(h, -h, 0)};
}

std::string Geometry::validate() const {
  if (!std::isfinite(scale) || scale <= 0) return "scale must be > 0 (got " + std::to_string(scale) + ")";
  const std::pair<const char*, double> lengths[] = {{"frame_side", frame_side},
                                                    {"frame_stroke", frame_stroke},
                                                    {"qr_side", qr_side},
                                                    {"ring_inner_radius", ring_inner_radius},
                                                    {"ring_outer_radius", ring_outer_radius},
                                                    {"notch_outer_radius", notch_outer_radius}};
  for (const auto& [name, v] : lengths) {
    if (!std::isfinite(v) || v <= 0) return std::string(name) + " must be > 0 (got " + mm(v) + ")";
  }
  if (!std::isfinite(margin) || margin < 0) return "margin must be >= 0 (got " + mm(margin) + ")";
  const double inner = frame_side - 2 * frame_stroke;
  if (inner <= 0) {
    return "frame_stroke " + mm(frame_stroke) + " leaves no inside in a frame of side " + mm(frame_side);
  }
  if (qr_side >= inner) {
    return "QR symbol (qr_side " + mm(qr_side) + ") does not fit inside the frame (inner side " + mm(inner) +
           "): no quiet zone";
  }
  const double corner_radius = frame_side / std::sqrt(2.0);
  if (corner_radius >= ring_inner_radius) {
    return "frame corners (at radius " + mm(corner_radius) + ") touch the ring (ring_inner_radius " +
           mm(ring_inner_radius) + ")";
  }
  if (ring_outer_radius <= ring_inner_radius) {
    return "ring_outer_radius " + mm(ring_outer_radius) + " must exceed ring_inner_radius " +
           mm(ring_inner_radius);
  }
  if (notch_outer_radius <= ring_inner_radius || notch_outer_radius >= ring_outer_radius) {
    return "notch_outer_radius " + mm(notch_outer_radius) + " must lie inside the ring (" +
           mm(ring_inner_radius) + " .. " + mm(ring_outer_radius) + ")";
  }
  if (!std::isfinite(notch_half_angle) || notch_half_angle <= 0 || notch_half_angle >= kPi / 4) {
    return "notch_half_angle must be in (0, 45) deg (got " + std::to_string(rad2deg(notch_half_angle)) +
           " deg)";
  }
  return {};
}

}  // namespace qrl::marker

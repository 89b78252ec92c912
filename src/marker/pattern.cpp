// The analytic landmark pattern (the single source of truth for every output and the renderer).
#include <cmath>
#include <cstdio>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {

Pattern::Pattern(std::string_view payload_text, const Geometry& geometry, Rgb ring_colour)
    : text_(payload_text), geometry_(geometry), ring_colour_(ring_colour) {
  if (std::string why = geometry_.validate(); !why.empty()) throw Error("invalid landmark geometry: " + why);
  qr_ = encode_qr(text_);
  const Geometry& g = geometry_;
  auto sq = [](double v) { return v * v; };
  k_.extent2 = sq(g.extent_radius());
  k_.ring_in2 = sq(g.s(g.ring_inner_radius));
  k_.ring_out2 = sq(g.s(g.ring_outer_radius));
  k_.notch2 = sq(g.s(g.notch_outer_radius));
  k_.tan_notch = std::tan(g.notch_half_angle);
  k_.half_side = g.side() / 2;
  k_.half_inner = g.s(g.frame_side - 2 * g.frame_stroke) / 2;
  k_.half_qr = g.s(g.qr_side) / 2;
  k_.module = g.s(g.qr_side) / qr_.size;
  k_.inv_module = qr_.size / g.s(g.qr_side);
}

PngGrid png_grid(const Geometry& geometry, double dpi) {
  if (!std::isfinite(dpi) || dpi < 10 || dpi > 2400) {
    throw UsageError("PNG resolution must be within 10 .. 2400 dpi (got " + std::to_string(dpi) + ")");
  }
  PngGrid grid;
  grid.pitch = 0.0254 / dpi;
  // Smallest odd size whose outer pixel edges, at +-(c + 1/2) pitch, reach the paper disc.
  const int c = static_cast<int>(std::ceil(geometry.extent_radius() / grid.pitch - 0.5 - 1e-9));
  grid.size = 2 * c + 1;
  return grid;
}

}  // namespace qrl::marker

#include "draw.hpp"

#include <algorithm>
#include <cmath>

#include "qrlandmark/common.hpp"

namespace qrl::marker::detail {

void check(cairo_surface_t* surface, const std::string& what) {
  const cairo_status_t st = cairo_surface_status(surface);
  if (st != CAIRO_STATUS_SUCCESS) throw Error(what + ": cairo: " + cairo_status_to_string(st));
}

void check(cairo_t* cr, const std::string& what) {
  const cairo_status_t st = cairo_status(cr);
  if (st != CAIRO_STATUS_SUCCESS) throw Error(what + ": cairo: " + cairo_status_to_string(st));
}

std::string printable(std::string_view text) {
  std::string out(text);
  for (char& c : out) {
    if (c < 0x20 || c > 0x7e) c = '?';
  }
  return out;
}

void draw_landmark(cairo_t* cr, const Pattern& pattern) {
  const Geometry& g = pattern.geometry();
  cairo_save(cr);
  cairo_set_antialias(cr, CAIRO_ANTIALIAS_DEFAULT);
  // Arcs become Bezier curves (vectors) or chords (raster) within the tolerance, in device units.
  // cairo's default, 0.1, is 0.1 mm in our SVG and would shave up to 25 grey levels off the circles'
  // edge pixels in a PNG: keep within 1 micrometre and 0.005 device units.
  double dx = 1e-6, dy = 0;
  cairo_user_to_device_distance(cr, &dx, &dy);
  cairo_set_tolerance(cr, std::min(0.005, std::hypot(dx, dy)));

  // Paper disc: white even where the sheet is not (a screen, a coloured backing).
  cairo_new_path(cr);
  cairo_arc(cr, 0, 0, g.extent_radius(), 0, 2 * kPi);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_fill(cr);

  // Ring with the notch as one even-odd path: the outer circle, then the inner contour, which runs
  // at ring_inner_radius the long way round and at notch_outer_radius across the notch. "Up" on the
  // print is the angle -pi/2 in cairo's y-down user space.
  const double r_out = g.s(g.ring_outer_radius), r_in = g.s(g.ring_inner_radius);
  const double r_notch = g.s(g.notch_outer_radius), a = g.notch_half_angle;
  const double up = -kPi / 2;
  cairo_new_path(cr);
  cairo_arc(cr, 0, 0, r_out, 0, 2 * kPi);
  cairo_close_path(cr);
  cairo_new_sub_path(cr);
  cairo_arc(cr, 0, 0, r_in, up + a, up - a + 2 * kPi);
  cairo_arc(cr, 0, 0, r_notch, up - a + 2 * kPi, up + a + 2 * kPi);  // cairo adds the radial line
  cairo_close_path(cr);                                              // and the other radial line
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  const Rgb c = pattern.ring_colour();
  cairo_set_source_rgb(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0);
  cairo_fill(cr);

  // Square frame: outer square minus inner square.
  const double h = g.side() / 2, hi = g.s(g.frame_side - 2 * g.frame_stroke) / 2;
  cairo_new_path(cr);
  cairo_rectangle(cr, -h, -h, 2 * h, 2 * h);
  cairo_rectangle(cr, -hi, -hi, 2 * hi, 2 * hi);
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_fill(cr);

  // QR modules: one rectangle per horizontal run of dark modules, all in one path filled once with
  // the non-zero rule (the union), so that abutting runs show no seams in any viewer.
  const QrSymbol& qr = pattern.qr();
  const double hq = g.s(g.qr_side) / 2, m = pattern.module_size();
  auto pos = [&](int k) { return -hq + k * m; };  // same expression for both sides of every run
  cairo_new_path(cr);
  for (int row = 0; row < qr.size; ++row) {
    for (int col = 0; col < qr.size;) {
      if (!qr.at(row, col)) {
        ++col;
        continue;
      }
      int end = col;
      while (end < qr.size && qr.at(row, end)) ++end;
      cairo_rectangle(cr, pos(col), pos(row), pos(end) - pos(col), pos(row + 1) - pos(row));
      col = end;
    }
  }
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
  cairo_fill(cr);

  cairo_restore(cr);
  check(cr, "drawing the landmark");
}

}  // namespace qrl::marker::detail

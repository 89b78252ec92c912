// SVG writer: true scale in millimetres.
#include <cairo-svg.h>

#include "draw.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::marker {

void write_svg(const Pattern& pattern, const std::filesystem::path& path) {
  const double side_mm = 2 * pattern.geometry().extent_radius() * 1000;
  write_file_atomic_with(path, [&](const std::filesystem::path& tmp) {
    // cairo 1.16 writes the creation size with the declared unit as it is (no conversion from points):
    // so the size is given in mm, and user space is 1 mm per unit (viewBox = 0 0 side side).
    detail::Surface surface(cairo_svg_surface_create(tmp.c_str(), side_mm, side_mm));
    detail::check(surface.get(), "SVG surface");
    cairo_svg_surface_restrict_to_version(surface.get(), CAIRO_SVG_VERSION_1_1);
    cairo_svg_surface_set_document_unit(surface.get(), CAIRO_SVG_UNIT_MM);
    {
      detail::Context cr(cairo_create(surface.get()));
      cairo_translate(cr.get(), side_mm / 2, side_mm / 2);
      cairo_scale(cr.get(), 1000, 1000);  // metres -> mm
      detail::draw_landmark(cr.get(), pattern);
      cairo_show_page(cr.get());
      detail::check(cr.get(), "SVG drawing");
    }
    cairo_surface_finish(surface.get());
    detail::check(surface.get(), "SVG output");
  });
}

}  // namespace qrl::marker

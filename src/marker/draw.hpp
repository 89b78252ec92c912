// Internal: the landmark drawn with cairo, shared by the PDF, SVG and PNG writers so that all three
// draw exactly the shapes that Pattern::ink describes.
#pragma once

#include <cairo.h>

#include <memory>
#include <string>

#include "qrlandmark/marker.hpp"

namespace qrl::marker::detail {

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* cr) const { cairo_destroy(cr); }
};
using Surface = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using Context = std::unique_ptr<cairo_t, ContextDeleter>;

// Throws qrl::Error naming `what` when the surface or context is in an error state.
void check(cairo_surface_t* surface, const std::string& what);
void check(cairo_t* cr, const std::string& what);

// Draws paper disc, ring with notch, frame and QR modules. User space on entry: print coordinates in
// metres, origin at the landmark centre, x to the right, y down (cairo's convention). In {o} terms a
// user point (u, v) is o = (-v, -u).
void draw_landmark(cairo_t* cr, const Pattern& pattern);

// Printable ASCII only (anything else becomes '?'), so that cairo's UTF-8 text API never fails.
std::string printable(std::string_view text);

}  // namespace qrl::marker::detail

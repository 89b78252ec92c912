// PDF writer: the landmark at true physical scale on a chosen paper, with a caption and a 10 cm bar.
#include <cairo-pdf.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "draw.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::marker {
namespace {

constexpr double kPtPerMm = 72.0 / 25.4;
constexpr double kPageMargin = 6.0;   // mm kept free at the sheet's edges (printers' unprintable border)
constexpr double kGap = 4.0;          // mm between the paper disc and the caption
constexpr double kBarLength = 100.0;  // mm: the printer check

template <class... Args>
std::string fmt(const char* format, Args... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, args...);
  return buf;
}

struct Rect {
  double x = 0, y = 0, w = 0, h = 0;  // mm, y down from the sheet's top-left
};

enum class Font { Title, Sans, Mono };

struct Line {
  Font font;
  std::string text;
};

// One band of the caption: paragraphs of text, word-wrapped (monospace ones wrapped by character,
// spaces kept: the payload's padding is part of it), optionally followed by the scale bar.
class Band {
 public:
  void add(Font font, std::string text) { paragraphs_.push_back({font, detail::printable(text)}); }
  void add_scale_bar() { bar_ = true; }

  // Height needed at font factor `f` when wrapped to `width` mm (and the lines, for drawing).
  double layout(cairo_t* cr, double width, double f, std::vector<Line>* lines_out) const {
    std::vector<Line> lines;
    for (const Line& p : paragraphs_) {
      select(cr, p.font, f);
      for (std::string& l : wrap(cr, p.text, width, p.font == Font::Mono))
        lines.push_back({p.font, std::move(l)});
    }
    double h = 0;
    for (const Line& l : lines) h += line_height(l.font, f);
    if (bar_) h += vertical_bar(width) ? kBarLength + 6 : 9;
    if (lines_out) *lines_out = std::move(lines);
    return h;
  }

  void draw(cairo_t* cr, const Rect& r, double f) const {
    std::vector<Line> lines;
    layout(cr, r.w, f, &lines);
    double y = r.y;
    cairo_set_source_rgb(cr, 0, 0, 0);
    for (const Line& l : lines) {
      select(cr, l.font, f);
      cairo_font_extents_t fe;
      cairo_font_extents(cr, &fe);
      cairo_move_to(cr, r.x, y + fe.ascent);
      cairo_show_text(cr, l.text.c_str());
      y += line_height(l.font, f);
    }
    if (bar_) draw_bar(cr, r.x, y + 1.5, vertical_bar(r.w));
  }

 private:
  static bool vertical_bar(double width) { return width < kBarLength + 8; }

  static double size_mm(Font font, double f) {
    const double pt = font == Font::Title ? 9.5 : font == Font::Mono ? 7.5 : 8.0;
    return pt / kPtPerMm * f;
  }
  static double line_height(Font font, double f) { return size_mm(font, f) * 1.3; }

  static void select(cairo_t* cr, Font font, double f) {
    cairo_select_font_face(cr, font == Font::Mono ? "DejaVu Sans Mono" : "DejaVu Sans",
                           CAIRO_FONT_SLANT_NORMAL,
                           font == Font::Title ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size_mm(font, f));
  }

  static double advance(cairo_t* cr, const std::string& s) {
    cairo_text_extents_t te;
    cairo_text_extents(cr, s.c_str(), &te);
    return te.x_advance;
  }

  static std::vector<std::string> wrap(cairo_t* cr, const std::string& text, double width, bool by_char) {
    std::vector<std::string> lines;
    std::string line;
    auto flush = [&] {
      if (!line.empty()) lines.push_back(line);
      line.clear();
    };
    if (by_char) {
      for (char c : text) {
        if (!line.empty() && advance(cr, line + c) > width) flush();
        line += c;
      }
      flush();
      return lines;
    }
    std::size_t i = 0;
    while (i < text.size()) {
      const std::size_t j = std::min(text.find(' ', i), text.size());
      std::string word = text.substr(i, j - i);
      i = j + 1;
      const std::string candidate = line.empty() ? word : line + " " + word;
      if (advance(cr, candidate) <= width) {
        line = candidate;
        continue;
      }
      flush();
      while (advance(cr, word) > width && word.size() > 1) {  // a word wider than the band: cut it
        std::size_t n = word.size() - 1;
        while (n > 1 && advance(cr, word.substr(0, n)) > width) --n;
        lines.push_back(word.substr(0, n));
        word.erase(0, n);
      }
      line = word;
    }
    flush();
    return lines;
  }

  // The 10 cm bar: its outer ends are exactly 100 mm apart; a tick every centimetre.
  static void draw_bar(cairo_t* cr, double x0, double y0, bool vertical) {
    const double thick = 0.35, tick = 0.25;
    cairo_save(cr);
    cairo_translate(cr, x0, y0);
    if (vertical) {  // along +y, ticks to the right
      cairo_translate(cr, 0, kBarLength);
      cairo_rotate(cr, -kPi / 2);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_new_path(cr);
    cairo_rectangle(cr, 0, 0, kBarLength, thick);
    for (int k = 0; k <= 10; ++k) {
      const double len = (k % 5 == 0) ? 3.0 : 2.0;
      const double x = std::clamp(10.0 * k - tick / 2, 0.0, kBarLength - tick);
      cairo_rectangle(cr, x, thick, tick, len);
    }
    cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
    cairo_fill(cr);
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, 2.4);
    const char* labels[] = {"0", "5", "10 cm"};
    for (int k = 0; k < 3; ++k) {
      const double x = 50.0 * k;
      cairo_text_extents_t te;
      cairo_text_extents(cr, labels[k], &te);
      cairo_move_to(cr, k == 0 ? x : (k == 1 ? x - te.x_advance / 2 : x - te.x_advance), thick + 3.0 + 2.6);
      cairo_show_text(cr, labels[k]);
    }
    cairo_restore(cr);
  }

  std::vector<Line> paragraphs_;
  bool bar_ = false;
};

struct Caption {
  Band top, bottom;  // top/left band: the standard and the bar; bottom/right band: the payload
  Rect top_rect, bottom_rect;
  double factor = 1;
};

Caption make_caption(const Pattern& pattern, const Paper& paper) {
  const Geometry& g = pattern.geometry();
  Caption cap;
  cap.top.add(Font::Title, std::string(kStandardName));
  cap.top.add(Font::Sans,
              fmt("Scale %g: frame %.1f mm (outer side), QR code %.1f mm, ring diameters %.1f / "
                  "%.1f mm, paper disc %.1f mm.",
                  g.scale, g.side() * 1000, g.s(g.qr_side) * 1000, 2000 * g.s(g.ring_inner_radius),
                  2000 * g.s(g.ring_outer_radius), 2000 * g.extent_radius()));
  cap.top.add(Font::Sans, "Print at 100 % (no \"fit to page\"); check that this bar measures exactly 10 cm:");
  cap.top.add_scale_bar();

  const std::vector<std::string> desc = describe_payload(pattern.payload_text());
  cap.bottom.add(Font::Sans, desc.front());
  if (desc.size() > 1) {
    std::string rest;
    for (std::size_t i = 1; i < desc.size(); ++i) rest += (i > 1 ? "; " : "") + desc[i];
    cap.bottom.add(Font::Sans, rest + ".");
  }
  const QrSymbol& qr = pattern.qr();
  cap.bottom.add(Font::Sans, fmt("QR version %d-M, %d x %d modules of %.2f mm, quiet zone %.1f modules; ring "
                                 "colour %s; paper %s. Payload text (%zu bytes):",
                                 qr.version, qr.size, qr.size, pattern.module_size() * 1000,
                                 pattern.quiet_zone_modules(), to_string(pattern.ring_colour()).c_str(),
                                 paper.name.c_str(), pattern.payload_text().size()));
  cap.bottom.add(Font::Mono, pattern.payload_text());

  const double W = paper.width * 1000, H = paper.height * 1000, R = g.extent_radius() * 1000;
  if (H - 2 * R >= W - 2 * R) {
    const double band = (H - 2 * R) / 2 - kGap - kPageMargin;
    cap.top_rect = {kPageMargin, kPageMargin, W - 2 * kPageMargin, band};
    cap.bottom_rect = {kPageMargin, H / 2 + R + kGap, W - 2 * kPageMargin, band};
  } else {
    const double band = (W - 2 * R) / 2 - kGap - kPageMargin;
    cap.top_rect = {kPageMargin, kPageMargin, band, H - 2 * kPageMargin};
    cap.bottom_rect = {W / 2 + R + kGap, kPageMargin, band, H - 2 * kPageMargin};
  }
  return cap;
}

// Shrinks the caption's fonts until both bands fit; refuses below 60 % (unreadable).
void fit_caption(Caption& cap, const Paper& paper) {
  detail::Surface surface(cairo_image_surface_create(CAIRO_FORMAT_A8, 1, 1));
  detail::Context cr(cairo_create(surface.get()));
  double need_top = 0, need_bottom = 0;
  for (double f = 1.0; f > 0.59; f -= 0.05) {
    need_top = cap.top.layout(cr.get(), std::max(cap.top_rect.w, 1.0), f, nullptr);
    need_bottom = cap.bottom.layout(cr.get(), std::max(cap.bottom_rect.w, 1.0), f, nullptr);
    if (need_top <= cap.top_rect.h && need_bottom <= cap.bottom_rect.h && cap.top_rect.w > 20) {
      cap.factor = f;
      return;
    }
  }
  detail::check(cr.get(), "caption layout");
  throw UsageError(
      "the caption does not fit paper " + paper.name + " beside the landmark (" +
      fmt("needs %.0f and %.0f mm, has %.0f mm", need_top, need_bottom, std::max(cap.top_rect.h, 0.0)) +
      "): use a larger paper, portrait orientation, or no caption (--no-caption)");
}

}  // namespace

void write_pdf(const Pattern& pattern, const std::filesystem::path& path, const PrintOptions& options) {
  const Paper paper = parse_paper(options.paper, options.landscape);
  const Geometry& g = pattern.geometry();
  const double disc = 2 * g.extent_radius();
  if (disc > std::min(paper.width, paper.height) * (1 + 1e-9)) {
    std::string msg = fmt("the landmark at scale %g is a %.1f mm paper disc and does not fit paper ", g.scale,
                          disc * 1000) +
                      paper.name + fmt(" (%.1f x %.1f mm)", paper.width * 1000, paper.height * 1000) +
                      ": use --paper A3 at scale 1, or the A4 variant --scale 0.7 (a 207.9 mm disc; the "
                      "detector must then be told the scale)";
    const double fit = std::floor(max_scale_for(paper, g) * 100) / 100;
    if (fit < 0.7) msg += fmt(", or at most --scale %.2f on this paper", fit);
    throw UsageError(msg);
  }
  Caption cap;
  if (options.caption) {
    cap = make_caption(pattern, paper);
    fit_caption(cap, paper);
  }
  const double W = paper.width * 1000, H = paper.height * 1000;
  write_file_atomic_with(path, [&](const std::filesystem::path& tmp) {
    detail::Surface surface(cairo_pdf_surface_create(tmp.c_str(), W * kPtPerMm, H * kPtPerMm));
    detail::check(surface.get(), "PDF surface");
    cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_TITLE,
                                   std::string(kStandardName).c_str());
    cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_SUBJECT,
                                   detail::printable(pattern.payload_text()).c_str());
    cairo_pdf_surface_set_metadata(surface.get(), CAIRO_PDF_METADATA_CREATOR, "qrlandmark generate");
    {
      detail::Context cr(cairo_create(surface.get()));
      cairo_scale(cr.get(), kPtPerMm, kPtPerMm);  // user space: mm from the sheet's top-left
      if (options.caption) {
        cap.top.draw(cr.get(), cap.top_rect, cap.factor);
        cap.bottom.draw(cr.get(), cap.bottom_rect, cap.factor);
      }
      cairo_translate(cr.get(), W / 2, H / 2);
      cairo_scale(cr.get(), 1000, 1000);  // metres
      detail::draw_landmark(cr.get(), pattern);
      cairo_show_page(cr.get());
      detail::check(cr.get(), "PDF drawing");
    }
    cairo_surface_finish(surface.get());
    detail::check(surface.get(), "PDF output");
  });
}

}  // namespace qrl::marker

// PNG writer: cairo renders horizontal strips, libpng streams the rows, so a 600 dpi A3 landmark
// (7017 x 7017 pixels) needs a few MB instead of 200 MB for a full ARGB surface.
#include <png.h>

#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

#include "draw.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::marker {
namespace {

constexpr int kStripRows = 256;
constexpr std::size_t kErrorSize = 256;

// Renders rows on demand, strip by strip, as straight (non-premultiplied) grey+alpha or RGBA.
class StripRenderer {
 public:
  StripRenderer(const Pattern& pattern, const PngGrid& grid, bool grey)
      : pattern_(pattern),
        grid_(grid),
        channels_(grey ? 2 : 4),
        surface_(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, grid.size, kStripRows)),
        row_(static_cast<std::size_t>(grid.size) * static_cast<std::size_t>(channels_)) {
    detail::check(surface_.get(), "PNG strip surface");
  }

  // Never throws: libpng's error handling (longjmp) must not cross C++ frames with destructors.
  const unsigned char* row(int y, char* error) noexcept {
    try {
      if (y < strip_first_ || y >= strip_first_ + kStripRows) render_strip(y);
      convert(y - strip_first_);
      return row_.data();
    } catch (const std::exception& e) {
      std::snprintf(error, kErrorSize, "%s", e.what());
      return nullptr;
    }
  }

 private:
  void render_strip(int first) {
    strip_first_ = first;
    detail::Context cr(cairo_create(surface_.get()));
    cairo_set_operator(cr.get(), CAIRO_OPERATOR_CLEAR);
    cairo_paint(cr.get());
    cairo_set_operator(cr.get(), CAIRO_OPERATOR_OVER);
    // Pixel (i, j) covers device [j, j+1) x [i - first, i - first + 1); its centre is the print point
    // ((j - c) pitch, (i - c) pitch) in cairo's y-down print coordinates.
    const double c = grid_.centre();
    cairo_translate(cr.get(), c + 0.5, c + 0.5 - first);
    cairo_scale(cr.get(), 1 / grid_.pitch, 1 / grid_.pitch);
    detail::draw_landmark(cr.get(), pattern_);
    cairo_surface_flush(surface_.get());
  }

  void convert(int local_row) {
    const unsigned char* base = cairo_image_surface_get_data(surface_.get());
    const int stride = cairo_image_surface_get_stride(surface_.get());
    const auto* px =
        reinterpret_cast<const std::uint32_t*>(base + static_cast<std::ptrdiff_t>(local_row) * stride);
    unsigned char* out = row_.data();
    for (int j = 0; j < grid_.size; ++j) {
      const std::uint32_t p = px[j];
      const unsigned a = p >> 24;
      auto straight = [a](unsigned premultiplied) -> unsigned char {
        if (a == 0) return 255;  // beyond the disc: transparent white, so flattening gives paper
        const unsigned v = (premultiplied * 255 + a / 2) / a;
        return static_cast<unsigned char>(v > 255 ? 255 : v);
      };
      const unsigned char r = straight((p >> 16) & 0xff), g = straight((p >> 8) & 0xff),
                          b = straight(p & 0xff);
      if (channels_ == 2) {
        *out++ = r;  // grey ring colour: r == g == b
      } else {
        *out++ = r;
        *out++ = g;
        *out++ = b;
      }
      *out++ = static_cast<unsigned char>(a);
    }
  }

  const Pattern& pattern_;
  PngGrid grid_;
  int channels_;
  detail::Surface surface_;
  std::vector<unsigned char> row_;
  int strip_first_ = -kStripRows - 1;
};

struct PngSpec {
  int size = 0;
  bool grey = true;
  png_uint_32 pixels_per_metre = 0;
  png_text* text = nullptr;
  int text_count = 0;
};

void on_png_error(png_structp png, png_const_charp message) {
  std::snprintf(static_cast<char*>(png_get_error_ptr(png)), kErrorSize, "libpng: %s", message);
  std::longjmp(png_jmpbuf(png), 1);
}
void on_png_warning(png_structp, png_const_charp) {}

// Only trivially destructible locals here: a libpng error longjmps back to the setjmp below.
bool write_png_rows(FILE* fp, const PngSpec& spec, StripRenderer& rows, char* error) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, error, on_png_error, on_png_warning);
  if (!png) {
    std::snprintf(error, kErrorSize, "libpng: cannot create the write structure");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    std::snprintf(error, kErrorSize, "libpng: cannot create the info structure");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_init_io(png, fp);
  png_set_IHDR(png, info, static_cast<png_uint_32>(spec.size), static_cast<png_uint_32>(spec.size), 8,
               spec.grey ? PNG_COLOR_TYPE_GRAY_ALPHA : PNG_COLOR_TYPE_RGB_ALPHA, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_pHYs(png, info, spec.pixels_per_metre, spec.pixels_per_metre, PNG_RESOLUTION_METER);
  png_set_text(png, info, spec.text, spec.text_count);
  // Flat areas: the Up filter alone compresses them as well as adaptive filtering, several times faster.
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_UP);
  png_write_info(png, info);
  for (int y = 0; y < spec.size; ++y) {
    const unsigned char* row = rows.row(y, error);
    if (!row) {
      png_destroy_write_struct(&png, &info);
      return false;
    }
    png_write_row(png, row);
  }
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

void write_png(const Pattern& pattern, const std::filesystem::path& path, double dpi) {
  const PngGrid grid = png_grid(pattern.geometry(), dpi);
  const Rgb rc = pattern.ring_colour();
  PngSpec spec;
  spec.size = grid.size;
  spec.grey = rc.r == rc.g && rc.g == rc.b;
  spec.pixels_per_metre = static_cast<png_uint_32>(std::lround(dpi / 0.0254));

  char scale[160];
  std::snprintf(scale, sizeof scale,
                "scale %g, %g dpi, %d x %d px, landmark origin at the centre of pixel (%d, %d)",
                pattern.geometry().scale, dpi, grid.size, grid.size, grid.centre(), grid.centre());
  std::string keys[] = {"Title", "Description", "Comment", "Software"};
  std::string values[] = {std::string(kStandardName), detail::printable(pattern.payload_text()), scale,
                          "qrlandmark"};
  png_text text[4];
  std::memset(text, 0, sizeof text);
  for (int i = 0; i < 4; ++i) {
    text[i].compression = PNG_TEXT_COMPRESSION_NONE;
    text[i].key = keys[i].data();
    text[i].text = values[i].data();
    text[i].text_length = values[i].size();
  }
  spec.text = text;
  spec.text_count = 4;

  StripRenderer rows(pattern, grid, spec.grey);
  write_file_atomic_with(path, [&](const std::filesystem::path& tmp) {
    FILE* fp = std::fopen(tmp.c_str(), "wbx");
    if (!fp) throw Error(std::string("cannot create the file: ") + std::strerror(errno));
    char error[kErrorSize] = {0};
    const bool ok = write_png_rows(fp, spec, rows, error);
    const bool flushed = std::fflush(fp) == 0 && !std::ferror(fp);
    const bool closed = std::fclose(fp) == 0;
    if (!ok) throw Error(error);
    if (!flushed || !closed) throw Error(std::string("write error: ") + std::strerror(errno));
  });
}

}  // namespace qrl::marker

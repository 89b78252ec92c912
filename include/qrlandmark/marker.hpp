// qrlandmark marker stage: the landmark standard (docs/landmark.md) and its generator.
//
// Landmark frame {o} (paper 1.2): origin at the rings' common centre, z out of the printed face,
// x parallel to the frame's right side pointing to the top of the print, y = z x x (pointing left).
// A point printed at (right, up) from the centre is therefore o = (up, -right, 0).
// Frame corners: P1 (-s/2, -s/2) bottom-right, P2 (-s/2, s/2) bottom-left, P3 (s/2, s/2) top-left,
// P4 (s/2, -s/2) top-right, s = 0.143 m at true scale.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace qrl::marker {

// Every length in metres at print scale 1 (true scale); all scale together with `scale`.
struct Geometry {
  double scale = 1.0;                            // 1 = true scale (A3); e.g. 0.7 for the A4 variant
  double frame_side = 0.143;                     // outer side of the square frame
  double frame_stroke = 0.008;                   // width of the frame's black stroke
  double qr_side = 0.110;                        // side of the QR symbol (modules only, no quiet zone)
  double ring_inner_radius = 0.110;              // black ring: inner edge
  double ring_outer_radius = 0.140;              // black ring: outer edge
  double notch_half_angle = 0.2617993877991494;  // orientation notch: +-15 deg about +x (top)
  double notch_outer_radius = 0.125;             // the notch removes ink from ring_inner_radius to here
  double margin = 0.0085;                        // white paper beyond the ring (part of the standard)

  // Scaled values.
  double s(double v) const { return v * scale; }
  double side() const { return frame_side * scale; }
  // P1..P4 in {o}, metres, z = 0.
  std::array<Eigen::Vector3d, 4> corners() const;
  // Radius of the printed disc including the margin.
  double extent_radius() const { return (ring_outer_radius + margin) * scale; }
  // Names what is inconsistent (e.g. the frame does not fit inside the ring); empty if valid.
  std::string validate() const;
};

// The standard's name as printed on every landmark (docs/landmark.md).
inline constexpr std::string_view kStandardName = "qrlandmark landmark standard, revision 1";

// Ring colour (the paper segments the rings by colour). Frame and QR code are always black.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

// A QR symbol as a module matrix (true = dark), from libqrencode.
struct QrSymbol {
  int version = 0;
  int size = 0;                    // modules per side = 17 + 4 * version
  std::vector<std::uint8_t> dark;  // size * size, row-major from the top-left as printed
  bool at(int row, int col) const { return dark[static_cast<std::size_t>(row) * size + col] != 0; }
};

// Encodes `text` in byte mode, error correction M, version <= kMaxQrVersion.
// Throws qrl::Error when the text does not fit ("payload of N bytes exceeds the standard's
// capacity of 213 bytes").
inline constexpr int kMaxQrVersion = 10;
QrSymbol encode_qr(std::string_view text);

// The landmark as an analytic pattern on its plane: what ink lies at a point of {o}. Exact at any
// resolution, so a renderer can area-sample it without aliasing.
class Pattern {
 public:
  Pattern(std::string_view payload_text, const Geometry& geometry = {}, Rgb ring_colour = {});
  const Geometry& geometry() const { return geometry_; }
  const QrSymbol& qr() const { return qr_; }
  const std::string& payload_text() const { return text_; }
  Rgb ring_colour() const { return ring_colour_; }

  enum class Ink : std::uint8_t { Paper, Black, Ring, Outside };
  // Ink at (x, y) in {o} (metres). Outside = beyond the paper disc (extent_radius).
  Ink ink(double x, double y) const;

  // Side of one QR module (metres, scaled) and the quiet zone between the QR symbol and the frame's
  // inner edge, in modules.
  double module_size() const { return k_.module; }
  double quiet_zone_modules() const { return (k_.half_inner - k_.half_qr) / k_.module; }

 private:
  // Scaled, squared and precomputed values so that ink() is a handful of comparisons.
  struct Precomputed {
    double extent2 = 0, ring_in2 = 0, ring_out2 = 0, notch2 = 0, tan_notch = 0;
    double half_side = 0, half_inner = 0, half_qr = 0, module = 0, inv_module = 0;
  };
  std::string text_;
  Geometry geometry_;
  Rgb ring_colour_;
  QrSymbol qr_;
  Precomputed k_;
};

// Inline: renderers call it millions of times per image. Regions are disjoint (validate() guarantees the
// frame lies inside the ring's hole), so the order of the tests only matters for speed: the frame and the
// code are where a renderer samples most.
inline Pattern::Ink Pattern::ink(double x, double y) const {
  const double ax = std::fabs(x), ay = std::fabs(y);
  if (ax < k_.half_side && ay < k_.half_side) {
    if (ax >= k_.half_inner || ay >= k_.half_inner) return Ink::Black;
    if (ax >= k_.half_qr || ay >= k_.half_qr) return Ink::Paper;
    // Printed upright: row 0 at the top (x = +half_qr), column 0 at the left (y = +half_qr).
    int row = static_cast<int>((k_.half_qr - x) * k_.inv_module);
    int col = static_cast<int>((k_.half_qr - y) * k_.inv_module);
    const int last = qr_.size - 1;
    row = row < 0 ? 0 : (row > last ? last : row);  // guard rounding at the symbol's edge
    col = col < 0 ? 0 : (col > last ? last : col);
    return qr_.at(row, col) ? Ink::Black : Ink::Paper;
  }
  const double r2 = x * x + y * y;
  if (r2 > k_.extent2) return Ink::Outside;
  if (r2 < k_.ring_in2 || r2 > k_.ring_out2) return Ink::Paper;
  // The notch: r < notch radius and within +-half angle of +x (the top of the print).
  if (r2 < k_.notch2 && x > 0 && ay <= x * k_.tan_notch) return Ink::Paper;
  return Ink::Ring;
}

// Ring colour from a name (black, red, green, blue, yellow, orange, magenta, cyan, purple, grey) or
// "#rrggbb". Throws qrl::UsageError naming the bad value and the accepted forms.
Rgb parse_colour(std::string_view spec);
std::string to_string(Rgb colour);  // "#rrggbb"

// Human-readable description of a payload text, one line per group of fields (object: id, name,
// size, room, related objects, attributes; navigation: the room and each item). Text that is not a
// valid payload is described as such; never throws for any input.
std::vector<std::string> describe_payload(std::string_view text);

// A sheet of paper, as oriented on the printer (metres).
struct Paper {
  std::string name;  // "A3", "A4", "A5", "Letter" or "WxH mm"
  double width = 0, height = 0;
};
// "A3", "A4", "A5", "Letter" (any case) or "WxH" in mm (e.g. "300x450"); landscape swaps the sides.
// Throws qrl::UsageError for anything else.
Paper parse_paper(std::string_view spec, bool landscape = false);
// Largest scale at which the landmark's paper disc fits on `paper`.
double max_scale_for(const Paper& paper, const Geometry& geometry = {});

// PNG pixel grid: `size` x `size` pixels (odd), pixel pitch `pitch` metres; pixel (row i, col j) has
// its centre at the printed point (right, up) = ((j - c) pitch, (c - i) pitch), c = (size - 1) / 2,
// i.e. o = ((c - i) pitch, (c - j) pitch) in {o}: the centre pixel is the landmark origin.
struct PngGrid {
  int size = 0;
  double pitch = 0;
  int centre() const { return (size - 1) / 2; }
};
// Throws qrl::UsageError for dpi outside [10, 2400].
PngGrid png_grid(const Geometry& geometry, double dpi);

// Generator outputs. Each is written atomically (temporary file, then rename); a failed write
// throws qrl::Error and leaves no file.
struct PrintOptions {
  std::string paper = "A3";  // A3, A4, A5, Letter, or "WxH" in mm
  bool landscape = false;
  bool caption = true;  // payload in human-readable form + 10 cm scale bar (PDF)
};
// PDF at true physical scale, landmark centred on the page, caption above (standard, scale, 10 cm
// bar) and below (the payload). Throws qrl::UsageError when the paper is unknown or too small for the
// landmark at its scale, or the caption does not fit (the message says what to change).
void write_pdf(const Pattern& pattern, const std::filesystem::path& path, const PrintOptions& options = {});
// SVG at true scale: width/height in mm, viewBox in mm, page = the paper disc's bounding square.
void write_svg(const Pattern& pattern, const std::filesystem::path& path);
// PNG at `dpi` on the grid png_grid(geometry, dpi): the centre pixel is the landmark origin, the image
// spans the paper disc, beyond it transparent (white, alpha 0). Grey + alpha when the ring colour is
// grey, else RGBA; pHYs records the resolution; rendered in strips, so memory stays small at any DPI.
// Throws qrl::UsageError for dpi outside [10, 2400].
void write_png(const Pattern& pattern, const std::filesystem::path& path, double dpi = 600.0);

}  // namespace qrl::marker

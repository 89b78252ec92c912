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
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace qrl::marker {

// Every length in metres at print scale 1 (true scale); all scale together with `scale`.
struct Geometry {
  double scale = 1.0;                     // 1 = true scale (A3); e.g. 0.7 for the A4 variant
  double frame_side = 0.143;              // outer side of the square frame
  double frame_stroke = 0.008;            // width of the frame's black stroke
  double qr_side = 0.110;                 // side of the QR symbol (modules only, no quiet zone)
  double ring_inner_radius = 0.110;       // black ring: inner edge
  double ring_outer_radius = 0.140;       // black ring: outer edge
  double notch_half_angle = 0.2617993877991494;  // orientation notch: +-15 deg about +x (top)
  double notch_outer_radius = 0.125;      // the notch removes ink from ring_inner_radius to here
  double margin = 0.0085;                 // white paper beyond the ring (part of the standard)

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

// Ring colour (the paper segments the rings by colour). Frame and QR code are always black.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

// A QR symbol as a module matrix (true = dark), from libqrencode.
struct QrSymbol {
  int version = 0;
  int size = 0;                      // modules per side = 17 + 4 * version
  std::vector<std::uint8_t> dark;    // size * size, row-major from the top-left as printed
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

 private:
  std::string text_;
  Geometry geometry_;
  Rgb ring_colour_;
  QrSymbol qr_;
};

// Generator outputs. Each is written atomically (temporary file, then rename).
struct PrintOptions {
  std::string paper = "A3";      // A3, A4, A5, Letter, or "WxH" in mm
  bool landscape = false;
  bool caption = true;           // payload in human-readable form + 10 cm scale bar (PDF)
};
void write_pdf(const Pattern& pattern, const std::filesystem::path& path, const PrintOptions& options = {});
void write_svg(const Pattern& pattern, const std::filesystem::path& path);  // true scale, mm units
// PNG at `dpi`; the image centre is the landmark origin; the image spans the paper disc.
void write_png(const Pattern& pattern, const std::filesystem::path& path, double dpi = 600.0);

}  // namespace qrl::marker

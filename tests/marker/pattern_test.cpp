#include <gtest/gtest.h>

#include <cmath>

#include "marker/marker_test_util.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using Ink = Pattern::Ink;

// {o}: x up, y left. A printed point (right, up) in mm is o = (up, -right).
Ink ink_at(const Pattern& p, double right_mm, double up_mm) { return p.ink(up_mm / 1000, -right_mm / 1000); }

TEST(Pattern, RingsNotchFramePaperOutside) {
  const Pattern p(testing::fridge_payload());
  // Ring: 110..140 mm in every direction but the top.
  for (double deg = 3.75; deg < 360; deg += 7.5) {  // never on a notch edge
    const double a = deg2rad(deg);                  // angle from +x ({o}, the top) towards +y (left)
    auto at_r = [&](double r_mm) { return p.ink(r_mm / 1000 * std::cos(a), r_mm / 1000 * std::sin(a)); };
    const bool in_notch = std::fabs(std::remainder(deg, 360.0)) < 15;
    EXPECT_EQ(at_r(109.5), Ink::Paper) << deg;
    EXPECT_EQ(at_r(118), in_notch ? Ink::Paper : Ink::Ring) << deg;
    EXPECT_EQ(at_r(130), Ink::Ring) << deg;
    EXPECT_EQ(at_r(139.5), Ink::Ring) << deg;
    EXPECT_EQ(at_r(140.5), Ink::Paper) << deg;
    EXPECT_EQ(at_r(148.4), Ink::Paper) << deg;
    EXPECT_EQ(at_r(148.6), Ink::Outside) << deg;
  }
  // The notch is at the top of the print (x of {o}), not at the bottom or the sides.
  EXPECT_EQ(ink_at(p, 0, 120), Ink::Paper);
  EXPECT_EQ(ink_at(p, 0, -120), Ink::Ring);
  EXPECT_EQ(ink_at(p, 120, 0), Ink::Ring);
  // Notch edges at +-15 deg and r = 125 mm.
  const double t = std::tan(deg2rad(15));
  EXPECT_EQ(ink_at(p, 117 * t - 0.1, 117), Ink::Paper);
  EXPECT_EQ(ink_at(p, 117 * t + 0.1, 117), Ink::Ring);
  EXPECT_EQ(ink_at(p, -(117 * t + 0.1), 117), Ink::Ring);
  EXPECT_EQ(ink_at(p, 0, 124.9), Ink::Paper);
  EXPECT_EQ(ink_at(p, 0, 125.1), Ink::Ring);
  // Frame: outer side 143 mm, stroke 8 mm; paper between frame and ring and in the quiet zone.
  for (double s : {-1.0, 1.0}) {
    EXPECT_EQ(ink_at(p, s * 71.4, 0), Ink::Black);
    EXPECT_EQ(ink_at(p, s * 71.6, 0), Ink::Paper);
    EXPECT_EQ(ink_at(p, s * 63.6, 20), Ink::Black);
    EXPECT_EQ(ink_at(p, s * 63.4, 20), Ink::Paper);
    EXPECT_EQ(ink_at(p, 20, s * 71.4), Ink::Black);
    EXPECT_EQ(ink_at(p, 20, s * 71.6), Ink::Paper);
    EXPECT_EQ(ink_at(p, s * 56, 0), Ink::Paper);  // quiet zone
    EXPECT_EQ(ink_at(p, s * 71.0, s * 71.0), Ink::Black);
    EXPECT_EQ(ink_at(p, s * 90, s * 60), Ink::Paper);
  }
}

TEST(Pattern, QrModulesAreUprightAndMapOneToOne) {
  const Pattern p(testing::fridge_payload());
  const QrSymbol& qr = p.qr();
  const double m = p.module_size() * 1000, hq = 55.0;
  EXPECT_NEAR(m, 110.0 / 41, 1e-12);
  EXPECT_NEAR(p.quiet_zone_modules(), 8.5 / m, 1e-9);
  for (int row = 0; row < qr.size; ++row) {
    for (int col = 0; col < qr.size; ++col) {
      // Centre and a point near each corner of the module: row 0 at the top, column 0 at the left.
      const double right = -hq + (col + 0.5) * m, up = hq - (row + 0.5) * m;
      const Ink want = qr.at(row, col) ? Ink::Black : Ink::Paper;
      for (double dx : {-0.45, 0.0, 0.45}) {
        for (double dy : {-0.45, 0.0, 0.45}) {
          ASSERT_EQ(ink_at(p, right + dx * m, up + dy * m), want) << row << "," << col;
        }
      }
    }
  }
}

TEST(Pattern, ScaleAndColour) {
  Geometry g;
  g.scale = 0.7;
  const Pattern p(testing::fridge_payload(), g, Rgb{220, 0, 0});
  EXPECT_EQ(p.ring_colour(), (Rgb{220, 0, 0}));
  EXPECT_EQ(ink_at(p, 0.7 * 71.4, 0), Ink::Black);
  EXPECT_EQ(ink_at(p, 0.7 * 71.6, 0), Ink::Paper);
  EXPECT_EQ(ink_at(p, 0.7 * -130, 0), Ink::Ring);
  EXPECT_EQ(ink_at(p, 0.7 * 148.6, 0), Ink::Outside);
  EXPECT_NEAR(p.module_size(), 0.7 * 0.110 / 41, 1e-15);
}

TEST(Pattern, TooLargePayloadIsRefused) { EXPECT_THROW(Pattern(std::string(214, 'x')), Error); }

}  // namespace
}  // namespace qrl::marker

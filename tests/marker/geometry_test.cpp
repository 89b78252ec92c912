#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using ::testing::HasSubstr;

TEST(Geometry, DefaultIsTheStandardAndValid) {
  const Geometry g;
  EXPECT_EQ(g.validate(), "");
  EXPECT_DOUBLE_EQ(g.side(), 0.143);
  EXPECT_NEAR(2 * g.extent_radius(), 0.297, 1e-12);  // A3 width
  EXPECT_NEAR(rad2deg(g.notch_half_angle), 15.0, 1e-12);
}

TEST(Geometry, CornersFollowThePapersOrder) {
  const auto c = Geometry{}.corners();
  const double h = 0.0715;
  // P1 bottom-right (-,-), P2 bottom-left (-,+), P3 top-left (+,+), P4 top-right (+,-); z = 0.
  const double expected[4][2] = {{-h, -h}, {-h, h}, {h, h}, {h, -h}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(c[i].x(), expected[i][0], 1e-15) << "P" << i + 1;
    EXPECT_NEAR(c[i].y(), expected[i][1], 1e-15) << "P" << i + 1;
    EXPECT_EQ(c[i].z(), 0.0);
  }
  Geometry a4;
  a4.scale = 0.7;
  EXPECT_NEAR(a4.corners()[2].x(), 0.7 * h, 1e-15);
  EXPECT_NEAR(a4.side(), 0.1001, 1e-15);
}

TEST(Geometry, ValidateNamesTheInconsistency) {
  Geometry g;
  g.scale = 0;
  EXPECT_THAT(g.validate(), HasSubstr("scale must be > 0"));
  g.scale = -0.7;
  EXPECT_THAT(g.validate(), HasSubstr("scale"));
  g.scale = std::nan("");
  EXPECT_THAT(g.validate(), HasSubstr("scale"));

  g = {};
  g.ring_inner_radius = 0.100;  // frame corners at 101.1 mm
  EXPECT_THAT(g.validate(), HasSubstr("frame corners"));
  EXPECT_THAT(g.validate(), HasSubstr("touch the ring"));

  g = {};
  g.qr_side = 0.127;  // = the frame's inside: no quiet zone left
  EXPECT_THAT(g.validate(), HasSubstr("does not fit inside the frame"));

  g = {};
  g.frame_stroke = 0.0715;
  EXPECT_THAT(g.validate(), HasSubstr("frame_stroke"));

  g = {};
  g.notch_outer_radius = 0.141;
  EXPECT_THAT(g.validate(), HasSubstr("notch_outer_radius"));

  g = {};
  g.ring_outer_radius = 0.105;
  EXPECT_FALSE(g.validate().empty());

  g = {};
  g.margin = -0.001;
  EXPECT_THAT(g.validate(), HasSubstr("margin"));

  g = {};
  g.notch_half_angle = deg2rad(60);
  EXPECT_THAT(g.validate(), HasSubstr("notch_half_angle"));
}

TEST(Geometry, PatternRefusesInvalidGeometry) {
  Geometry g;
  g.scale = 0;
  try {
    Pattern p("hello", g);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("invalid landmark geometry: scale"));
  }
}

TEST(Paper, NamedSizesWxHAndLandscape) {
  const Paper a3 = parse_paper("A3");
  EXPECT_EQ(a3.name, "A3");
  EXPECT_DOUBLE_EQ(a3.width, 0.297);
  EXPECT_DOUBLE_EQ(a3.height, 0.420);
  const Paper a4 = parse_paper("a4", true);
  EXPECT_DOUBLE_EQ(a4.width, 0.297);
  EXPECT_DOUBLE_EQ(a4.height, 0.210);
  EXPECT_DOUBLE_EQ(parse_paper("letter").width, 0.2159);
  EXPECT_DOUBLE_EQ(parse_paper("A5").height, 0.210);
  const Paper custom = parse_paper("300x450.5");
  EXPECT_DOUBLE_EQ(custom.width, 0.300);
  EXPECT_DOUBLE_EQ(custom.height, 0.4505);
  for (const char* bad : {"A6", "", "300x", "x300", "300x-4", "300x450mm", "20x20", "nan x 3"}) {
    EXPECT_THROW(parse_paper(bad), UsageError) << bad;
  }
}

TEST(Paper, MaxScale) {
  EXPECT_NEAR(max_scale_for(parse_paper("A3")), 1.0, 1e-12);
  EXPECT_NEAR(max_scale_for(parse_paper("A4")), 210.0 / 297.0, 1e-12);  // 0.707: the A4 variant 0.7 fits
  EXPECT_NEAR(max_scale_for(parse_paper("A5")), 148.0 / 297.0, 1e-12);
}

TEST(Colour, NamesAndHex) {
  EXPECT_EQ(parse_colour("black"), (Rgb{0, 0, 0}));
  EXPECT_EQ(parse_colour("RED"), (Rgb{220, 0, 0}));
  EXPECT_EQ(parse_colour("#1a2B3c"), (Rgb{0x1a, 0x2b, 0x3c}));
  EXPECT_EQ(to_string(Rgb{0x1a, 0x2b, 0x3c}), "#1a2b3c");
  for (const char* bad : {"mauve", "#12345", "#1234567", "#gg0000", "", "#ffffff"}) {
    EXPECT_THROW(parse_colour(bad), UsageError) << bad;
  }
}

TEST(PngGrid, OddSizeCentredOnTheOrigin) {
  const PngGrid g600 = png_grid(Geometry{}, 600);
  EXPECT_EQ(g600.size % 2, 1);
  EXPECT_NEAR(g600.pitch, 0.0254 / 600, 1e-18);
  // Outer pixel edges reach the disc (148.5 mm) and one pixel less would not.
  EXPECT_GE((g600.centre() + 0.5) * g600.pitch, 0.1485);
  EXPECT_LT((g600.centre() - 0.5) * g600.pitch, 0.1485);
  EXPECT_EQ(g600.size, 7017);
  EXPECT_THROW(png_grid(Geometry{}, 0), UsageError);
  EXPECT_THROW(png_grid(Geometry{}, 1e5), UsageError);
}

}  // namespace
}  // namespace qrl::marker

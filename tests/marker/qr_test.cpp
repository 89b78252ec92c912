#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>

#include "marker/marker_test_util.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

using ::testing::HasSubstr;

// The 7x7 finder pattern with its top-left module at (r0, c0): dark border, light ring, dark 3x3 core.
bool is_finder(const QrSymbol& qr, int r0, int c0) {
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 7; ++c) {
      const int ring = std::max(std::abs(r - 3), std::abs(c - 3));
      if (qr.at(r0 + r, c0 + c) != (ring != 2)) return false;
    }
  }
  return true;
}

TEST(EncodeQr, ObjectPayloadIsVersion6WithModulesFromLibqrencode) {
  const std::string text = testing::fridge_payload();
  ASSERT_EQ(text.size(), 93u);
  const QrSymbol qr = encode_qr(text);
  EXPECT_EQ(qr.version, 6);
  EXPECT_EQ(qr.size, 41);
  ASSERT_EQ(qr.dark.size(), 41u * 41u);
  // Finder patterns at top-left, top-right and bottom-left, none at bottom-right: the matrix is
  // upright and not mirrored.
  EXPECT_TRUE(is_finder(qr, 0, 0));
  EXPECT_TRUE(is_finder(qr, 0, 34));
  EXPECT_TRUE(is_finder(qr, 34, 0));
  EXPECT_FALSE(is_finder(qr, 34, 34));
  for (std::uint8_t v : qr.dark) EXPECT_LE(v, 1);
}

TEST(EncodeQr, SmallestVersionThatFitsUpToVersion10) {
  // Byte-mode capacities at level M: v1 14, v5 84, v6 106, v9 180, v10 213.
  EXPECT_EQ(encode_qr(std::string(14, 'a')).version, 1);
  EXPECT_EQ(encode_qr(std::string(15, 'a')).version, 2);
  EXPECT_EQ(encode_qr(std::string(84, 'a')).version, 5);
  EXPECT_EQ(encode_qr(std::string(85, 'a')).version, 6);
  EXPECT_EQ(encode_qr(std::string(106, 'a')).version, 6);
  EXPECT_EQ(encode_qr(std::string(181, 'a')).version, 10);
  const QrSymbol v10 = encode_qr(std::string(213, 'a'));
  EXPECT_EQ(v10.version, kMaxQrVersion);
  EXPECT_EQ(v10.size, 57);
  // Digits would fit far more in numeric mode; byte mode keeps the capacity independent of content.
  EXPECT_EQ(encode_qr(std::string(213, '7')).version, 10);
}

TEST(EncodeQr, RefusesMoreThanTheStandardsCapacityNamingBothNumbers) {
  try {
    encode_qr(std::string(214, 'a'));
    FAIL() << "214 bytes accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("payload of 214 bytes"));
    EXPECT_THAT(e.what(), HasSubstr("capacity of 213 bytes"));
  }
  EXPECT_THROW(encode_qr(""), Error);
}

TEST(EncodeQr, BinarySafe) {
  const std::string text("a\0b\xff", 4);
  EXPECT_EQ(encode_qr(text).version, 1);
}

}  // namespace
}  // namespace qrl::marker

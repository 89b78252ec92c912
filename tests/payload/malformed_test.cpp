// Every kind of malformed text is rejected with the expected field and exact byte offset.
#include <gtest/gtest.h>

#include "payload/fixtures.hpp"

namespace qrl::payload {
namespace {

using test::kFridgeText;
using test::kRoomText;
using test::overwrite;

struct Malformed {
  const char* name;
  std::string text;
  const char* field;
  std::size_t offset;
  const char* message_part;  // a piece of the message that must be there
};

std::string nine_walls_plus(const std::string& extra) {
  std::string t = "xy:0500,0400";
  for (int k = 0; k < 9; ++k) {
    const char digit = static_cast<char>('0' + k);
    t += 'w';
    t += digit;
    t += "0000 000";
    t += digit;
    t += " 0500 0000";
  }
  return t + extra + "000";
}

const std::vector<Malformed>& cases() {
  const std::string& O = kFridgeText;
  const std::string& N = kRoomText;
  static const std::vector<Malformed> all = {
      // ------------------------------------------------------------ start marker
      {"empty", "", "start", 0, "empty"},
      {"unknown start", "ob_Mark:" + O.substr(8), "start", 0, "'o' (0x6F)"},
      {"misspelt object marker", "Ob_Mrk:" + O.substr(7), "start", 4, "'r' (0x72)"},
      {"object marker truncated", "Ob_Mark", "start", 7, "ends after 7 bytes"},
      {"misspelt navigation marker", "xz:" + N.substr(3), "start", 1, "'z'"},
      // ------------------------------------------------------------ object fields
      {"id with a letter", overwrite(O, 9, "a"), "id", 9, "expected a digit"},
      {"id space padded", overwrite(O, 8, " 1"), "id", 8, "a space (0x20)"},
      {"name interior space", overwrite(O, 11, "fr idge "), "name", 13, "inside the text"},
      {"name leading space", overwrite(O, 11, " fridge "), "name", 11, "starts with a space"},
      {"name empty", overwrite(O, 11, "        "), "name", 11, "empty"},
      {"name non-ASCII", overwrite(O, 11, "fridg\xC3\xA9 "), "name", 16, "non-ASCII byte 0xC3"},
      {"name control byte", overwrite(O, 11, "fridge\t "), "name", 17, "control byte 0x09"},
      {"name comma", overwrite(O, 11, "fri,dge "), "name", 14, "','"},
      {"size digit", overwrite(O, 21, "a"), "size.length", 21, "'a'"},
      {"size separator x", overwrite(O, 22, "x"), "size", 22, "'*'"},
      {"size separator missing", overwrite(O, 26, " "), "size", 26, "between width and height"},
      {"height short", overwrite(O, 29, " "), "size.height", 29, "expected a digit"},
      {"related shifted (92 bytes)", O.substr(0, 33) + O.substr(34), "related[0]", 37, "exactly 93"},
      {"related separator", overwrite(O, 38, ";"), "related", 38, "','"},
      {"related[1] interior space", overwrite(O, 39, "bot tle "), "related[1]", 42, "inside the text"},
      {"related[2] control", overwrite(O, 52, "\x01"), "related[2]", 52, "0x01"},
      {"room empty", overwrite(O, 56, "        "), "room", 56, "empty"},
      {"room star", overwrite(O, 56, "kit*chen"), "room", 59, "'*'"},
      {"attributes separator", overwrite(O, 72, "."), "attributes", 72, "after attributes[0]"},
      {"attributes[2] leading space", overwrite(O, 82, " tall   "), "attributes[2]", 82,
       "starts with a space"},
      {"end marker 001", overwrite(O, 92, "1"), "end", 92, "end marker"},
      {"object truncated before end", O.substr(0, 92), "end", 92, "ends after 92 bytes"},
      {"object truncated in related[2]", O.substr(0, 50), "related[2]", 50, "ends after 50 bytes"},
      {"object trailing newline", O + "\n", "end", 93, "control byte 0x0A"},
      {"object trailing bytes", O + "000", "end", 93, "3 trailing byte(s)"},
      // ------------------------------------------------------------ navigation header
      {"navigation truncated", "xy:", "room.length", 3, "ends after 3 bytes"},
      {"room length letter", overwrite(N, 5, "a"), "room.length", 5, "'a'"},
      {"room length zero", "xy:0000,0400000", "room.length", 3, "1..9999"},
      {"room separator", overwrite(N, 7, ";"), "room", 7, "','"},
      {"room width zero", "xy:0500,0000000", "room.width", 8, "1..9999"},
      {"no end marker", "xy:0500,0400", "end", 12, "ends after 12 bytes"},
      // ------------------------------------------------------------ items
      {"unknown kind", overwrite(N, 12, "Q"), "item[0].kind", 12, "unknown item kind 'Q'"},
      {"kind not a letter", overwrite(N, 33, "#"), "item[1].kind", 33, "'#'"},
      {"kind non-ASCII", overwrite(N, 54, "\xFF"), "item[2].kind", 54, "0xFF"},
      {"item number letter", overwrite(N, 13, "x"), "item[0].number", 13, "'x'"},
      {"item value separator", overwrite(N, 39, "_"), "item[1]", 39, "between values[0] and values[1]"},
      {"item value letter", overwrite(N, 73, "x"), "item[2].values[3]", 73, "'x'"},
      {"door orientation 2", overwrite(N, 50, "0002"), "item[1].values[3]", 50, "orientation"},
      {"door width 0", overwrite(N, 45, "0000"), "item[1].values[2]", 45, "door width"},
      {"wall zero length", overwrite(N, 12, "w10000 0000 0000 0000"), "item[0].values[2]", 24, "length"},
      {"wall outside the room", overwrite(N, 24, "0501"), "item[0].values[2]", 24, "outside the room"},
      {"object outside the room", overwrite(N, 61, "0401"), "item[2].values[1]", 61, "width 400"},
      {"placement facing 360", overwrite(N, 92, "0360"), "item[3].values[3]", 92, "0..359"},
      {"second placement", N.substr(0, 96) + "P20100 0100 0100 0100000", "item[4].kind", 96,
       "second placement"},
      {"too many items", nine_walls_plus("b10100 0100 0010 0010"), "items", 201, "at most 9"},
      {"item truncated", N.substr(0, 40), "item[1].values[1]", 40, "ends after 40 bytes"},
      {"item shifted (98 bytes)", N.substr(0, 20) + N.substr(21), "item[0].values[1]", 22, "15 + 21 x"},
      {"navigation end marker", overwrite(N, 98, "a"), "end", 98, "'a'"},
      {"navigation trailing newline", N + "\r\n", "end", 99, "2 trailing byte(s)"},
  };
  return all;
}

TEST(PayloadMalformed, EachIsRejectedWithFieldAndOffset) {
  ASSERT_GE(cases().size(), 30u);
  for (const Malformed& c : cases()) {
    const Result<Payload> r = parse(c.text);
    ASSERT_FALSE(r) << c.name << ": accepted";
    EXPECT_EQ(r.error.field, c.field) << c.name << ": " << r.error.to_string();
    EXPECT_EQ(r.error.offset, c.offset) << c.name << ": " << r.error.to_string();
    EXPECT_NE(r.error.message.find(c.message_part), std::string::npos)
        << c.name << ": " << r.error.to_string();
    EXPECT_LE(r.error.offset, c.text.size()) << c.name;
  }
}

TEST(PayloadMalformed, DedicatedParsersAgreeWithTheDispatcher) {
  for (const Malformed& c : cases()) {
    const Result<Payload> any = parse(c.text);
    if (c.text.rfind("Ob_M", 0) == 0) {
      const auto r = parse_object(c.text);
      ASSERT_FALSE(r) << c.name;
      EXPECT_EQ(r.error.to_string(), any.error.to_string()) << c.name;
    } else if (c.text.rfind("xy", 0) == 0) {
      const auto r = parse_navigation(c.text);
      ASSERT_FALSE(r) << c.name;
      EXPECT_EQ(r.error.to_string(), any.error.to_string()) << c.name;
    }
  }
  // The dedicated parsers refuse the other format at its first differing byte.
  EXPECT_EQ(parse_object(kRoomText).error.field, "start");
  EXPECT_EQ(parse_object(kRoomText).error.offset, 0u);
  EXPECT_EQ(parse_navigation(kFridgeText).error.offset, 0u);
}

TEST(PayloadMalformed, MessagesShowTheByteAndTheLengthHint) {
  const auto r = parse(overwrite(kFridgeText, 11, "fridg\xC3\xA9 "));
  EXPECT_EQ(
      r.error.to_string(),
      "field 'name' at byte 16: non-ASCII byte 0xC3 is not allowed in a text field (letters, digits, '_', "
      "'-')");
  const auto shifted = parse(kFridgeText.substr(0, 33) + kFridgeText.substr(34));
  EXPECT_NE(shifted.error.message.find("(the text is 92 bytes; an object payload is exactly 93)"),
            std::string::npos);
}

}  // namespace
}  // namespace qrl::payload

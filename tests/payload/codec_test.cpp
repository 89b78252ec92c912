// Exact encoding, exact round trips of the reference payloads, encoder validation, abbreviation.
#include <gtest/gtest.h>

#include "payload/fixtures.hpp"

namespace qrl::payload {
namespace {

using test::fridge;
using test::kFridgeText;
using test::kRoomText;
using test::room;

TEST(PayloadCodec, FridgeEncodesToThePaperLayout) {
  const Result<Encoded> enc = encode(fridge());
  ASSERT_TRUE(enc) << enc.error.to_string();
  EXPECT_EQ(enc.value->text, kFridgeText);
  EXPECT_EQ(enc.value->text.size(), kObjectPayloadBytes);
  EXPECT_TRUE(enc.value->warnings.empty());
}

TEST(PayloadCodec, FridgeRoundTripsBothWays) {
  const Result<ObjectLandmark> parsed = parse_object(kFridgeText);
  ASSERT_TRUE(parsed) << parsed.error.to_string();
  EXPECT_EQ(*parsed.value, fridge());
  EXPECT_EQ(encode(*parsed.value).value->text, kFridgeText);

  const Result<Payload> any = parse(kFridgeText);
  ASSERT_TRUE(any);
  ASSERT_TRUE(std::holds_alternative<ObjectLandmark>(*any.value));
  EXPECT_EQ(std::get<ObjectLandmark>(*any.value), fridge());
}

TEST(PayloadCodec, RoomEncodesAndRoundTripsBothWays) {
  const Result<Encoded> enc = encode(room());
  ASSERT_TRUE(enc) << enc.error.to_string();
  EXPECT_EQ(enc.value->text, kRoomText);
  EXPECT_EQ(kRoomText.size(), kNavHeaderBytes + 4 * kNavItemBytes + kEndMarkerBytes);

  const Result<NavigationLandmark> parsed = parse_navigation(kRoomText);
  ASSERT_TRUE(parsed) << parsed.error.to_string();
  EXPECT_EQ(*parsed.value, room());
  EXPECT_EQ(encode(*parsed.value).value->text, kRoomText);

  const Result<Payload> any = parse(kRoomText);
  ASSERT_TRUE(any);
  ASSERT_TRUE(std::holds_alternative<NavigationLandmark>(*any.value));
  const auto& items = std::get<NavigationLandmark>(*any.value).items;
  ASSERT_EQ(items.size(), 4u);
  EXPECT_EQ(items[0].item_kind(), ItemKind::Wall);
  EXPECT_EQ(items[1].item_kind(), ItemKind::Door);
  EXPECT_EQ(items[2].item_kind(), ItemKind::Object);
  EXPECT_EQ(items[3].item_kind(), ItemKind::Placement);
}

TEST(PayloadCodec, EmptySlotsAreEightSpacesAndEmptyRoomHasNoItems) {
  ObjectLandmark o = fridge();
  o.related = {"cup", "", ""};
  o.attributes = {"", "white", ""};
  const auto enc = encode(o);
  ASSERT_TRUE(enc);
  EXPECT_EQ(enc.value->text,
            "Ob_Mark:001fridge  060*070*180cup     ,        ,        kitchen         ,white   ,        000");
  EXPECT_EQ(*parse_object(enc.value->text).value, o);

  NavigationLandmark n;
  n.room_length_cm = 1;
  n.room_width_cm = 9999;
  EXPECT_EQ(encode(n).value->text, "xy:0001,9999000");
  EXPECT_EQ(*parse_navigation("xy:0001,9999000").value, n);
}

TEST(PayloadCodec, ObjectsNamedWithWOrDUseCapitals) {
  NavigationLandmark n = room();
  n.items = {NavItem{'W', 1, {10, 10, 5, 5}}, NavItem{'D', 2, {20, 20, 5, 5}}, NavItem{'p', 3, {1, 1, 0, 0}}};
  const auto enc = encode(n);
  ASSERT_TRUE(enc) << enc.error.to_string();
  const auto back = parse_navigation(enc.value->text);
  ASSERT_TRUE(back) << back.error.to_string();
  for (const NavItem& it : back.value->items) EXPECT_EQ(it.item_kind(), ItemKind::Object) << it.kind;
  EXPECT_EQ(*back.value, n);
}

TEST(PayloadCodec, NineItemsFitTheQrCapacityTenDoNot) {
  NavigationLandmark n = room();
  n.items.clear();
  for (int k = 0; k < 9; ++k) n.items.push_back(NavItem{'w', k, {0, k, 500, k}});
  const auto nine = encode(n);
  ASSERT_TRUE(nine) << nine.error.to_string();
  EXPECT_EQ(nine.value->text.size(), 204u);
  EXPECT_LE(nine.value->text.size(), kMaxPayloadBytes);
  EXPECT_TRUE(parse(nine.value->text));

  n.items.push_back(NavItem{'w', 9, {0, 9, 500, 9}});
  const auto ten = encode(n);
  ASSERT_FALSE(ten);
  EXPECT_EQ(ten.error.field, "items");
  EXPECT_EQ(ten.error.offset, 201u);
}

// Encoder validation: the field and the offset the field would have in the text.
struct EncodeCase {
  const char* name;
  Payload payload;
  const char* field;
  std::size_t offset;
  const char* message_part;
};

ObjectLandmark fridge_with(void (*f)(ObjectLandmark&)) {
  ObjectLandmark o = fridge();
  f(o);
  return o;
}
NavigationLandmark room_with(void (*f)(NavigationLandmark&)) {
  NavigationLandmark n = room();
  f(n);
  return n;
}

TEST(PayloadCodec, EncoderRejectsEveryBadField) {
  const std::vector<EncodeCase> cases = {
      {"id negative", fridge_with([](auto& o) { o.id = -1; }), "id", 8, "0..999"},
      {"id 1000", fridge_with([](auto& o) { o.id = 1000; }), "id", 8, "got 1000"},
      {"name empty", fridge_with([](auto& o) { o.name = ""; }), "name", 11, "empty"},
      {"name with a space", fridge_with([](auto& o) { o.name = "fr idge"; }), "name", 11, "index 2"},
      {"name with a comma", fridge_with([](auto& o) { o.name = "a,b"; }), "name", 11, "','"},
      {"name with a star", fridge_with([](auto& o) { o.name = "a*b"; }), "name", 11, "'*'"},
      {"name non-ASCII", fridge_with([](auto& o) { o.name = "caf\xC3\xA9"; }), "name", 11, "0xC3"},
      {"name control", fridge_with([](auto& o) { o.name = "a\tb"; }), "name", 11, "0x09"},
      {"length negative", fridge_with([](auto& o) { o.length_cm = -1; }), "size.length", 19, "0..999"},
      {"width 1000", fridge_with([](auto& o) { o.width_cm = 1000; }), "size.width", 23, "got 1000"},
      {"height 1000", fridge_with([](auto& o) { o.height_cm = 1000; }), "size.height", 27, "got 1000"},
      {"related[1] bad", fridge_with([](auto& o) { o.related[1] = "bot tle"; }), "related[1]", 39, "a space"},
      {"related[2] bad", fridge_with([](auto& o) { o.related[2] = "mi.lk"; }), "related[2]", 48, "'.'"},
      {"room empty", fridge_with([](auto& o) { o.room = ""; }), "room", 56, "empty"},
      {"attributes[0] bad", fridge_with([](auto& o) { o.attributes[0] = "c/d"; }), "attributes[0]", 64,
       "'/'"},
      {"attributes[2] bad", fridge_with([](auto& o) { o.attributes[2] = "t\xFF"; }), "attributes[2]", 82,
       "0xFF"},
      {"room length 0", room_with([](auto& n) { n.room_length_cm = 0; }), "room.length", 3, "1..9999"},
      {"room width 10000", room_with([](auto& n) { n.room_width_cm = 10000; }), "room.width", 8, "1..9999"},
      {"kind '#'", room_with([](auto& n) { n.items[1].kind = '#'; }), "item[1].kind", 33,
       "unknown item kind"},
      {"kind 'Q'", room_with([](auto& n) { n.items[2].kind = 'Q'; }), "item[2].kind", 54, "'Q'"},
      {"number 10", room_with([](auto& n) { n.items[0].number = 10; }), "item[0].number", 13, "0..9"},
      {"value 10000", room_with([](auto& n) { n.items[2].values[3] = 10000; }), "item[2].values[3]", 71,
       "0..9999"},
      {"value negative", room_with([](auto& n) { n.items[2].values[2] = -5; }), "item[2].values[2]", 66,
       "half length"},
      {"door orientation 2", room_with([](auto& n) { n.items[1].values[3] = 2; }), "item[1].values[3]", 50,
       "orientation"},
      {"door width 0", room_with([](auto& n) { n.items[1].values[2] = 0; }), "item[1].values[2]", 45,
       "width"},
      {"facing 360", room_with([](auto& n) { n.items[3].values[3] = 360; }), "item[3].values[3]", 92,
       "0..359"},
      {"wall zero length", room_with([](auto& n) {
         n.items[0].values = {7, 7, 7, 7};
       }),
       "item[0].values[2]", 24, "length"},
      {"wall end outside", room_with([](auto& n) { n.items[0].values[2] = 501; }), "item[0].values[2]", 24,
       "outside the room"},
      {"object outside", room_with([](auto& n) { n.items[2].values[1] = 401; }), "item[2].values[1]", 61,
       "width 400"},
      {"second placement", room_with([](auto& n) { n.items.push_back(n.items[3]); }), "item[4].kind", 96,
       "second placement"},
  };
  for (const EncodeCase& c : cases) {
    const Result<Encoded> r = encode(c.payload);
    ASSERT_FALSE(r) << c.name << ": encoded as " << r.value->text;
    EXPECT_EQ(r.error.field, c.field) << c.name << ": " << r.error.to_string();
    EXPECT_EQ(r.error.offset, c.offset) << c.name << ": " << r.error.to_string();
    EXPECT_NE(r.error.message.find(c.message_part), std::string::npos)
        << c.name << ": " << r.error.to_string();
  }
}

TEST(PayloadCodec, ErrorToStringNamesFieldAndByte) {
  const ParseError e{"name", 11, "the name is empty"};
  EXPECT_EQ(e.to_string(), "field 'name' at byte 11: the name is empty");
  const ParseError j{"items[2].values[3]", ParseError::kNoOffset, "expected an integer"};
  EXPECT_EQ(j.to_string(), "field 'items[2].values[3]': expected an integer");
}

// ---------------------------------------------------------------- abbreviation

TEST(PayloadAbbreviate, DropsVowelsFromTheRightThenTruncates) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"fridge", "fridge"},          // fits: unchanged
      {"12345678", "12345678"},      // exactly 8
      {"refrigerator", "refrgrtr"},  // vowels i, e, a, o dropped from the right
      {"television", "televisn"},
      {"strengths", "strngths"},
      {"AQUARIUMS", "AQUARIMS"},        // capital vowels too
      {"coffee_table", "coff_tbl"},     // each word keeps its first letter
      {"ice_oven_unit", "ic_ov_un"},    // word-initial vowels are kept; then the longest words shrink
      {"washing_machine", "wsh_mchn"},  // "wshng_mchn" -> the longer word loses letters first
      {"dishwasher_tablets", "dsh_tblt"},
      {"bcdfghjklm", "bcdfghjk"},  // one word, no vowels: plain truncation
      {"bcdfghj_klm", "bcdf_klm"},
      {"a_b_c_d_e_f", "a_b_cdef"},  // one-letter words: separators go from the right
      {"a-b-c-d-e-f-g-h-i-j", "abcdefgh"},
      {"oooooooooo", "oooooooo"},  // vowel dropping stops as soon as it fits
  };
  for (const auto& [in, out] : cases) {
    EXPECT_EQ(abbreviate(in), out) << in;
    EXPECT_LE(abbreviate(in).size(), 8u) << in;
    EXPECT_EQ(abbreviate(abbreviate(in)), abbreviate(in)) << in;  // idempotent
  }
  EXPECT_EQ(abbreviate("refrigerator", 4), "rfrg");
  EXPECT_EQ(abbreviate("refrigerator", 12), "refrigerator");
}

TEST(PayloadAbbreviate, EncoderAbbreviatesEveryTextFieldAndWarns) {
  ObjectLandmark o = fridge();
  o.name = "refrigerator";
  o.related[1] = "dishwasher_tablets";
  o.room = "living_room";
  o.attributes[2] = "stainless";
  const Result<Encoded> enc = encode(o);
  ASSERT_TRUE(enc) << enc.error.to_string();
  ASSERT_EQ(enc.value->warnings.size(), 4u);
  EXPECT_EQ(enc.value->warnings[0], "name 'refrigerator' abbreviated to 'refrgrtr'");
  EXPECT_EQ(enc.value->warnings[1], "related[1] 'dishwasher_tablets' abbreviated to 'dsh_tblt'");
  EXPECT_EQ(enc.value->warnings[2], "room 'living_room' abbreviated to 'livng_rm'");
  EXPECT_EQ(enc.value->warnings[3], "attributes[2] 'stainless' abbreviated to 'stainlss'");
  EXPECT_EQ(enc.value->text.size(), kObjectPayloadBytes);
  const auto back = parse_object(enc.value->text);
  ASSERT_TRUE(back) << back.error.to_string();
  EXPECT_EQ(back.value->name, "refrgrtr");
  EXPECT_EQ(back.value->related[1], "dsh_tblt");
  EXPECT_EQ(back.value->room, "livng_rm");
  EXPECT_EQ(back.value->attributes[2], "stainlss");
}

}  // namespace
}  // namespace qrl::payload

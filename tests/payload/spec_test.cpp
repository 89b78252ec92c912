// Command-line flag specs: valid forms, and errors naming the spec field and the position in it.
#include <gtest/gtest.h>

#include <functional>

#include "payload/fixtures.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::payload {
namespace {

TEST(PayloadSpec, ValidSpecs) {
  EXPECT_EQ(*parse_size_spec("60x70x180").value, (std::array<int, 3>{60, 70, 180}));
  EXPECT_EQ(*parse_size_spec("0x0x999").value, (std::array<int, 3>{0, 0, 999}));
  EXPECT_EQ(*parse_size_spec("060x070x180").value, (std::array<int, 3>{60, 70, 180}));
  EXPECT_EQ(*parse_room_spec("500x400").value, (std::pair<int, int>{500, 400}));
  EXPECT_EQ(*parse_room_spec("1x9999").value, (std::pair<int, int>{1, 9999}));
  EXPECT_EQ(*parse_item_spec("w1:0,0,500,0").value, (NavItem{'w', 1, {0, 0, 500, 0}}));
  EXPECT_EQ(*parse_item_spec("d1:250,0,90,0").value, (NavItem{'d', 1, {250, 0, 90, 0}}));
  EXPECT_EQ(*parse_item_spec("b1:100,200,50,30").value, (NavItem{'b', 1, {100, 200, 50, 30}}));
  EXPECT_EQ(*parse_item_spec("P1:250,0,150,90").value, (NavItem{'P', 1, {250, 0, 150, 90}}));
  EXPECT_EQ(*parse_item_spec("W0:1,2,3,4").value, (NavItem{'W', 0, {1, 2, 3, 4}}));
}

TEST(PayloadSpec, ItemSpecsBuildTheReferenceRoom) {
  NavigationLandmark n;
  const auto room = parse_room_spec("500x400");
  n.room_length_cm = room.value->first;
  n.room_width_cm = room.value->second;
  for (const char* s : {"w1:0,0,500,0", "d1:250,0,90,1", "b1:100,200,50,30", "P1:250,0,150,90"}) {
    n.items.push_back(*parse_item_spec(s).value);
  }
  EXPECT_EQ(encode(n).value->text, test::kRoomText);
}

struct SpecCase {
  const char* spec;
  const char* field;
  std::size_t offset;
  const char* message_part;
};

void expect_errors(const char* what, const std::vector<SpecCase>& cases,
                   const std::function<ParseError(std::string_view)>& parse_spec) {
  for (const SpecCase& c : cases) {
    const ParseError e = parse_spec(c.spec);
    EXPECT_EQ(e.field, c.field) << what << " '" << c.spec << "': " << e.to_string();
    EXPECT_EQ(e.offset, c.offset) << what << " '" << c.spec << "': " << e.to_string();
    EXPECT_NE(e.message.find(c.message_part), std::string::npos)
        << what << " '" << c.spec << "': " << e.to_string();
    // Every message quotes the spec it is about.
    std::string quoted = "'";
    quoted += c.spec;
    quoted += "'";
    EXPECT_NE(e.message.find(quoted), std::string::npos) << e.to_string();
  }
}

TEST(PayloadSpec, SizeErrors) {
  expect_errors("size",
                {
                    {"", "size.length", 0, "the end of the spec"},
                    {"60x70", "size", 5, "expected 'x' after the width"},
                    {"60*70*180", "size", 2, "'*'"},
                    {"60x7ax180", "size", 4, "expected 'x'"},
                    {"60xx180", "size.width", 3, "expected the width"},
                    {"60x70x1000", "size.height", 6, "out of range 0..999"},
                    {"60x70x99999999999999", "size.height", 6, "out of range"},
                    {"-1x70x180", "size.length", 0, "'-'"},
                    {"60x70x180x5", "size", 9, "after the height"},
                    {"60x70x180 ", "size", 9, "a space"},
                },
                [](std::string_view s) {
                  const auto r = parse_size_spec(s);
                  EXPECT_FALSE(r) << s;
                  return r.error;
                });
}

TEST(PayloadSpec, RoomErrors) {
  expect_errors("room",
                {
                    {"500", "room", 3, "expected 'x'"},
                    {"0x400", "room.length", 0, "1..9999"},
                    {"500x10000", "room.width", 4, "1..9999"},
                    {"500 x 400", "room", 3, "a space"},
                    {"500x400m", "room", 7, "'m'"},
                },
                [](std::string_view s) {
                  const auto r = parse_room_spec(s);
                  EXPECT_FALSE(r) << s;
                  return r.error;
                });
}

TEST(PayloadSpec, ItemErrors) {
  expect_errors("item",
                {
                    {"", "item.kind", 0, "empty"},
                    {"Q1:0,0,1,1", "item.kind", 0, "unknown item kind"},
                    {"71:0,0,1,1", "item.kind", 0, "unknown item kind"},
                    {"w:0,0,500,0", "item.number", 1, "one digit"},
                    {"w12:0,0,500,0", "item.number", 2, "single digit"},
                    {"w1 0,0,500,0", "item", 2, "expected ':'"},
                    {"w1:0,0,500", "item", 10, "expected ','"},
                    {"w1:0;0,500,0", "item", 4, "';'"},
                    {"w1:0,,500,0", "item.values[1]", 5, "wall start y"},
                    {"w1:0,0,10000,0", "item.values[2]", 7, "out of range 0..9999"},
                    {"w1:0,0,500,0,7", "item", 12, "after the wall end y"},
                    {"w1:5,5,5,5", "item.values[2]", 7, "length"},
                    {"d1:250,0,90,2", "item.values[3]", 12, "orientation"},
                    {"d1:250,0,0,1", "item.values[2]", 9, "door width"},
                    {"P1:250,0,150,360", "item.values[3]", 13, "0..359"},
                },
                [](std::string_view s) {
                  const auto r = parse_item_spec(s);
                  EXPECT_FALSE(r) << s;
                  return r.error;
                });
}

TEST(PayloadSpec, SplitList) {
  EXPECT_EQ(split_list("cup,bottle,milk"), (std::vector<std::string>{"cup", "bottle", "milk"}));
  EXPECT_EQ(split_list(""), (std::vector<std::string>{}));
  EXPECT_EQ(split_list("  "), (std::vector<std::string>{}));
  EXPECT_EQ(split_list("cup"), (std::vector<std::string>{"cup"}));
  EXPECT_EQ(split_list("cup, bottle ,milk"), (std::vector<std::string>{"cup", "bottle", "milk"}));
  EXPECT_EQ(split_list("cup,,milk"), (std::vector<std::string>{"cup", "", "milk"}));
  EXPECT_EQ(split_list("a,b,c,d,e", 5).size(), 5u);
  try {
    split_list("cup,bottle,milk,jam");
    FAIL() << "4 items accepted";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'cup,bottle,milk,jam'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("byte 16"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace qrl::payload

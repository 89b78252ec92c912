// JSON: the documented schema, exact round trips, and strict errors naming the JSON path.
#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>

#include "payload/fixtures.hpp"

namespace qrl::payload {
namespace {

using nlohmann::json;

TEST(PayloadJson, FridgeMatchesTheDocumentedSchema) {
  const json expected = json::parse(R"({
    "kind": "object", "id": 1, "name": "fridge",
    "length_cm": 60, "width_cm": 70, "height_cm": 180,
    "related": ["cup", "bottle", "milk"], "room": "kitchen",
    "attributes": ["cold", "white", "tall"]})");
  EXPECT_EQ(to_json(test::fridge()), expected);
  EXPECT_EQ(to_json(Payload{test::fridge()}), expected);
}

TEST(PayloadJson, RoomMatchesTheDocumentedSchema) {
  const json expected = json::parse(R"({
    "kind": "navigation", "room_length_cm": 500, "room_width_cm": 400,
    "items": [
      {"kind": "w", "type": "wall", "number": 1, "values": [0, 0, 500, 0]},
      {"kind": "d", "type": "door", "number": 1, "values": [250, 0, 90, 1]},
      {"kind": "b", "type": "object", "number": 1, "values": [100, 200, 50, 30]},
      {"kind": "P", "type": "placement", "number": 1, "values": [250, 0, 150, 90]}]})");
  EXPECT_EQ(to_json(test::room()), expected);
  EXPECT_EQ(to_json(NavItem{'P', 1, {250, 0, 150, 90}}), expected["items"][3]);
}

TEST(PayloadJson, RandomPayloadsRoundTripThroughJsonText) {
  std::mt19937 rng(31337);
  for (int i = 0; i < 400; ++i) {
    const Payload p = i % 2 ? Payload{test::random_object(rng)} : Payload{test::random_navigation(rng)};
    const json j = json::parse(to_json(p).dump());  // through the text, as the CLI does
    const Result<Payload> back = from_json(j);
    ASSERT_TRUE(back) << back.error.to_string() << "\n" << j.dump();
    ASSERT_EQ(*back.value, p) << j.dump();
  }
}

TEST(PayloadJson, ShortSlotArraysAndLongNamesAreAccepted) {
  json j = to_json(test::fridge());
  j["related"] = json::array({"cup"});
  j["attributes"] = json::array();
  j["name"] = "refrigerator";
  const Result<Payload> p = from_json(j);
  ASSERT_TRUE(p) << p.error.to_string();
  const auto& o = std::get<ObjectLandmark>(*p.value);
  EXPECT_EQ(o.name, "refrigerator");  // kept: encode() abbreviates and warns
  EXPECT_EQ(o.related, (std::array<std::string, 3>{"cup", "", ""}));
  EXPECT_EQ(o.attributes, (std::array<std::string, 3>{"", "", ""}));
  const auto enc = encode(*p.value);
  ASSERT_TRUE(enc);
  EXPECT_EQ(enc.value->warnings.size(), 1u);
}

struct JsonCase {
  const char* name;
  json doc;
  const char* field;
  const char* message_part;
};

json fridge_with(const std::function<void(json&)>& f) {
  json j = to_json(test::fridge());
  f(j);
  return j;
}
json room_with(const std::function<void(json&)>& f) {
  json j = to_json(test::room());
  f(j);
  return j;
}

TEST(PayloadJson, ErrorsNameTheJsonPath) {
  const std::vector<JsonCase> cases = {
      {"not an object", json::array({1, 2}), "(document)", "expected a JSON object"},
      {"missing kind", fridge_with([](json& j) { j.erase("kind"); }), "kind", "missing key"},
      {"kind mistyped", fridge_with([](json& j) { j["kind"] = 3; }), "kind", "expected a string"},
      {"unknown kind", fridge_with([](json& j) { j["kind"] = "robot"; }), "kind", "'robot'"},
      {"unknown key", fridge_with([](json& j) { j["colour"] = "red"; }), "colour", "unknown key"},
      {"missing id", fridge_with([](json& j) { j.erase("id"); }), "id", "missing key"},
      {"id as string", fridge_with([](json& j) { j["id"] = "1"; }), "id",
       "expected an integer, found string"},
      {"id as float", fridge_with([](json& j) { j["id"] = 1.5; }), "id", "expected an integer, found number"},
      {"id as bool", fridge_with([](json& j) { j["id"] = true; }), "id", "found boolean"},
      {"id too large for the payload", fridge_with([](json& j) { j["id"] = 1000; }), "id", "0..999"},
      {"id beyond int", fridge_with([](json& j) { j["id"] = 99999999999ULL; }), "id", "out of range"},
      {"id below int", fridge_with([](json& j) { j["id"] = -99999999999LL; }), "id", "out of range"},
      {"name null", fridge_with([](json& j) { j["name"] = nullptr; }), "name", "found null"},
      {"name charset", fridge_with([](json& j) { j["name"] = "big fridge"; }), "name", "not allowed"},
      {"name empty", fridge_with([](json& j) { j["name"] = ""; }), "name", "empty"},
      {"height negative", fridge_with([](json& j) { j["height_cm"] = -3; }), "height_cm", "0..999"},
      {"related not an array", fridge_with([](json& j) { j["related"] = "cup"; }), "related", "array"},
      {"related too long", fridge_with([](json& j) {
         j["related"] = {"a", "b", "c", "d"};
       }),
       "related", "at most 3"},
      {"related entry mistyped", fridge_with([](json& j) { j["related"][1] = 7; }), "related[1]",
       "expected a string"},
      {"attributes entry bad", fridge_with([](json& j) { j["attributes"][2] = "t,ll"; }), "attributes[2]",
       "','"},
      {"room missing", fridge_with([](json& j) { j.erase("room"); }), "room", "missing key"},
      {"room width zero", room_with([](json& j) { j["room_width_cm"] = 0; }), "room_width_cm", "1..9999"},
      {"items missing", room_with([](json& j) { j.erase("items"); }), "items", "missing key"},
      {"items not an array", room_with([](json& j) { j["items"] = json::object(); }), "items",
       "expected an array"},
      {"item not an object", room_with([](json& j) { j["items"][1] = 5; }), "items[1]", "expected an object"},
      {"item unknown key", room_with([](json& j) { j["items"][1]["colour"] = 1; }), "items[1].colour",
       "unknown key"},
      {"item kind two chars", room_with([](json& j) { j["items"][0]["kind"] = "ww"; }), "items[0].kind",
       "single character"},
      {"item kind unknown", room_with([](json& j) { j["items"][0]["kind"] = "#"; }), "items[0].kind",
       "unknown item kind"},
      {"item type contradicts", room_with([](json& j) { j["items"][0]["type"] = "door"; }), "items[0].type",
       "contradicts"},
      {"item number missing", room_with([](json& j) { j["items"][2].erase("number"); }), "items[2].number",
       "missing key"},
      {"item number 10", room_with([](json& j) { j["items"][2]["number"] = 10; }), "items[2].number", "0..9"},
      {"values of 3", room_with([](json& j) {
         j["items"][1]["values"] = {1, 2, 3};
       }),
       "items[1].values", "array of 4 integers"},
      {"value mistyped", room_with([](json& j) { j["items"][1]["values"][2] = "90"; }), "items[1].values[2]",
       "expected an integer"},
      {"door orientation", room_with([](json& j) { j["items"][1]["values"][3] = 2; }), "items[1].values[3]",
       "orientation"},
      {"second placement", room_with([](json& j) { j["items"].push_back(j["items"][3]); }), "items[4].kind",
       "second placement"},
      {"ten items", room_with([](json& j) {
         while (j["items"].size() < 10) j["items"].push_back(j["items"][0]);
       }),
       "items", "at most 9"},
  };
  for (const JsonCase& c : cases) {
    const Result<Payload> r = from_json(c.doc);
    ASSERT_FALSE(r) << c.name << ": accepted " << c.doc.dump();
    EXPECT_EQ(r.error.field, c.field) << c.name << ": " << r.error.to_string();
    EXPECT_EQ(r.error.offset, ParseError::kNoOffset) << c.name;
    EXPECT_NE(r.error.message.find(c.message_part), std::string::npos)
        << c.name << ": " << r.error.to_string();
  }
}

}  // namespace
}  // namespace qrl::payload

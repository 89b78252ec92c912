// Shared fixtures of the payload tests: the reference payloads and seeded random valid payloads.
#pragma once

#include <random>
#include <string>
#include <string_view>

#include "qrlandmark/payload.hpp"

namespace qrl::payload::test {

// The paper-like object landmark (PAPER.md 1.1, table 1).
inline const std::string kFridgeText =
    "Ob_Mark:001fridge  060*070*180cup     ,bottle  ,milk    kitchen cold    ,white   ,tall    000";

inline ObjectLandmark fridge() {
  ObjectLandmark o;
  o.id = 1;
  o.name = "fridge";
  o.length_cm = 60;
  o.width_cm = 70;
  o.height_cm = 180;
  o.related = {"cup", "bottle", "milk"};
  o.room = "kitchen";
  o.attributes = {"cold", "white", "tall"};
  return o;
}

// A 5 m x 4 m room: south wall, a door in it, a bed, and the landmark's placement on the south wall
// facing north (into the room). Items start at bytes 12, 33, 54, 75; the end marker at 96.
inline const std::string kRoomText =
    "xy:0500,0400"
    "w10000 0000 0500 0000"
    "d10250 0000 0090 0001"
    "b10100 0200 0050 0030"
    "P10250 0000 0150 0090"
    "000";

inline NavigationLandmark room() {
  NavigationLandmark n;
  n.room_length_cm = 500;
  n.room_width_cm = 400;
  n.items = {NavItem{'w', 1, {0, 0, 500, 0}}, NavItem{'d', 1, {250, 0, 90, kDoorEastWest}},
             NavItem{'b', 1, {100, 200, 50, 30}}, NavItem{'P', 1, {250, 0, 150, 90}}};
  return n;
}

// `base` with the bytes at `offset` overwritten by `bytes` (same length).
inline std::string overwrite(std::string base, std::size_t offset, std::string_view bytes) {
  base.replace(offset, bytes.size(), bytes);
  return base;
}

inline constexpr std::string_view kTextCharset =
    "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-";

inline int uniform(std::mt19937& rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(rng);
}

inline std::string random_word(std::mt19937& rng, int min_len, int max_len) {
  std::string s(static_cast<std::size_t>(uniform(rng, min_len, max_len)), ' ');
  for (char& c : s) c = kTextCharset[static_cast<std::size_t>(uniform(rng, 0, int(kTextCharset.size()) - 1))];
  return s;
}

// A valid object landmark whose text fields fit (no abbreviation), some slots empty.
inline ObjectLandmark random_object(std::mt19937& rng) {
  ObjectLandmark o;
  o.id = uniform(rng, 0, 999);
  o.name = random_word(rng, 1, 8);
  o.length_cm = uniform(rng, 0, 999);
  o.width_cm = uniform(rng, 0, 999);
  o.height_cm = uniform(rng, 0, 999);
  for (auto& s : o.related) s = uniform(rng, 0, 9) < 3 ? "" : random_word(rng, 1, 8);
  o.room = random_word(rng, 1, 8);
  for (auto& s : o.attributes) s = uniform(rng, 0, 9) < 3 ? "" : random_word(rng, 1, 8);
  return o;
}

inline NavItem random_item(std::mt19937& rng, int length, int width, bool allow_placement) {
  static constexpr std::string_view kObjects = "abcefghijklmnopqrstuvxyzWD";
  NavItem it;
  it.number = uniform(rng, 0, 9);
  const int x = uniform(rng, 0, length), y = uniform(rng, 0, width);
  switch (uniform(rng, 0, allow_placement ? 3 : 2)) {
    case 0: {
      it.kind = 'w';
      int x1 = uniform(rng, 0, length), y1 = uniform(rng, 0, width);
      if (x1 == x && y1 == y) x1 = x == 0 ? 1 : x - 1;  // length >= 1 so that this is inside
      it.values = {x, y, x1, y1};
      break;
    }
    case 1:
      it.kind = 'd';
      it.values = {x, y, uniform(rng, 1, 9999), uniform(rng, 0, 1)};
      break;
    case 2:
      it.kind = kObjects[static_cast<std::size_t>(uniform(rng, 0, int(kObjects.size()) - 1))];
      it.values = {x, y, uniform(rng, 0, 9999), uniform(rng, 0, 9999)};
      break;
    default:
      it.kind = 'P';
      it.values = {x, y, uniform(rng, 0, 9999), uniform(rng, 0, 359)};
      break;
  }
  return it;
}

inline NavigationLandmark random_navigation(std::mt19937& rng) {
  NavigationLandmark n;
  n.room_length_cm = uniform(rng, 1, 9999);
  n.room_width_cm = uniform(rng, 1, 9999);
  const int count = uniform(rng, 0, static_cast<int>(kMaxNavItems));
  bool placed = false;
  for (int k = 0; k < count; ++k) {
    n.items.push_back(random_item(rng, n.room_length_cm, n.room_width_cm, !placed));
    placed = placed || n.items.back().kind == 'P';
  }
  return n;
}

}  // namespace qrl::payload::test

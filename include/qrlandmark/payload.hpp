// qrlandmark payload stage: the two payload formats of the paper (section 1.1, tables 1-3),
// encoded to their exact fixed-width text and parsed back strictly.
//
// Text read from a QR code is untrusted: parse() accepts only the exact grammar and reports the
// first violation with the field and byte offset. No exception escapes parse() for any input.
// The formats byte by byte, the charset, the abbreviation rule and the JSON: docs/payload.md.
#pragma once

#include <array>
#include <cstddef>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

namespace qrl::payload {

// ---------------------------------------------------------------- object landmark (table 1)
// "Ob_Mark:" id(3) name(8) "LLL*WWW*HHH" related(8,8,8 joined by ',') room(8) attrs(8,8,8) "000"
inline constexpr std::size_t kObjectPayloadBytes = 93;
inline constexpr int kTextField = 8;  // width of every name-like field

// Text fields (name, related, room, attributes) use the charset [A-Za-z0-9_-], case kept as given;
// no spaces inside (padding is spaces), no ',' or '*' (separators of the format).
struct ObjectLandmark {
  int id = 0;                                      // 0..999
  std::string name;                                // 1..8 characters once encoded (longer: abbreviated)
  int length_cm = 0, width_cm = 0, height_cm = 0;  // 0..999 each
  std::array<std::string, 3> related;              // related small objects; "" = unused slot
  std::string room;                                // 1..8 characters once encoded
  std::array<std::string, 3> attributes;           // other attributes; "" = unused slot
  bool operator==(const ObjectLandmark&) const = default;
};

// ---------------------------------------------------------------- navigation landmark (tables 2, 3)
// "xy:LLLL,WWWW" then items of 21 bytes (kind, digit, 4 x 4-digit cm numbers separated by ' '),
// then "000".
inline constexpr std::size_t kNavHeaderBytes = 12;
inline constexpr std::size_t kNavItemBytes = 21;
inline constexpr std::size_t kEndMarkerBytes = 3;

// Item kinds. Walls 'w' and doors 'd' as in the paper; an object uses the lowercase initial of its
// English name; an object whose initial is 'w' or 'd' uses the uppercase 'W' or 'D'; 'P' is the
// placement item (where the navigation landmark itself hangs; see docs/payload.md). A reader of the
// plain paper format sees 'P' as one more object, so the extension stays compatible.
//   wall       'w': start x, start y, end x, end y (cm; not both ends equal)
//   door       'd': centre x, centre y, width (cm, >= 1), orientation (kDoorNorthSouth/kDoorEastWest)
//   object     'a'-'z' except 'w','d', and 'W','D': centre x, centre y, half length (x), half width (y)
//   placement  'P': centre x, centre y, height of the landmark's centre above the floor (cm),
//                   facing 0..359 deg: direction of the landmark's z axis (out of the print) in the
//                   room frame, counter-clockwise from +x. At most one per payload.
// Every point (wall ends, door/object centres, placement position) lies inside the room.
enum class ItemKind { Wall, Door, Object, Placement };

// The kind a character stands for; nullopt for a character that is no item kind.
std::optional<ItemKind> item_kind_of(char kind);
// "wall", "door", "object", "placement".
const char* to_string(ItemKind kind);

struct NavItem {
  char kind = 'w';              // the kind character as written
  int number = 0;               // item digit 0..9
  std::array<int, 4> values{};  // the 4 groups, cm, 0..9999 each
  ItemKind item_kind() const;   // Object for any character that is not 'w', 'd' or 'P'
  bool operator==(const NavItem&) const = default;
};

// Door orientation (group 4 of a door): 0000 north-south, 0001 east-west. Room frame: x along the
// room length (east), y along the width (north), origin at the room's south-west corner.
inline constexpr int kDoorNorthSouth = 0;  // door opening spans along y: it sits in a wall parallel to y
inline constexpr int kDoorEastWest = 1;    // door opening spans along x: it sits in a wall parallel to x

struct NavigationLandmark {
  int room_length_cm = 0;      // along x, 1..9999
  int room_width_cm = 0;       // along y, 1..9999
  std::vector<NavItem> items;  // at most kMaxNavItems
  bool operator==(const NavigationLandmark&) const = default;
};

using Payload = std::variant<ObjectLandmark, NavigationLandmark>;

// ---------------------------------------------------------------- limits of the standard
// The QR code of the standard holds at most this many bytes (version 10, error correction M, byte
// mode; see docs/landmark.md and docs/payload.md), hence at most kMaxNavItems items.
inline constexpr std::size_t kMaxPayloadBytes = 213;
inline constexpr std::size_t kMaxNavItems =
    (kMaxPayloadBytes - kNavHeaderBytes - kEndMarkerBytes) / kNavItemBytes;  // 9

// ---------------------------------------------------------------- errors as values
struct ParseError {
  static constexpr std::size_t kNoOffset = static_cast<std::size_t>(-1);  // errors in JSON input
  std::string field;              // e.g. "name", "size.length", "item[2].values[1]", "end"
  std::size_t offset = 0;         // byte offset into the text where the violation starts, or kNoOffset
  std::string message;            // what is wrong, e.g. "expected a digit, found 'x' (0x78)"
  std::string to_string() const;  // "field 'name' at byte 11: ...", or "field 'name': ..."
};

template <class T>
struct Result {
  std::optional<T> value;
  ParseError error;  // meaningful only when !value
  explicit operator bool() const { return value.has_value(); }
};

struct Encoded {
  std::string text;                   // the exact payload text
  std::vector<std::string> warnings;  // e.g. "name 'refrigerator' abbreviated to 'refrgrtr'"
};

// Deterministic abbreviation of a name to at most `width` characters (docs/payload.md): (1) drop
// the vowels a/e/i/o/u (either case) from the right, keeping the first letter of every word (words
// are separated by '_' or '-'), until it fits; (2) then shorten the longest word (leftmost of
// equals) by its last letter, words keeping at least 1 letter; (3) then drop separators from the
// right, then truncate. "refrigerator" -> "refrgrtr", "dishwasher_tablets" -> "dsh_tblt".
// Names that already fit are returned unchanged.
std::string abbreviate(std::string_view name, int width = kTextField);

// Encoders validate every field (range, charset, counts) and fail with a ParseError whose
// field names the bad input (offset = byte offset the field would have in the text).
Result<Encoded> encode(const ObjectLandmark& landmark);
Result<Encoded> encode(const NavigationLandmark& landmark);
Result<Encoded> encode(const Payload& payload);

// Strict parsers.
Result<ObjectLandmark> parse_object(std::string_view text);
Result<NavigationLandmark> parse_navigation(std::string_view text);
Result<Payload> parse(std::string_view text);  // dispatches on the start marker

// ---------------------------------------------------------------- JSON (schema in docs/payload.md)
// Keys mirror the struct members (cm as in the payload), plus "kind": "object" | "navigation" and,
// per item, an informative "type": "wall" | "door" | "object" | "placement".
nlohmann::json to_json(const ObjectLandmark& landmark);
nlohmann::json to_json(const NavigationLandmark& landmark);
nlohmann::json to_json(const NavItem& item);
nlohmann::json to_json(const Payload& payload);
// Strict: missing, unknown or mistyped keys and every value encode() would refuse are errors whose
// field is the JSON path (e.g. "items[2].values[3]", offset kNoOffset). Names longer than 8
// characters are accepted as they are (encode() abbreviates them with a warning). Never throws.
Result<Payload> from_json(const nlohmann::json& json);

// ---------------------------------------------------------------- command-line flag specs
// Shared by `qrlandmark payload encode` and `qrlandmark generate`. Errors name the spec and the
// position in it (ParseError::offset is the byte offset into the spec).
// "60x70x180": length x width x height in cm, 0..999 each.
Result<std::array<int, 3>> parse_size_spec(std::string_view spec);
// "500x400": room length (x) x width (y) in cm, 1..9999 each.
Result<std::pair<int, int>> parse_room_spec(std::string_view spec);
// "w1:0,0,500,0", "d1:250,0,90,0", "b1:100,200,50,30", "P1:250,0,150,90": kind, digit, ':', then
// 4 comma-separated cm numbers (0..9999), checked as far as possible without the room.
Result<NavItem> parse_item_spec(std::string_view spec);
// "cup,bottle,milk" -> {"cup", "bottle", "milk"}; "" -> {}; spaces around items are trimmed and an
// empty item ("cup,,milk") is an empty slot. Throws qrl::UsageError when there are more than
// `max_items` items, naming the list and the byte offset of the first extra item.
std::vector<std::string> split_list(std::string_view list, std::size_t max_items = 3);

}  // namespace qrl::payload

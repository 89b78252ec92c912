// qrlandmark payload stage: the two payload formats of the paper (section 1.1, tables 1-3),
// encoded to their exact fixed-width text and parsed back strictly.
//
// Text read from a QR code is untrusted: parse() accepts only the exact grammar and reports the
// first violation with the field and byte offset. No exception escapes parse() for any input.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace qrl::payload {

// ---------------------------------------------------------------- object landmark (table 1)
// "Ob_Mark:" id(3) name(8) "LLL*WWW*HHH" related(8,8,8 joined by ',') room(8) attrs(8,8,8) "000"
inline constexpr std::size_t kObjectPayloadBytes = 93;
inline constexpr int kTextField = 8;  // width of every name-like field

struct ObjectLandmark {
  int id = 0;                                // 0..999
  std::string name;                          // 1..8 characters once encoded
  int length_cm = 0, width_cm = 0, height_cm = 0;  // 0..999 each
  std::array<std::string, 3> related;        // related small objects; "" = unused slot
  std::string room;                          // 1..8 characters once encoded
  std::array<std::string, 3> attributes;     // other attributes; "" = unused slot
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
// placement item (where the navigation landmark itself hangs; see docs/landmark.md). A reader of the
// plain paper format sees 'P' as one more object, so the extension stays compatible.
enum class ItemKind { Wall, Door, Object, Placement };

struct NavItem {
  char kind = 'w';                 // the kind character as written
  int number = 0;                  // item digit 0..9
  std::array<int, 4> values{};     // the 4 groups, cm, 0..9999 each
  ItemKind item_kind() const;
  bool operator==(const NavItem&) const = default;
};

// Door orientation (group 4 of a door): 0000 north-south, 0001 east-west. Room frame: x along the
// room length (east), y along the width (north), origin at the room's south-west corner.
inline constexpr int kDoorNorthSouth = 0;  // door opening spans along y: it sits in a wall parallel to y
inline constexpr int kDoorEastWest = 1;    // door opening spans along x: it sits in a wall parallel to x

struct NavigationLandmark {
  int room_length_cm = 0;          // along x, 1..9999
  int room_width_cm = 0;           // along y, 1..9999
  std::vector<NavItem> items;      // at most kMaxNavItems
  bool operator==(const NavigationLandmark&) const = default;
};

using Payload = std::variant<ObjectLandmark, NavigationLandmark>;

// ---------------------------------------------------------------- limits of the standard
// The QR code of the standard holds at most this many bytes (version 10, error correction M, byte
// mode; see docs/landmark.md for why), hence at most kMaxNavItems items.
inline constexpr std::size_t kMaxPayloadBytes = 213;
inline constexpr std::size_t kMaxNavItems =
    (kMaxPayloadBytes - kNavHeaderBytes - kEndMarkerBytes) / kNavItemBytes;  // 9

// ---------------------------------------------------------------- errors as values
struct ParseError {
  std::string field;        // e.g. "name", "size.length", "item[2].values[1]", "end"
  std::size_t offset = 0;   // byte offset into the text where the violation starts
  std::string message;      // what is wrong, e.g. "expected a digit, found 'x' (0x78)"
  std::string to_string() const;  // "field 'name' at byte 11: ..."
};

template <class T>
struct Result {
  std::optional<T> value;
  ParseError error;  // meaningful only when !value
  explicit operator bool() const { return value.has_value(); }
};

struct Encoded {
  std::string text;                    // the exact payload text
  std::vector<std::string> warnings;   // e.g. "name 'refrigerator' abbreviated to 'rfrgrtr'"
};

// Deterministic abbreviation of a name to at most `width` characters (documented in
// docs/landmark.md). Names that already fit are returned unchanged.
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

}  // namespace qrl::payload

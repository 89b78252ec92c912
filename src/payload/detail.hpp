// Internal helpers of the payload stage, shared by the codec, the JSON mapping and the flag specs.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "qrlandmark/payload.hpp"

namespace qrl::payload::detail {

inline constexpr std::string_view kObjectStart = "Ob_Mark:";
inline constexpr std::string_view kNavStart = "xy:";
inline constexpr std::string_view kEndMarker = "000";

// Object landmark layout: byte offset of each field (docs/payload.md, table "object landmark").
inline constexpr std::size_t kIdOffset = 8;
inline constexpr std::size_t kNameOffset = 11;
inline constexpr std::size_t kSizeOffset = 19;
inline constexpr std::size_t kRelatedOffset = 30;
inline constexpr std::size_t kRoomOffset = 56;
inline constexpr std::size_t kAttributesOffset = 64;
inline constexpr std::size_t kObjectEndOffset = 90;
constexpr std::size_t size_offset(int i) { return kSizeOffset + 4 * static_cast<std::size_t>(i); }
constexpr std::size_t slot_offset(std::size_t base, int i) { return base + 9 * static_cast<std::size_t>(i); }

// Navigation landmark layout.
inline constexpr std::size_t kRoomLengthOffset = 3;
inline constexpr std::size_t kRoomWidthOffset = 8;
constexpr std::size_t item_offset(std::size_t k) { return kNavHeaderBytes + kNavItemBytes * k; }
constexpr std::size_t value_offset(std::size_t k, int j) {
  return item_offset(k) + 2 + 5 * static_cast<std::size_t>(j);
}

inline constexpr int kMaxSize = 999;    // 3-digit cm sizes and the id
inline constexpr int kMaxValue = 9999;  // 4-digit cm numbers
inline constexpr int kMaxFacing = 359;  // placement facing, whole degrees

inline bool is_digit(char c) { return c >= '0' && c <= '9'; }
inline bool is_letter(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); }
// The charset of text fields: ASCII letters, digits, '_' and '-'.
inline bool is_text_char(char c) { return is_letter(c) || is_digit(c) || c == '_' || c == '-'; }

// "'x' (0x78)", "a space (0x20)", "control byte 0x0A", "non-ASCII byte 0xC3".
std::string describe_byte(unsigned char c);
// The value in single quotes with control and non-ASCII bytes escaped as \xNN (safe to print).
std::string quote(std::string_view s);
// Index of the first character of `s` outside the text charset, or npos.
std::size_t find_bad_text_char(std::string_view s);

const char* size_name(int i);                                 // "length", "width", "height"
std::string item_field(std::size_t k);                        // "item[k]"
std::string item_field(std::size_t k, std::string_view sub);  // "item[k].sub"
std::string value_name(int j);                                // "values[j]"
// What group j (0..3) of an item of `kind` means, e.g. "start x" for a wall's group 0.
const char* value_role(ItemKind kind, int j);

// What is wrong with one item, and where: the kind character, the number, or values[0..3].
struct ItemIssue {
  enum class Where { Kind, Number, Value };
  Where where = Where::Kind;
  int value = 0;  // index 0..3 when where == Value
  std::string message;
};
// Checks everything about one item that does not depend on the other items: kind, number, value
// ranges, the kind's own rules and, when room_length_cm > 0, that its points lie inside the room.
std::optional<ItemIssue> check_item(const NavItem& item, int room_length_cm, int room_width_cm);

template <class T>
Result<T> ok(T value) {
  Result<T> r;
  r.value = std::move(value);
  return r;
}
template <class T>
Result<T> fail(ParseError error) {
  Result<T> r;
  r.error = std::move(error);
  return r;
}
template <class T>
Result<T> fail(std::string field, std::size_t offset, std::string message) {
  return fail<T>(ParseError{std::move(field), offset, std::move(message)});
}

}  // namespace qrl::payload::detail

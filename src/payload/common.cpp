// Vocabulary of the payload stage: item kinds, errors, byte descriptions, item checks, abbreviation.
#include <cstdio>
#include <vector>

#include "payload/detail.hpp"

namespace qrl::payload {

std::optional<ItemKind> item_kind_of(char kind) {
  switch (kind) {
    case 'w':
      return ItemKind::Wall;
    case 'd':
      return ItemKind::Door;
    case 'P':
      return ItemKind::Placement;
    case 'W':
    case 'D':
      return ItemKind::Object;  // objects whose initial collides with wall/door
    default:
      if (kind >= 'a' && kind <= 'z') return ItemKind::Object;
      return std::nullopt;  // other capitals are reserved for future extensions
  }
}

const char* to_string(ItemKind kind) {
  switch (kind) {
    case ItemKind::Wall:
      return "wall";
    case ItemKind::Door:
      return "door";
    case ItemKind::Object:
      return "object";
    case ItemKind::Placement:
      return "placement";
  }
  return "object";
}

ItemKind NavItem::item_kind() const { return item_kind_of(kind).value_or(ItemKind::Object); }

std::string ParseError::to_string() const {
  if (offset == kNoOffset) return "field '" + field + "': " + message;
  return "field '" + field + "' at byte " + std::to_string(offset) + ": " + message;
}

std::string abbreviate(std::string_view name, int width) {
  const std::size_t w = width > 0 ? static_cast<std::size_t>(width) : 0;
  if (name.size() <= w) return std::string(name);
  auto is_separator = [](char c) { return c == '_' || c == '-'; };
  auto is_vowel = [](char c) { return std::string_view("aeiouAEIOU").find(c) != std::string_view::npos; };
  // Step 1: drop vowels from the right; a word's first letter stays so that words remain readable.
  std::string s(name);
  for (std::size_t i = s.size(); i-- > 1 && s.size() > w;) {
    if (is_vowel(s[i]) && !is_separator(s[i - 1])) s.erase(i, 1);
  }
  if (s.size() <= w) return s;
  // Step 2: shorten the longest word (the leftmost of equals) by its last letter, so that every word
  // keeps its start: "dshwshr_tblts" -> "dsh_tblt" rather than "dshwshr".
  std::vector<std::string> words(1);
  std::string separators;
  for (char c : s) {
    if (is_separator(c)) {
      separators += c;
      words.emplace_back();
    } else {
      words.back() += c;
    }
  }
  std::size_t total = s.size();
  while (total > w) {
    std::size_t longest = 0;
    for (std::size_t i = 1; i < words.size(); ++i) {
      if (words[i].size() > words[longest].size()) longest = i;
    }
    if (words[longest].size() <= 1) break;
    words[longest].pop_back();
    --total;
  }
  // Step 3 (many one-letter words): drop separators from the right, then truncate.
  while (total > w && !separators.empty()) {
    words[words.size() - 2] += words.back();
    words.pop_back();
    separators.pop_back();
    --total;
  }
  std::string out = words[0];
  for (std::size_t i = 0; i < separators.size(); ++i) out += separators[i] + words[i + 1];
  if (out.size() > w) out.resize(w);
  return out;
}

namespace detail {

std::string describe_byte(unsigned char c) {
  char buf[32];
  if (c == ' ') {
    std::snprintf(buf, sizeof buf, "a space (0x20)");
  } else if (c > 0x20 && c < 0x7F) {
    std::snprintf(buf, sizeof buf, "'%c' (0x%02X)", c, c);
  } else if (c < 0x80) {
    std::snprintf(buf, sizeof buf, "control byte 0x%02X", c);
  } else {
    std::snprintf(buf, sizeof buf, "non-ASCII byte 0x%02X", c);
  }
  return buf;
}

std::string quote(std::string_view s) {
  std::string out = "'";
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c < 0x7F) {
      out += ch;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
    }
  }
  return out + "'";
}

std::size_t find_bad_text_char(std::string_view s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!is_text_char(s[i])) return i;
  }
  return std::string_view::npos;
}

const char* size_name(int i) {
  static constexpr const char* kNames[] = {"length", "width", "height"};
  return kNames[i];
}

std::string item_field(std::size_t k) { return "item[" + std::to_string(k) + "]"; }
std::string item_field(std::size_t k, std::string_view sub) { return item_field(k) + "." + std::string(sub); }
std::string value_name(int j) { return "values[" + std::to_string(j) + "]"; }

const char* value_role(ItemKind kind, int j) {
  static constexpr const char* kWall[] = {"start x", "start y", "end x", "end y"};
  static constexpr const char* kDoor[] = {"centre x", "centre y", "width", "orientation"};
  static constexpr const char* kObject[] = {"centre x", "centre y", "half length", "half width"};
  static constexpr const char* kPlacement[] = {"centre x", "centre y", "height", "facing"};
  switch (kind) {
    case ItemKind::Wall:
      return kWall[j];
    case ItemKind::Door:
      return kDoor[j];
    case ItemKind::Object:
      return kObject[j];
    case ItemKind::Placement:
      return kPlacement[j];
  }
  return kObject[j];
}

std::optional<ItemIssue> check_item(const NavItem& item, int room_length_cm, int room_width_cm) {
  using Where = ItemIssue::Where;
  const std::optional<ItemKind> kind = item_kind_of(item.kind);
  if (!kind) {
    return ItemIssue{Where::Kind, 0,
                     "unknown item kind " + describe_byte(static_cast<unsigned char>(item.kind)) +
                         ": expected 'w' (wall), 'd' (door), 'P' (placement), a lowercase object "
                         "initial, or 'W'/'D' (objects starting with w/d)"};
  }
  if (item.number < 0 || item.number > 9) {
    return ItemIssue{Where::Number, 0,
                     "item number must be a single digit 0..9, got " + std::to_string(item.number)};
  }
  const char* names[4];
  for (int j = 0; j < 4; ++j) names[j] = value_role(*kind, j);
  const std::string what = std::string(to_string(*kind)) + " ";
  const bool own_range = *kind == ItemKind::Door || *kind == ItemKind::Placement;  // group 4
  for (int j = 0; j < 4; ++j) {
    const int v = item.values[static_cast<std::size_t>(j)];
    if (j == 3 && own_range) continue;  // checked below with its own range
    if (v < 0 || v > kMaxValue) {
      return ItemIssue{Where::Value, j, what + names[j] + " must be 0..9999 cm, got " + std::to_string(v)};
    }
  }
  // Points of the item in the room: wall ends, or the centre/position of the other kinds.
  const bool in_room_check = room_length_cm > 0 && room_width_cm > 0;
  auto outside = [&](int j) -> std::optional<ItemIssue> {
    const int v = item.values[static_cast<std::size_t>(j)];
    const int limit = (j % 2 == 0) ? room_length_cm : room_width_cm;
    if (!in_room_check || v <= limit) return std::nullopt;
    return ItemIssue{Where::Value, j,
                     what + names[j] + " " + std::to_string(v) + " cm lies outside the room (" +
                         ((j % 2 == 0) ? "length " : "width ") + std::to_string(limit) + " cm)"};
  };
  const std::array<int, 4>& v = item.values;
  switch (*kind) {
    case ItemKind::Wall:
      for (int j = 0; j < 4; ++j) {
        if (auto issue = outside(j)) return issue;
      }
      if (v[0] == v[2] && v[1] == v[3]) {
        return ItemIssue{Where::Value, 2, "wall end point equals its start point: a wall needs a length"};
      }
      break;
    case ItemKind::Door:
      for (int j = 0; j < 2; ++j) {
        if (auto issue = outside(j)) return issue;
      }
      if (v[2] < 1) {
        return ItemIssue{Where::Value, 2, "door width must be 1..9999 cm, got " + std::to_string(v[2])};
      }
      if (v[3] != kDoorNorthSouth && v[3] != kDoorEastWest) {
        return ItemIssue{
            Where::Value, 3,
            "door orientation must be 0000 (north-south) or 0001 (east-west), got " + std::to_string(v[3])};
      }
      break;
    case ItemKind::Object:
      for (int j = 0; j < 2; ++j) {
        if (auto issue = outside(j)) return issue;
      }
      break;
    case ItemKind::Placement:
      for (int j = 0; j < 2; ++j) {
        if (auto issue = outside(j)) return issue;
      }
      if (v[3] < 0 || v[3] > kMaxFacing) {
        return ItemIssue{Where::Value, 3,
                         "placement facing must be 0..359 degrees, got " + std::to_string(v[3])};
      }
      break;
  }
  return std::nullopt;
}

}  // namespace detail
}  // namespace qrl::payload

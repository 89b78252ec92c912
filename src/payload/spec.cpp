// Command-line flag specs ("60x70x180", "500x400", "w1:0,0,500,0", "cup,bottle,milk").
#include "payload/detail.hpp"
#include "qrlandmark/common.hpp"

namespace qrl::payload {
namespace {

using detail::describe_byte;
using detail::fail;
using detail::ok;

class SpecReader {
 public:
  SpecReader(std::string_view spec, std::string_view what) : spec_(spec), what_(what) {}

  std::size_t pos() const { return pos_; }
  bool at_end() const { return pos_ >= spec_.size(); }
  char peek() const { return spec_[pos_]; }
  void advance() { ++pos_; }

  ParseError error(std::string field, std::size_t offset, const std::string& message) const {
    return ParseError{std::move(field), offset,
                      message + " in " + std::string(what_) + " " + detail::quote(spec_)};
  }
  std::string found() const {
    return at_end() ? "the end of the spec" : describe_byte(static_cast<unsigned char>(spec_[pos_]));
  }

  // A decimal number of 1+ digits in [lo, hi]; `role` names it in messages.
  std::optional<ParseError> number(const std::string& field, const std::string& role, int lo, int hi,
                                   int& out) {
    const std::size_t start = pos_;
    if (at_end() || !detail::is_digit(peek())) {
      return error(field, pos_, "expected the " + role + " (a whole number of cm), found " + found());
    }
    long long v = 0;
    while (!at_end() && detail::is_digit(peek())) {
      if (v <= hi) v = v * 10 + (peek() - '0');  // saturates: anything past hi is out of range anyway
      advance();
    }
    if (v < lo || v > hi) {
      return error(field, start,
                   role + " " + std::string(spec_.substr(start, pos_ - start)) + " is out of range " +
                       std::to_string(lo) + ".." + std::to_string(hi));
    }
    out = static_cast<int>(v);
    return std::nullopt;
  }

  std::optional<ParseError> separator(char c, const std::string& field, const std::string& where) {
    if (at_end() || peek() != c) {
      return error(field, pos_, "expected '" + std::string(1, c) + "' " + where + ", found " + found());
    }
    advance();
    return std::nullopt;
  }

  std::optional<ParseError> end(const std::string& field, const std::string& after) {
    if (at_end()) return std::nullopt;
    return error(field, pos_, "unexpected " + found() + " after the " + after);
  }

 private:
  std::string_view spec_;
  std::string_view what_;
  std::size_t pos_ = 0;
};

}  // namespace

Result<std::array<int, 3>> parse_size_spec(std::string_view spec) {
  SpecReader r(spec, "size spec (LxWxH cm)");
  std::array<int, 3> size{};
  for (int i = 0; i < 3; ++i) {
    const std::string name = detail::size_name(i);
    if (i > 0) {
      if (auto e = r.separator('x', "size", std::string("after the ") + detail::size_name(i - 1))) {
        return fail<std::array<int, 3>>(*e);
      }
    }
    if (auto e = r.number("size." + name, name, 0, detail::kMaxSize, size[static_cast<std::size_t>(i)])) {
      return fail<std::array<int, 3>>(*e);
    }
  }
  if (auto e = r.end("size", "height")) return fail<std::array<int, 3>>(*e);
  return ok(size);
}

Result<std::pair<int, int>> parse_room_spec(std::string_view spec) {
  using R = std::pair<int, int>;
  SpecReader r(spec, "room spec (LxW cm)");
  R room{};
  if (auto e = r.number("room.length", "room length", 1, detail::kMaxValue, room.first)) return fail<R>(*e);
  if (auto e = r.separator('x', "room", "after the room length")) return fail<R>(*e);
  if (auto e = r.number("room.width", "room width", 1, detail::kMaxValue, room.second)) return fail<R>(*e);
  if (auto e = r.end("room", "room width")) return fail<R>(*e);
  return ok(room);
}

Result<NavItem> parse_item_spec(std::string_view spec) {
  SpecReader r(spec, "item spec (KN:v1,v2,v3,v4)");
  NavItem item;
  if (r.at_end())
    return fail<NavItem>(r.error("item.kind", 0, "the spec is empty; expected e.g. 'w1:0,0,500,0'"));
  item.kind = r.peek();
  const std::optional<ItemKind> kind = item_kind_of(item.kind);
  if (!kind) return fail<NavItem>(r.error("item.kind", 0, detail::check_item(item, 0, 0)->message));
  r.advance();
  if (r.at_end() || !detail::is_digit(r.peek())) {
    return fail<NavItem>(
        r.error("item.number", r.pos(), "expected the item number (one digit), found " + r.found()));
  }
  item.number = r.peek() - '0';
  r.advance();
  if (!r.at_end() && detail::is_digit(r.peek())) {
    return fail<NavItem>(r.error("item.number", r.pos(), "the item number is a single digit 0..9"));
  }
  if (auto e = r.separator(':', "item", "after the kind and number")) return fail<NavItem>(*e);
  std::array<std::size_t, 4> at{};
  for (int j = 0; j < 4; ++j) {
    if (j > 0) {
      if (auto e = r.separator(',', "item", std::string("after the ") + detail::value_role(*kind, j - 1))) {
        return fail<NavItem>(*e);
      }
    }
    at[static_cast<std::size_t>(j)] = r.pos();
    const std::string field = "item." + detail::value_name(j);
    if (auto e = r.number(field, std::string(to_string(*kind)) + " " + detail::value_role(*kind, j), 0,
                          detail::kMaxValue, item.values[static_cast<std::size_t>(j)])) {
      return fail<NavItem>(*e);
    }
  }
  if (auto e = r.end("item", std::string(to_string(*kind)) + " " + detail::value_role(*kind, 3))) {
    return fail<NavItem>(*e);
  }
  if (auto issue = detail::check_item(item, 0, 0)) {
    return fail<NavItem>(r.error("item." + detail::value_name(issue->value),
                                 at[static_cast<std::size_t>(issue->value)], issue->message));
  }
  return ok(item);
}

std::vector<std::string> split_list(std::string_view list, std::size_t max_items) {
  auto trim = [](std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
  };
  std::vector<std::string> out;
  if (trim(list).empty()) return out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = list.find(',', start);
    const std::size_t stop = comma == std::string_view::npos ? list.size() : comma;
    if (out.size() == max_items) {
      throw UsageError("list " + detail::quote(list) + " has more than " + std::to_string(max_items) +
                       " items (the first extra one starts at byte " + std::to_string(start) + ")");
    }
    out.emplace_back(trim(list.substr(start, stop - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace qrl::payload

// Encoders and strict parsers of the two payload formats (paper section 1.1, docs/payload.md).
//
// The parsers read left to right with a cursor and report the first violation in byte order;
// they only index within bounds and never call anything that throws, except allocation, which the
// public entry points catch as a last resort.
#include <new>

#include "payload/detail.hpp"

namespace qrl::payload {
namespace {

using detail::describe_byte;
using detail::fail;
using detail::ok;
using detail::quote;

// ---------------------------------------------------------------- parsing

class Reader {
 public:
  explicit Reader(std::string_view text) : text_(text) {}

  std::size_t pos() const { return pos_; }
  bool at_end() const { return pos_ >= text_.size(); }
  char peek() const { return text_[pos_]; }
  void advance() { ++pos_; }
  // Set when the error is about the text's length (truncated, trailing bytes).
  bool length_error() const { return length_error_; }

  // The literal `lit` (a marker); `what` names it in messages.
  std::optional<ParseError> literal(std::string_view lit, const std::string& field, std::string_view what) {
    for (std::size_t i = 0; i < lit.size(); ++i) {
      if (at_end()) return truncated(field, what);
      if (text_[pos_] != lit[i]) {
        return ParseError{field, pos_,
                          "expected " + std::string(what) + ", found " + byte_at(pos_) +
                              (i > 0 ? " after '" + std::string(lit.substr(0, i)) + "'" : "")};
      }
      ++pos_;
    }
    return std::nullopt;
  }

  // A fixed-width decimal number of `n` digits.
  std::optional<ParseError> digits(std::size_t n, const std::string& field, int& out) {
    int v = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (at_end()) return truncated(field, "a " + std::to_string(n) + "-digit number");
      const char c = text_[pos_];
      if (!detail::is_digit(c)) {
        return ParseError{
            field, pos_, "expected a digit (" + std::to_string(n) + "-digit number), found " + byte_at(pos_)};
      }
      v = v * 10 + (c - '0');
      ++pos_;
    }
    out = v;
    return std::nullopt;
  }

  // One separator byte.
  std::optional<ParseError> separator(char c, const std::string& field, const std::string& where) {
    if (at_end()) return truncated(field, "the separator '" + std::string(1, c) + "' " + where);
    if (text_[pos_] != c) {
      return ParseError{
          field, pos_,
          "expected the separator '" + std::string(1, c) + "' " + where + ", found " + byte_at(pos_)};
    }
    ++pos_;
    return std::nullopt;
  }

  // An 8-byte text field: charset characters, left-aligned, padded with trailing spaces.
  std::optional<ParseError> text_field(const std::string& field, bool required, std::string& out) {
    const std::size_t start = pos_;
    std::size_t first_space = std::string_view::npos;  // index of the padding run's first space
    for (std::size_t i = 0; i < static_cast<std::size_t>(kTextField); ++i) {
      if (at_end()) return truncated(field, "an 8-byte text field");
      const char c = text_[pos_];
      if (c == ' ') {
        if (first_space == std::string_view::npos) first_space = i;
      } else if (!detail::is_text_char(c)) {
        return ParseError{field, pos_,
                          byte_at(pos_) + " is not allowed in a text field (letters, digits, '_', '-')"};
      } else if (first_space != std::string_view::npos) {
        const std::size_t at = start + first_space;
        return ParseError{
            field, at,
            std::string(first_space == 0 ? "the field starts with a space" : "a space inside the text") +
                " (byte " + std::to_string(at) + ", before " + byte_at(pos_) + " at byte " +
                std::to_string(pos_) + "): text is left-aligned and padded with spaces at the end"};
      }
      ++pos_;
    }
    if (first_space == 0 && required) {
      return ParseError{field, start, "the " + field + " is empty (8 spaces); it needs 1..8 characters"};
    }
    out.assign(text_.substr(start, first_space == std::string_view::npos ? kTextField : first_space));
    return std::nullopt;
  }

  // After the end marker nothing may follow.
  std::optional<ParseError> expect_end() {
    if (at_end()) return std::nullopt;
    length_error_ = true;
    return ParseError{"end", pos_,
                      std::to_string(text_.size() - pos_) + " trailing byte(s) after the end marker '000', " +
                          "starting with " + byte_at(pos_)};
  }

  ParseError truncated(const std::string& field, std::string_view expected) {
    length_error_ = true;
    return ParseError{
        field, text_.size(),
        "the text ends after " + std::to_string(text_.size()) + " bytes; expected " + std::string(expected)};
  }

  std::string byte_at(std::size_t i) const { return describe_byte(static_cast<unsigned char>(text_[i])); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  bool length_error_ = false;
};

// A misaligned field is usually a wrong length: say so next to the first violation.
template <class T>
Result<T> with_length_hint(ParseError e, const Reader& r, std::string_view text, bool navigation) {
  if (!r.length_error()) {
    if (!navigation && text.size() != kObjectPayloadBytes) {
      e.message +=
          " (the text is " + std::to_string(text.size()) + " bytes; an object payload is exactly 93)";
    } else if (navigation && (text.size() < kNavHeaderBytes + kEndMarkerBytes ||
                              (text.size() - kNavHeaderBytes - kEndMarkerBytes) % kNavItemBytes != 0)) {
      e.message += " (the text is " + std::to_string(text.size()) +
                   " bytes; a navigation payload is 15 + 21 x (number of items) bytes)";
    }
  }
  return fail<T>(std::move(e));
}

Result<ObjectLandmark> parse_object_impl(std::string_view text) {
  Reader r(text);
  ObjectLandmark o;
  auto bad = [&](ParseError e) { return with_length_hint<ObjectLandmark>(std::move(e), r, text, false); };
  if (auto e = r.literal(detail::kObjectStart, "start", "the start marker 'Ob_Mark:'")) return bad(*e);
  if (auto e = r.digits(3, "id", o.id)) return bad(*e);
  if (auto e = r.text_field("name", true, o.name)) return bad(*e);
  int* sizes[3] = {&o.length_cm, &o.width_cm, &o.height_cm};
  for (int i = 0; i < 3; ++i) {
    if (i > 0) {
      const std::string where =
          std::string("between ") + detail::size_name(i - 1) + " and " + detail::size_name(i);
      if (auto e = r.separator('*', "size", where)) return bad(*e);
    }
    if (auto e = r.digits(3, std::string("size.") + detail::size_name(i), *sizes[i])) return bad(*e);
  }
  auto slots = [&](const char* name, std::array<std::string, 3>& out) -> std::optional<ParseError> {
    for (int i = 0; i < 3; ++i) {
      const std::string field = std::string(name) + "[" + std::to_string(i) + "]";
      if (i > 0) {
        const std::string where = "after " + std::string(name) + "[" + std::to_string(i - 1) + "]";
        if (auto e = r.separator(',', name, where)) return e;
      }
      if (auto e = r.text_field(field, false, out[static_cast<std::size_t>(i)])) return e;
    }
    return std::nullopt;
  };
  if (auto e = slots("related", o.related)) return bad(*e);
  if (auto e = r.text_field("room", true, o.room)) return bad(*e);
  if (auto e = slots("attributes", o.attributes)) return bad(*e);
  if (auto e = r.literal(detail::kEndMarker, "end", "the end marker '000'")) return bad(*e);
  if (auto e = r.expect_end()) return bad(*e);
  return ok(std::move(o));
}

Result<NavigationLandmark> parse_navigation_impl(std::string_view text) {
  Reader r(text);
  NavigationLandmark nav;
  auto bad = [&](ParseError e) { return with_length_hint<NavigationLandmark>(std::move(e), r, text, true); };
  if (auto e = r.literal(detail::kNavStart, "start", "the start marker 'xy:'")) return bad(*e);
  if (auto e = r.digits(4, "room.length", nav.room_length_cm)) return bad(*e);
  if (nav.room_length_cm < 1) {
    return bad({"room.length", detail::kRoomLengthOffset, "room length must be 1..9999 cm, found 0000"});
  }
  if (auto e = r.separator(',', "room", "between room length and width")) return bad(*e);
  if (auto e = r.digits(4, "room.width", nav.room_width_cm)) return bad(*e);
  if (nav.room_width_cm < 1) {
    return bad({"room.width", detail::kRoomWidthOffset, "room width must be 1..9999 cm, found 0000"});
  }
  std::optional<std::size_t> placement;  // index of the placement item
  for (std::size_t k = 0;; ++k) {
    if (r.at_end()) return bad(r.truncated("end", "an item or the end marker '000'"));
    const std::size_t start = r.pos();
    const char c = r.peek();
    if (detail::is_digit(c)) break;  // an item starts with a letter, the end marker with a digit
    if (!detail::is_letter(c)) {
      return bad({detail::item_field(k, "kind"), start,
                  "expected an item kind letter or the end marker '000', found " + r.byte_at(start)});
    }
    if (k == kMaxNavItems) {
      return bad({"items", start, "a 10th item: at most 9 items fit the standard's QR code (213 bytes)"});
    }
    NavItem item;
    item.kind = c;
    const std::optional<ItemKind> kind = item_kind_of(c);
    if (!kind) {
      return bad({detail::item_field(k, "kind"), start, detail::check_item(item, 0, 0)->message});
    }
    if (*kind == ItemKind::Placement) {
      if (placement) {
        return bad({detail::item_field(k, "kind"), start,
                    "a second placement item 'P' (the first is item[" + std::to_string(*placement) +
                        "]); at most one is allowed"});
      }
      placement = k;
    }
    r.advance();  // the kind byte, checked above
    if (auto e = r.digits(1, detail::item_field(k, "number"), item.number)) return bad(*e);
    for (int j = 0; j < 4; ++j) {
      if (j > 0) {
        const std::string where = "between " + detail::value_name(j - 1) + " and " + detail::value_name(j);
        if (auto e = r.separator(' ', detail::item_field(k), where)) return bad(*e);
      }
      if (auto e = r.digits(4, detail::item_field(k, detail::value_name(j)),
                            item.values[static_cast<std::size_t>(j)])) {
        return bad(*e);
      }
    }
    if (auto issue = detail::check_item(item, nav.room_length_cm, nav.room_width_cm)) {
      return bad({detail::item_field(k, detail::value_name(issue->value)),
                  detail::value_offset(k, issue->value), issue->message});
    }
    nav.items.push_back(item);
  }
  if (auto e = r.literal(detail::kEndMarker, "end", "the end marker '000'")) return bad(*e);
  if (auto e = r.expect_end()) return bad(*e);
  return ok(std::move(nav));
}

// ---------------------------------------------------------------- encoding

void append_number(std::string& out, int v, int digits) {
  std::string s = std::to_string(v);
  out.append(static_cast<std::size_t>(digits) - s.size(), '0');
  out += s;
}

// One 8-byte text field: validated, abbreviated when longer (with a warning), padded.
std::optional<ParseError> append_text(std::string& out, std::vector<std::string>& warnings,
                                      std::string_view value, const std::string& field, std::size_t offset,
                                      bool required) {
  if (value.empty()) {
    if (required) return ParseError{field, offset, "the " + field + " is empty; it needs 1..8 characters"};
    out.append(kTextField, ' ');
    return std::nullopt;
  }
  if (const std::size_t i = detail::find_bad_text_char(value); i != std::string_view::npos) {
    return ParseError{field, offset,
                      quote(value) + ": " + describe_byte(static_cast<unsigned char>(value[i])) +
                          " at index " + std::to_string(i) +
                          " is not allowed in a text field (letters, digits, '_', '-')"};
  }
  std::string text(value);
  if (text.size() > static_cast<std::size_t>(kTextField)) {
    text = abbreviate(value);
    warnings.push_back(field + " " + quote(value) + " abbreviated to " + quote(text));
  }
  out += text;
  out.append(static_cast<std::size_t>(kTextField) - text.size(), ' ');
  return std::nullopt;
}

Result<Encoded> encode_object_impl(const ObjectLandmark& o) {
  Encoded enc;
  std::string& t = enc.text;
  t.reserve(kObjectPayloadBytes);
  t += detail::kObjectStart;
  if (o.id < 0 || o.id > detail::kMaxSize) {
    return fail<Encoded>("id", detail::kIdOffset, "id must be 0..999, got " + std::to_string(o.id));
  }
  append_number(t, o.id, 3);
  if (auto e = append_text(t, enc.warnings, o.name, "name", detail::kNameOffset, true))
    return fail<Encoded>(*e);
  const int sizes[3] = {o.length_cm, o.width_cm, o.height_cm};
  for (int i = 0; i < 3; ++i) {
    if (sizes[i] < 0 || sizes[i] > detail::kMaxSize) {
      return fail<Encoded>(
          std::string("size.") + detail::size_name(i), detail::size_offset(i),
          std::string(detail::size_name(i)) + " must be 0..999 cm, got " + std::to_string(sizes[i]));
    }
    if (i > 0) t += '*';
    append_number(t, sizes[i], 3);
  }
  auto slots = [&](const char* name, const std::array<std::string, 3>& values,
                   std::size_t base) -> std::optional<ParseError> {
    for (int i = 0; i < 3; ++i) {
      if (i > 0) t += ',';
      const std::string field = std::string(name) + "[" + std::to_string(i) + "]";
      if (auto e = append_text(t, enc.warnings, values[static_cast<std::size_t>(i)], field,
                               detail::slot_offset(base, i), false)) {
        return e;
      }
    }
    return std::nullopt;
  };
  if (auto e = slots("related", o.related, detail::kRelatedOffset)) return fail<Encoded>(*e);
  if (auto e = append_text(t, enc.warnings, o.room, "room", detail::kRoomOffset, true))
    return fail<Encoded>(*e);
  if (auto e = slots("attributes", o.attributes, detail::kAttributesOffset)) return fail<Encoded>(*e);
  t += detail::kEndMarker;
  return ok(std::move(enc));
}

Result<Encoded> encode_navigation_impl(const NavigationLandmark& nav) {
  Encoded enc;
  std::string& t = enc.text;
  t += detail::kNavStart;
  if (nav.room_length_cm < 1 || nav.room_length_cm > detail::kMaxValue) {
    return fail<Encoded>("room.length", detail::kRoomLengthOffset,
                         "room length must be 1..9999 cm, got " + std::to_string(nav.room_length_cm));
  }
  append_number(t, nav.room_length_cm, 4);
  t += ',';
  if (nav.room_width_cm < 1 || nav.room_width_cm > detail::kMaxValue) {
    return fail<Encoded>("room.width", detail::kRoomWidthOffset,
                         "room width must be 1..9999 cm, got " + std::to_string(nav.room_width_cm));
  }
  append_number(t, nav.room_width_cm, 4);
  if (nav.items.size() > kMaxNavItems) {
    return fail<Encoded>(
        "items", detail::item_offset(kMaxNavItems),
        std::to_string(nav.items.size()) + " items: at most 9 fit the standard's QR code (213 bytes)");
  }
  std::optional<std::size_t> placement;
  for (std::size_t k = 0; k < nav.items.size(); ++k) {
    const NavItem& item = nav.items[k];
    const auto issue = detail::check_item(item, nav.room_length_cm, nav.room_width_cm);
    using Where = detail::ItemIssue::Where;
    if (issue && issue->where == Where::Kind) {
      return fail<Encoded>(detail::item_field(k, "kind"), detail::item_offset(k), issue->message);
    }
    if (item.item_kind() == ItemKind::Placement) {
      if (placement) {
        return fail<Encoded>(detail::item_field(k, "kind"), detail::item_offset(k),
                             "a second placement item 'P' (the first is item[" + std::to_string(*placement) +
                                 "]); at most one is allowed");
      }
      placement = k;
    }
    if (issue && issue->where == Where::Number) {
      return fail<Encoded>(detail::item_field(k, "number"), detail::item_offset(k) + 1, issue->message);
    }
    if (issue) {
      return fail<Encoded>(detail::item_field(k, detail::value_name(issue->value)),
                           detail::value_offset(k, issue->value), issue->message);
    }
    t += item.kind;
    t += static_cast<char>('0' + item.number);
    for (int j = 0; j < 4; ++j) {
      if (j > 0) t += ' ';
      append_number(t, item.values[static_cast<std::size_t>(j)], 4);
    }
  }
  t += detail::kEndMarker;
  return ok(std::move(enc));
}

// Last resort against allocation failure: nothing escapes the public entry points.
template <class T, class F>
Result<T> guarded(F&& f) {
  try {
    return f();
  } catch (const std::bad_alloc&) {
    return fail<T>("internal", 0, "out of memory");
  } catch (...) {
    return fail<T>("internal", 0, "unexpected internal error");
  }
}

}  // namespace

Result<Encoded> encode(const ObjectLandmark& landmark) {
  return guarded<Encoded>([&] { return encode_object_impl(landmark); });
}

Result<Encoded> encode(const NavigationLandmark& landmark) {
  return guarded<Encoded>([&] { return encode_navigation_impl(landmark); });
}

Result<Encoded> encode(const Payload& payload) {
  return std::visit([](const auto& p) { return encode(p); }, payload);
}

Result<ObjectLandmark> parse_object(std::string_view text) {
  return guarded<ObjectLandmark>([&] { return parse_object_impl(text); });
}

Result<NavigationLandmark> parse_navigation(std::string_view text) {
  return guarded<NavigationLandmark>([&] { return parse_navigation_impl(text); });
}

Result<Payload> parse(std::string_view text) {
  return guarded<Payload>([&]() -> Result<Payload> {
    if (!text.empty() && text[0] == detail::kObjectStart[0]) {
      auto r = parse_object_impl(text);
      if (!r) return fail<Payload>(std::move(r.error));
      return ok<Payload>(std::move(*r.value));
    }
    if (!text.empty() && text[0] == detail::kNavStart[0]) {
      auto r = parse_navigation_impl(text);
      if (!r) return fail<Payload>(std::move(r.error));
      return ok<Payload>(std::move(*r.value));
    }
    const std::string found =
        text.empty() ? "an empty text" : describe_byte(static_cast<unsigned char>(text[0]));
    return fail<Payload>("start", 0,
                         "expected the start marker 'Ob_Mark:' (object landmark) or 'xy:' (navigation "
                         "landmark), found " +
                             found);
  });
}

}  // namespace qrl::payload

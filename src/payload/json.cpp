// JSON mirror of the payload structs (schema in docs/payload.md). from_json is as strict as the
// parser: every key is required and typed, unknown keys are refused, and the values go through the
// encoder's checks so that whatever from_json accepts also encodes.
#include <climits>
#include <cstdint>
#include <initializer_list>
#include <nlohmann/json.hpp>

#include "payload/detail.hpp"

namespace qrl::payload {
namespace {

using detail::fail;
using detail::ok;
using nlohmann::json;

constexpr std::size_t kNoOffset = ParseError::kNoOffset;

ParseError json_error(std::string path, std::string message) {
  return ParseError{std::move(path), kNoOffset, std::move(message)};
}

// A short rendering of an offending JSON value for messages.
std::string show(const json& v) {
  std::string s = v.dump(-1, ' ', true, json::error_handler_t::replace);
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return std::string(v.type_name()) + " " + s;
}

std::string join_path(const std::string& base, std::string_view key) {
  return base.empty() ? std::string(key) : base + "." + std::string(key);
}

// Refuses keys outside `allowed` (typos would otherwise be silently ignored).
std::optional<ParseError> only_keys(const json& obj, const std::string& path,
                                    std::initializer_list<std::string_view> allowed) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (std::string_view a : allowed) known = known || it.key() == a;
    if (!known) {
      std::string list;
      for (std::string_view a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      return json_error(join_path(path, it.key()), "unknown key (expected: " + list + ")");
    }
  }
  return std::nullopt;
}

const json* member(const json& obj, std::string_view key) {
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

std::optional<ParseError> as_int(const json& v, const std::string& path, int& out) {
  if (!v.is_number_integer()) return json_error(path, "expected an integer, found " + show(v));
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(INT_MAX))
      return json_error(path, "integer " + v.dump() + " is out of range");
    out = static_cast<int>(u);
  } else {
    const auto i = v.get<std::int64_t>();
    if (i < INT_MIN || i > INT_MAX) return json_error(path, "integer " + v.dump() + " is out of range");
    out = static_cast<int>(i);
  }
  return std::nullopt;
}

std::optional<ParseError> get_int(const json& obj, const std::string& base, std::string_view key, int& out) {
  const std::string path = join_path(base, key);
  const json* v = member(obj, key);
  if (!v) return json_error(path, "missing key (an integer)");
  return as_int(*v, path, out);
}

std::optional<ParseError> get_string(const json& obj, const std::string& base, std::string_view key,
                                     std::string& out) {
  const std::string path = join_path(base, key);
  const json* v = member(obj, key);
  if (!v) return json_error(path, "missing key (a string)");
  if (!v->is_string()) return json_error(path, "expected a string, found " + show(*v));
  out = v->get<std::string>();
  return std::nullopt;
}

// An array of 0..3 strings; missing slots are empty.
std::optional<ParseError> get_slots(const json& obj, std::string_view key, std::array<std::string, 3>& out) {
  const std::string path(key);
  const json* v = member(obj, key);
  if (!v) return json_error(path, "missing key (an array of up to 3 strings)");
  if (!v->is_array()) return json_error(path, "expected an array of up to 3 strings, found " + show(*v));
  if (v->size() > 3) {
    return json_error(path, "has " + std::to_string(v->size()) + " entries; at most 3 fit the payload");
  }
  for (std::size_t i = 0; i < v->size(); ++i) {
    const json& s = (*v)[i];
    const std::string p = path + "[" + std::to_string(i) + "]";
    if (!s.is_string()) return json_error(p, "expected a string (\"\" for an empty slot), found " + show(s));
    out[i] = s.get<std::string>();
  }
  return std::nullopt;
}

// Encoder field names -> JSON paths (the JSON keys mirror the struct members).
std::string json_path_of(const std::string& field, bool navigation) {
  if (!navigation) {
    if (field == "size.length") return "length_cm";
    if (field == "size.width") return "width_cm";
    if (field == "size.height") return "height_cm";
    return field;
  }
  if (field == "room.length") return "room_length_cm";
  if (field == "room.width") return "room_width_cm";
  if (field.rfind("item[", 0) == 0) return "items" + field.substr(4);
  return field;
}

template <class T>
Result<Payload> validated(T landmark, bool navigation) {
  const Result<Encoded> enc = encode(landmark);
  if (!enc) return fail<Payload>(json_error(json_path_of(enc.error.field, navigation), enc.error.message));
  return ok<Payload>(std::move(landmark));
}

Result<Payload> object_from_json(const json& j) {
  if (auto e = only_keys(
          j, "",
          {"kind", "id", "name", "length_cm", "width_cm", "height_cm", "related", "room", "attributes"})) {
    return fail<Payload>(*e);
  }
  ObjectLandmark o;
  if (auto e = get_int(j, "", "id", o.id)) return fail<Payload>(*e);
  if (auto e = get_string(j, "", "name", o.name)) return fail<Payload>(*e);
  if (auto e = get_int(j, "", "length_cm", o.length_cm)) return fail<Payload>(*e);
  if (auto e = get_int(j, "", "width_cm", o.width_cm)) return fail<Payload>(*e);
  if (auto e = get_int(j, "", "height_cm", o.height_cm)) return fail<Payload>(*e);
  if (auto e = get_slots(j, "related", o.related)) return fail<Payload>(*e);
  if (auto e = get_string(j, "", "room", o.room)) return fail<Payload>(*e);
  if (auto e = get_slots(j, "attributes", o.attributes)) return fail<Payload>(*e);
  return validated(std::move(o), false);
}

std::optional<ParseError> item_from_json(const json& j, const std::string& path, NavItem& item) {
  if (!j.is_object()) return json_error(path, "expected an object {kind, number, values}, found " + show(j));
  if (auto e = only_keys(j, path, {"kind", "type", "number", "values"})) return e;
  std::string kind;
  if (auto e = get_string(j, path, "kind", kind)) return e;
  if (kind.size() != 1) {
    return json_error(path + ".kind", "expected a single character, found " + detail::quote(kind));
  }
  item.kind = kind[0];
  if (auto e = get_int(j, path, "number", item.number)) return e;
  const json* values = member(j, "values");
  if (!values) return json_error(path + ".values", "missing key (an array of 4 integers)");
  if (!values->is_array() || values->size() != 4) {
    return json_error(path + ".values", "expected an array of 4 integers (cm), found " + show(*values));
  }
  for (std::size_t i = 0; i < 4; ++i) {
    if (auto e = as_int((*values)[i], path + ".values[" + std::to_string(i) + "]", item.values[i])) return e;
  }
  // "type" is informative; when present it must agree with the kind character.
  if (const json* type = member(j, "type")) {
    const std::optional<ItemKind> k = item_kind_of(item.kind);
    if (!type->is_string()) return json_error(path + ".type", "expected a string, found " + show(*type));
    if (k && type->get<std::string>() != to_string(*k)) {
      return json_error(path + ".type", "'" + type->get<std::string>() + "' contradicts kind '" + kind +
                                            "' (a " + to_string(*k) + ")");
    }
  }
  return std::nullopt;
}

Result<Payload> navigation_from_json(const json& j) {
  if (auto e = only_keys(j, "", {"kind", "room_length_cm", "room_width_cm", "items"}))
    return fail<Payload>(*e);
  NavigationLandmark nav;
  if (auto e = get_int(j, "", "room_length_cm", nav.room_length_cm)) return fail<Payload>(*e);
  if (auto e = get_int(j, "", "room_width_cm", nav.room_width_cm)) return fail<Payload>(*e);
  const json* items = member(j, "items");
  if (!items) return fail<Payload>(json_error("items", "missing key (an array of items)"));
  if (!items->is_array())
    return fail<Payload>(json_error("items", "expected an array, found " + show(*items)));
  for (std::size_t k = 0; k < items->size(); ++k) {
    NavItem item;
    if (auto e = item_from_json((*items)[k], "items[" + std::to_string(k) + "]", item))
      return fail<Payload>(*e);
    nav.items.push_back(item);
  }
  return validated(std::move(nav), true);
}

}  // namespace

json to_json(const NavItem& item) {
  return json{{"kind", std::string(1, item.kind)},
              {"type", to_string(item.item_kind())},
              {"number", item.number},
              {"values", item.values}};
}

json to_json(const ObjectLandmark& o) {
  return json{{"kind", "object"},
              {"id", o.id},
              {"name", o.name},
              {"length_cm", o.length_cm},
              {"width_cm", o.width_cm},
              {"height_cm", o.height_cm},
              {"related", o.related},
              {"room", o.room},
              {"attributes", o.attributes}};
}

json to_json(const NavigationLandmark& nav) {
  json items = json::array();
  for (const NavItem& item : nav.items) items.push_back(to_json(item));
  return json{{"kind", "navigation"},
              {"room_length_cm", nav.room_length_cm},
              {"room_width_cm", nav.room_width_cm},
              {"items", std::move(items)}};
}

json to_json(const Payload& payload) {
  return std::visit([](const auto& p) { return to_json(p); }, payload);
}

Result<Payload> from_json(const json& j) {
  try {
    if (!j.is_object())
      return fail<Payload>(json_error("(document)", "expected a JSON object, found " + show(j)));
    std::string kind;
    if (auto e = get_string(j, "", "kind", kind)) return fail<Payload>(*e);
    if (kind == "object") return object_from_json(j);
    if (kind == "navigation") return navigation_from_json(j);
    return fail<Payload>(
        json_error("kind", "expected \"object\" or \"navigation\", found " + detail::quote(kind)));
  } catch (const std::exception& e) {
    return fail<Payload>(json_error("(document)", std::string("unexpected error: ") + e.what()));
  }
}

}  // namespace qrl::payload

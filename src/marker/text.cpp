// Ring colour names and the human-readable payload description used by captions and the CLI.
#include <cctype>
#include <cstdio>
#include <string>
#include <type_traits>
#include <variant>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"

namespace qrl::marker {
namespace {

struct NamedColour {
  const char* name;
  Rgb rgb;
};
// Saturated colours that a colour segmenter separates well from walls and furniture; white is not
// offered (a white ring is invisible on paper).
constexpr NamedColour kColours[] = {
    {"black", {0, 0, 0}},      {"red", {220, 0, 0}},      {"green", {0, 160, 0}},     {"blue", {0, 0, 200}},
    {"yellow", {255, 210, 0}}, {"orange", {255, 120, 0}}, {"magenta", {220, 0, 160}}, {"cyan", {0, 170, 220}},
    {"purple", {120, 0, 160}}, {"grey", {128, 128, 128}}};

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

std::string join(const std::array<std::string, 3>& names) {
  std::string out;
  for (const std::string& n : names) {
    if (n.empty()) continue;
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out.empty() ? "none" : out;
}

std::string describe_item(const payload::NavItem& item) {
  const auto& v = item.values;
  char buf[160];
  char id_buf[8];
  std::snprintf(id_buf, sizeof id_buf, "%c%d", item.kind, item.number);
  const std::string id = id_buf;
  switch (item.item_kind()) {
    case payload::ItemKind::Wall:
      std::snprintf(buf, sizeof buf, "%s wall from (%d, %d) to (%d, %d) cm", id.c_str(), v[0], v[1], v[2],
                    v[3]);
      break;
    case payload::ItemKind::Door:
      std::snprintf(buf, sizeof buf, "%s door at (%d, %d) cm, %d cm wide, %s", id.c_str(), v[0], v[1], v[2],
                    v[3] == payload::kDoorEastWest ? "east-west" : "north-south");
      break;
    case payload::ItemKind::Placement:
      std::snprintf(buf, sizeof buf,
                    "%s this landmark at (%d, %d) cm, centre %d cm above the floor, facing %d deg",
                    id.c_str(), v[0], v[1], v[2], v[3]);
      break;
    case payload::ItemKind::Object:
    default:
      std::snprintf(buf, sizeof buf, "%s object at (%d, %d) cm, half size %d x %d cm", id.c_str(), v[0], v[1],
                    v[2], v[3]);
      break;
  }
  return buf;
}

}  // namespace

Rgb parse_colour(std::string_view spec) {
  const std::string s = lower(spec);
  for (const NamedColour& c : kColours) {
    if (s == c.name) return c.rgb;
  }
  if (s == "gray") return {128, 128, 128};
  if (s.size() == 7 && s[0] == '#') {
    int v[6];
    bool ok = true;
    for (int i = 0; i < 6; ++i) ok = ok && (v[i] = hex_digit(s[static_cast<std::size_t>(i) + 1])) >= 0;
    if (ok) {
      const Rgb rgb{static_cast<std::uint8_t>(v[0] * 16 + v[1]), static_cast<std::uint8_t>(v[2] * 16 + v[3]),
                    static_cast<std::uint8_t>(v[4] * 16 + v[5])};
      if (rgb == Rgb{255, 255, 255})
        throw UsageError("ring colour '#ffffff' is the paper's: the ring would vanish");
      return rgb;
    }
  }
  std::string names;
  for (const NamedColour& c : kColours) names += std::string(names.empty() ? "" : ", ") + c.name;
  throw UsageError("unknown ring colour '" + std::string(spec) + "': use one of " + names + ", or #rrggbb");
}

std::string to_string(Rgb colour) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", colour.r, colour.g, colour.b);
  return buf;
}

std::vector<std::string> describe_payload(std::string_view text) {
  const payload::Result<payload::Payload> parsed = payload::parse(text);
  if (!parsed) {
    std::string line = "not a qrlandmark payload (";  // appends: GCC 12 -Wrestrict misfires on "lit" + str
    line += parsed.error.to_string();
    line += ")";
    return {line};
  }
  return std::visit(
      [](const auto& p) -> std::vector<std::string> {
        using T = std::decay_t<decltype(p)>;
        std::vector<std::string> lines;
        if constexpr (std::is_same_v<T, payload::ObjectLandmark>) {
          char buf[200];
          std::snprintf(buf, sizeof buf, "Object landmark %03d: %s, %d x %d x %d cm (L x W x H), room %s",
                        p.id, p.name.c_str(), p.length_cm, p.width_cm, p.height_cm, p.room.c_str());
          lines.emplace_back(buf);
          std::string line = "related objects: ";
          line += join(p.related);
          line += "; attributes: ";
          line += join(p.attributes);
          lines.push_back(line);
        } else {
          char buf[120];
          std::snprintf(buf, sizeof buf, "Navigation landmark: room %d x %d cm, %zu item%s", p.room_length_cm,
                        p.room_width_cm, p.items.size(), p.items.size() == 1 ? "" : "s");
          lines.emplace_back(buf);
          for (const payload::NavItem& item : p.items) lines.push_back(describe_item(item));
        }
        return lines;
      },
      *parsed.value);
}

}  // namespace qrl::marker

// `qrlandmark payload parse|encode`: the payload codec on the command line (docs/payload.md).
#include <iostream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/payload.hpp"

namespace {

namespace pl = qrl::payload;

// "-" is stdin.
std::string read_input(const std::string& path) {
  if (path != "-") return qrl::read_file(path);
  std::string s((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
  if (std::cin.bad()) throw qrl::Error("cannot read stdin");
  return s;
}

// Files and stdin usually end with a newline that is no part of the payload: drop exactly one.
std::string strip_one_newline(std::string s) {
  if (s.size() >= 2 && s.compare(s.size() - 2, 2, "\r\n") == 0) {
    s.resize(s.size() - 2);
  } else if (!s.empty() && s.back() == '\n') {
    s.pop_back();
  }
  return s;
}

// stdout gets the text plus a newline; a file gets exactly the text.
void emit(const std::string& output, const std::string& text) {
  if (output.empty()) {
    std::cout << text << "\n" << std::flush;
  } else {
    qrl::write_file_atomic(output, text);
  }
}

void emit_encoded(const pl::Encoded& enc, const std::string& output) {
  for (const std::string& w : enc.warnings) qrl::cli::warn(w);
  emit(output, enc.text);
}

// The flag an encoder field comes from, for usage errors.
std::string flag_of(const std::string& field, bool navigation) {
  auto starts = [&](const char* p) { return field.rfind(p, 0) == 0; };
  if (navigation) {
    if (starts("room")) return "--room";
    if (starts("item[")) {
      const std::size_t k = std::stoul(field.substr(5));
      return "--item #" + std::to_string(k + 1);
    }
    return "--item";
  }
  if (starts("size")) return "--size";
  if (starts("related")) return "--items";
  if (starts("attributes")) return "--attrs";
  return "--" + field;  // id, name, room
}

std::array<std::string, 3> slots(const std::string& flag, const std::string& list) {
  std::vector<std::string> items;
  try {
    items = pl::split_list(list, 3);
  } catch (const qrl::UsageError& e) {
    throw qrl::UsageError(flag + ": " + e.what());
  }
  std::array<std::string, 3> out;
  for (std::size_t i = 0; i < items.size(); ++i) out[i] = items[i];
  return out;
}

struct ParseOptions {
  std::string text;
  std::string file;
  std::string output;
  bool has_text = false, has_file = false;
};

struct EncodeOptions {
  std::string json = "-";
  std::string output;
};

struct ObjectFlags {
  int id = 0;
  std::string name, size, items, room, attrs, output;
};

struct NavFlags {
  std::string room;
  std::vector<std::string> items;
  std::string output;
};

void run_parse(const ParseOptions& o) {
  if (o.has_text == o.has_file) throw qrl::UsageError("give the payload TEXT or --file F (one of them)");
  const std::string text = o.has_file      ? strip_one_newline(read_input(o.file))
                           : o.text == "-" ? strip_one_newline(read_input("-"))
                                           : o.text;
  const pl::Result<pl::Payload> r = pl::parse(text);
  if (!r) throw qrl::Error("malformed payload: " + r.error.to_string());
  emit(o.output, pl::to_json(*r.value).dump(2));
}

void run_encode_json(const EncodeOptions& o) {
  const std::string source = o.json == "-" ? std::string("stdin") : "'" + o.json + "'";
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_input(o.json));
  } catch (const nlohmann::json::parse_error& e) {
    throw qrl::Error(source + ": invalid JSON: " + e.what());
  }
  const pl::Result<pl::Payload> p = pl::from_json(j);
  if (!p) throw qrl::Error(source + ": " + p.error.to_string());
  const pl::Result<pl::Encoded> enc = pl::encode(*p.value);
  if (!enc) throw qrl::Error(source + ": " + enc.error.to_string());
  emit_encoded(*enc.value, o.output);
}

void run_encode_object(const ObjectFlags& f) {
  pl::ObjectLandmark o;
  o.id = f.id;
  o.name = f.name;
  const auto size = pl::parse_size_spec(f.size);
  if (!size) throw qrl::UsageError("--size: " + size.error.to_string());
  o.length_cm = (*size.value)[0];
  o.width_cm = (*size.value)[1];
  o.height_cm = (*size.value)[2];
  o.related = slots("--items", f.items);
  o.room = f.room;
  o.attributes = slots("--attrs", f.attrs);
  const pl::Result<pl::Encoded> enc = pl::encode(o);
  if (!enc) throw qrl::UsageError(flag_of(enc.error.field, false) + ": " + enc.error.to_string());
  emit_encoded(*enc.value, f.output);
}

void run_encode_nav(const NavFlags& f) {
  pl::NavigationLandmark nav;
  const auto room = pl::parse_room_spec(f.room);
  if (!room) throw qrl::UsageError("--room: " + room.error.to_string());
  nav.room_length_cm = room.value->first;
  nav.room_width_cm = room.value->second;
  for (std::size_t k = 0; k < f.items.size(); ++k) {
    const auto item = pl::parse_item_spec(f.items[k]);
    if (!item) throw qrl::UsageError("--item #" + std::to_string(k + 1) + ": " + item.error.to_string());
    nav.items.push_back(*item.value);
  }
  const pl::Result<pl::Encoded> enc = pl::encode(nav);
  if (!enc) throw qrl::UsageError(flag_of(enc.error.field, true) + ": " + enc.error.to_string());
  emit_encoded(*enc.value, f.output);
}

const qrl::cli::Registrar registrar(10, [](CLI::App& root) {
  CLI::App& payload = qrl::cli::group(root, "payload", "Encode and parse landmark payload texts");

  auto po = std::make_shared<ParseOptions>();
  CLI::App* parse = payload.add_subcommand(
      "parse", "Parse a payload text strictly and print its fields as JSON (exit 1 if malformed)");
  auto* text_opt = parse->add_option("text", po->text, "The payload text ('-' reads stdin)");
  auto* file_opt = parse->add_option(
      "--file,-f", po->file, "Read the payload from a file ('-' = stdin); one trailing newline is ignored");
  text_opt->excludes(file_opt);
  parse->add_option("--output,-o", po->output, "Write the JSON to this file instead of stdout");
  parse->callback([po, text_opt, file_opt] {
    po->has_text = text_opt->count() > 0;
    po->has_file = file_opt->count() > 0;
    run_parse(*po);
  });

  auto eo = std::make_shared<EncodeOptions>();
  CLI::App* encode = payload.add_subcommand(
      "encode", "Print the exact payload text, from JSON (as printed by 'payload parse') or from flags");
  encode->require_subcommand(0, 1);
  auto* json_opt = encode->add_option("--json,-j", eo->json, "JSON input file ('-' = stdin, the default)");
  auto* out_opt = encode->add_option("--output,-o", eo->output,
                                     "Write the exact text (no newline) to this file instead of stdout");

  // The JSON mode's flags make no sense with a subcommand (checked before anything is written).
  auto no_json_flags = [json_opt, out_opt] {
    if (json_opt->count() > 0 || out_opt->count() > 0) {
      throw qrl::UsageError(
          "'payload encode --json/--output' cannot be combined with 'object' or 'nav' "
          "(give -o after the subcommand)");
    }
  };

  auto of = std::make_shared<ObjectFlags>();
  CLI::App* object = encode->add_subcommand("object", "Object landmark from flags");
  object->add_option("--id", of->id, "Landmark id 0..999")->required();
  object->add_option("--name", of->name, "Object name ([A-Za-z0-9_-], abbreviated past 8)")->required();
  object->add_option("--size", of->size, "Size LxWxH in cm, e.g. 60x70x180")->required();
  object->add_option("--items", of->items, "Up to 3 related small objects, e.g. cup,bottle,milk");
  object->add_option("--room", of->room, "Room name")->required();
  object->add_option("--attrs", of->attrs, "Up to 3 other attributes, e.g. cold,white,tall");
  object->add_option("--output,-o", of->output, "Write the exact text (no newline) to this file");
  object->callback([of, no_json_flags] {
    no_json_flags();
    run_encode_object(*of);
  });

  auto nf = std::make_shared<NavFlags>();
  CLI::App* nav = encode->add_subcommand("nav", "Navigation landmark from flags");
  nav->add_option("--room", nf->room, "Room length x width in cm, e.g. 500x400")->required();
  nav->add_option("--item", nf->items,
                  "Item KN:v1,v2,v3,v4 (repeatable, at most 9): w1:0,0,500,0 wall, d1:250,0,90,0 door, "
                  "b1:100,200,50,30 object, P1:250,0,150,90 placement");
  nav->add_option("--output,-o", nf->output, "Write the exact text (no newline) to this file");
  nav->callback([nf, no_json_flags] {
    no_json_flags();
    run_encode_nav(*nf);
  });

  encode->callback([encode, eo] {
    if (encode->get_subcommands().empty()) run_encode_json(*eo);
  });
});

}  // namespace

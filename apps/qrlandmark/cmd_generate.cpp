// `qrlandmark generate object|nav|text`: a printable landmark (docs/landmark.md) as PDF, SVG or PNG.
//
// Exit codes: 0 written; 1 runtime failure (a payload too large for the standard's QR code, an
// unreadable or malformed payload file, a failed write); 2 usage error (bad flag value, a flag that
// does not apply to the output format, a paper too small for the landmark at its scale).
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"
#include "qrlandmark/payload.hpp"

namespace {

namespace pl = qrl::payload;
namespace mk = qrl::marker;

struct OutputFlags {
  std::string output;
  double dpi = 600;
  std::string paper = "A3";
  bool landscape = false;
  double scale = 1.0;
  std::string ring_colour = "black";
  bool no_caption = false;
  // Which flags were given (for "does not apply to this format" errors).
  CLI::Option* dpi_opt = nullptr;
  CLI::Option* paper_opt = nullptr;
  CLI::Option* landscape_opt = nullptr;
  CLI::Option* caption_opt = nullptr;
};

enum class Format { Pdf, Svg, Png };

Format format_of(const std::string& output) {
  const std::size_t dot = output.find_last_of('.');
  std::string ext = dot == std::string::npos ? "" : output.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == "pdf") return Format::Pdf;
  if (ext == "svg") return Format::Svg;
  if (ext == "png") return Format::Png;
  throw qrl::UsageError("--output '" + output + "': the extension must be .pdf, .svg or .png");
}

void add_output_flags(CLI::App* cmd, OutputFlags& f) {
  cmd->add_option("-o,--output", f.output, "Output file; the format follows the extension: .pdf, .svg, .png")
      ->required();
  f.dpi_opt =
      cmd->add_option("--dpi", f.dpi, "PNG resolution in dots per inch (10..2400)")->capture_default_str();
  f.paper_opt = cmd->add_option("--paper", f.paper, "PDF paper: A3, A4, A5, Letter or WxH in mm")
                    ->capture_default_str();
  f.landscape_opt = cmd->add_flag("--landscape", f.landscape, "PDF in landscape orientation");
  cmd->add_option("--scale", f.scale,
                  "Print scale: 1 = true scale (A3), 0.7 = the A4 variant; the detector must "
                  "be told the scale")
      ->capture_default_str();
  cmd->add_option("--ring-color", f.ring_colour,
                  "Ring colour: black, red, green, blue, yellow, orange, magenta, "
                  "cyan, purple, grey, or #rrggbb")
      ->capture_default_str();
  f.caption_opt = cmd->add_flag("--no-caption", f.no_caption, "PDF without the caption and the 10 cm bar");
}

void write(const std::string& text, const std::vector<std::string>& warnings, const OutputFlags& f) {
  // Every flag is checked before anything is encoded or written.
  const Format format = format_of(f.output);
  if (format != Format::Png && f.dpi_opt->count() > 0)
    throw qrl::UsageError("--dpi applies to .png output only");
  if (format != Format::Pdf) {
    for (const CLI::Option* o : {f.paper_opt, f.landscape_opt, f.caption_opt}) {
      if (o->count() > 0) throw qrl::UsageError(o->get_name() + " applies to .pdf output only");
    }
  }
  mk::Geometry geometry;
  geometry.scale = f.scale;
  if (const std::string why = geometry.validate(); !why.empty()) throw qrl::UsageError("--scale: " + why);
  const mk::Rgb colour = mk::parse_colour(f.ring_colour);
  if (format == Format::Png) (void)mk::png_grid(geometry, f.dpi);  // range check of --dpi
  mk::PrintOptions print;
  if (format == Format::Pdf) {
    (void)mk::parse_paper(f.paper, f.landscape);  // UsageError for an unknown paper
    print.paper = f.paper;
    print.landscape = f.landscape;
    print.caption = !f.no_caption;
  }

  std::cerr << "qrlandmark: payload (" << text.size() << " bytes): " << text << "\n";
  for (const std::string& w : warnings) qrl::cli::warn(w);

  const mk::Pattern pattern(text, geometry, colour);  // qrl::Error (exit 1) when the payload is too large
  switch (format) {
    case Format::Pdf:
      mk::write_pdf(pattern, f.output, print);
      break;
    case Format::Svg:
      mk::write_svg(pattern, f.output);
      break;
    case Format::Png:
      mk::write_png(pattern, f.output, f.dpi);
      break;
  }
  char summary[200];
  std::snprintf(summary, sizeof summary, "QR version %d-M, %d modules of %.2f mm, scale %g",
                pattern.qr().version, pattern.qr().size, pattern.module_size() * 1000, geometry.scale);
  std::cerr << "qrlandmark: wrote " << f.output << " (" << summary << ")\n";
}

// The flag an object-encoder field comes from.
std::string object_flag(const std::string& field) {
  auto starts = [&](const char* p) { return field.rfind(p, 0) == 0; };
  if (starts("size")) return "--size";
  if (starts("related")) return "--items";
  if (starts("attributes")) return "--attrs";
  if (starts("name")) return "--name";
  if (starts("room")) return "--room";
  if (starts("id")) return "--id";
  return "payload";
}

std::array<std::string, 3> slots(const std::string& flag, const std::string& list) {
  std::vector<std::string> items;
  try {
    items = pl::split_list(list, 3);
  } catch (const qrl::UsageError& e) {
    throw qrl::UsageError(flag + ": " + e.what());
  }
  std::array<std::string, 3> out;
  std::copy(items.begin(), items.end(), out.begin());
  return out;
}

struct ObjectFlags {
  int id = 0;
  std::string name, size, items, room, attrs;
  OutputFlags out;
};

void run_object(const ObjectFlags& f) {
  pl::ObjectLandmark ob;
  ob.id = f.id;
  ob.name = f.name;
  const auto size = pl::parse_size_spec(f.size);
  if (!size) throw qrl::UsageError("--size: " + size.error.to_string());
  ob.length_cm = (*size.value)[0];
  ob.width_cm = (*size.value)[1];
  ob.height_cm = (*size.value)[2];
  ob.related = slots("--items", f.items);
  ob.room = f.room;
  ob.attributes = slots("--attrs", f.attrs);
  const pl::Result<pl::Encoded> enc = pl::encode(ob);
  if (!enc) throw qrl::UsageError(object_flag(enc.error.field) + ": " + enc.error.to_string());
  write(enc.value->text, enc.value->warnings, f.out);
}

struct NavFlags {
  std::string room;
  std::vector<std::string> items;
  OutputFlags out;
};

void run_nav(const NavFlags& f) {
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
  if (nav.items.size() > pl::kMaxNavItems) {  // too large for the frame: a runtime refusal, not a typo
    const std::size_t bytes =
        pl::kNavHeaderBytes + nav.items.size() * pl::kNavItemBytes + pl::kEndMarkerBytes;
    throw qrl::Error("payload of " + std::to_string(bytes) + " bytes (" + std::to_string(nav.items.size()) +
                     " items) exceeds the standard's capacity of " + std::to_string(pl::kMaxPayloadBytes) +
                     " bytes, i.e. at most " + std::to_string(pl::kMaxNavItems) +
                     " items: split the room over several navigation landmarks");
  }
  const pl::Result<pl::Encoded> enc = pl::encode(nav);
  if (!enc) {
    std::string flag = "--room";
    if (enc.error.field.rfind("item[", 0) == 0)
      flag = "--item #" + std::to_string(std::stoul(enc.error.field.substr(5)) + 1);
    throw qrl::UsageError(flag + ": " + enc.error.to_string());
  }
  write(enc.value->text, enc.value->warnings, f.out);
}

struct TextFlags {
  std::string file;
  OutputFlags out;
};

void run_text(const TextFlags& f) {
  std::string text = qrl::read_file(f.file);
  // A text file normally ends with a newline that is no part of the payload: drop exactly one.
  if (text.size() >= 2 && text.compare(text.size() - 2, 2, "\r\n") == 0) {
    text.resize(text.size() - 2);
  } else if (!text.empty() && text.back() == '\n') {
    text.pop_back();
  }
  const pl::Result<pl::Payload> parsed = pl::parse(text);
  if (!parsed) throw qrl::Error("payload file '" + f.file + "': " + parsed.error.to_string());
  write(text, {}, f.out);
}

const qrl::cli::Registrar registrar(20, [](CLI::App& root) {
  CLI::App& gen = qrl::cli::group(root, "generate", "Generate a printable landmark (PDF, SVG or PNG)");

  auto of = std::make_shared<ObjectFlags>();
  CLI::App* object = gen.add_subcommand("object", "Object landmark from flags");
  object->add_option("--id", of->id, "Landmark id 0..999")->required();
  object->add_option("--name", of->name, "Object name ([A-Za-z0-9_-], abbreviated past 8)")->required();
  object->add_option("--size", of->size, "Size LxWxH in cm, e.g. 60x70x180")->required();
  object->add_option("--items", of->items, "Up to 3 related small objects, e.g. cup,bottle,milk");
  object->add_option("--room", of->room, "Room name")->required();
  object->add_option("--attrs", of->attrs, "Up to 3 other attributes, e.g. cold,white,tall");
  add_output_flags(object, of->out);
  object->callback([of] { run_object(*of); });

  auto nf = std::make_shared<NavFlags>();
  CLI::App* nav = gen.add_subcommand("nav", "Navigation landmark from flags");
  nav->add_option("--room", nf->room, "Room length x width in cm, e.g. 500x400")->required();
  nav->add_option("--item", nf->items,
                  "Item KN:v1,v2,v3,v4 (repeatable, at most 9): w1:0,0,500,0 wall, d1:250,0,90,0 door, "
                  "b1:100,200,50,30 object, P1:250,0,150,90 placement");
  add_output_flags(nav, nf->out);
  nav->callback([nf] { run_nav(*nf); });

  auto tf = std::make_shared<TextFlags>();
  CLI::App* text = gen.add_subcommand("text", "Landmark from a payload text file (parsed strictly first)");
  text->add_option("--file,-f", tf->file, "Payload text file; one trailing newline is ignored")->required();
  add_output_flags(text, tf->out);
  text->callback([tf] { run_text(*tf); });
});

}  // namespace

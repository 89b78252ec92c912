// Paper sizes for the PDF writer.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <string>

#include "qrlandmark/common.hpp"
#include "qrlandmark/marker.hpp"

namespace qrl::marker {
namespace {

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

// A positive length in mm, the whole of `s`.
bool parse_mm(std::string_view s, double& out) {
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size() && std::isfinite(out) && out > 0;
}

}  // namespace

Paper parse_paper(std::string_view spec, bool landscape) {
  struct Named {
    const char* name;
    double w_mm, h_mm;
  };
  static constexpr Named kPapers[] = {
      {"A3", 297, 420}, {"A4", 210, 297}, {"A5", 148, 210}, {"Letter", 215.9, 279.4}};
  Paper paper;
  for (const Named& n : kPapers) {
    if (iequals(spec, n.name)) paper = {n.name, n.w_mm / 1000, n.h_mm / 1000};
  }
  if (paper.name.empty()) {
    const std::size_t x = spec.find_first_of("xX");
    double w = 0, h = 0;
    if (x == std::string_view::npos || !parse_mm(spec.substr(0, x), w) || !parse_mm(spec.substr(x + 1), h)) {
      throw UsageError("unknown paper '" + std::string(spec) +
                       "': use A3, A4, A5, Letter, or WxH in mm (e.g. 300x450)");
    }
    if (w < 50 || h < 50 || w > 5000 || h > 5000) {
      throw UsageError("paper '" + std::string(spec) + "': each side must be within 50 .. 5000 mm");
    }
    paper = {std::string(spec.substr(0, x)) + "x" + std::string(spec.substr(x + 1)) + " mm", w / 1000,
             h / 1000};
  }
  if (landscape) std::swap(paper.width, paper.height);
  return paper;
}

double max_scale_for(const Paper& paper, const Geometry& geometry) {
  Geometry unit = geometry;
  unit.scale = 1;
  return std::min(paper.width, paper.height) / (2 * unit.extent_radius());
}

}  // namespace qrl::marker

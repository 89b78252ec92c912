// Strict YAML reading with positions (internal to the stages that read YAML: map, tour). Every error
// is a qrl::Error "SOURCE:LINE:COLUMN: PATH: what", PATH the key path (e.g. "landmarks[2].position").
#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "qrlandmark/common.hpp"

namespace qrl::detail {

// Offset of the first byte that does not belong to a well-formed UTF-8 sequence (no overlong forms,
// no surrogates, at most U+10FFFF); npos when the whole string is valid.
inline std::size_t invalid_utf8_at(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    int n = 0;
    unsigned lo = 0x80, hi = 0xBF;  // allowed range of the second byte
    if (c < 0x80) {
      ++i;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      n = 1;
    } else if (c >= 0xE0 && c <= 0xEF) {
      n = 2;
      if (c == 0xE0) lo = 0xA0;
      if (c == 0xED) hi = 0x9F;
    } else if (c >= 0xF0 && c <= 0xF4) {
      n = 3;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;
    } else {
      return i;
    }
    if (i + n >= s.size()) return i;  // truncated sequence
    for (int k = 1; k <= n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if (b < (k == 1 ? lo : 0x80) || b > (k == 1 ? hi : 0xBF)) return i;
    }
    i += n + 1;
  }
  return std::string_view::npos;
}

class YamlChecker {
 public:
  explicit YamlChecker(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const YAML::Node& at, const std::string& path, const std::string& what) const {
    std::string where = source_;
    const YAML::Mark mark = at.Mark();
    if (mark.line >= 0) where += ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
    throw Error(where + ": " + (path.empty() ? std::string("document") : path) + ": " + what);
  }

  static std::string kind(const YAML::Node& n) {
    switch (n.Type()) {
      case YAML::NodeType::Map:
        return "a mapping";
      case YAML::NodeType::Sequence:
        return "a sequence";
      case YAML::NodeType::Scalar:
        return "the scalar '" + n.Scalar() + "'";
      case YAML::NodeType::Null:
        return "null";
      case YAML::NodeType::Undefined:
        break;
    }
    return "nothing";
  }

  void map(const YAML::Node& n, const std::string& path) const {
    if (!n.IsMap()) fail(n, path, "expected a mapping, got " + kind(n));
  }
  YAML::Node require(const YAML::Node& m, const std::string& path, const char* key) const {
    const YAML::Node v = m[key];
    if (!v) fail(m, path, std::string("missing key '") + key + "'");
    return v;
  }
  void only_keys(const YAML::Node& m, const std::string& path,
                 std::initializer_list<const char*> keys) const {
    for (auto it = m.begin(); it != m.end(); ++it) {
      const std::string k = it->first.IsScalar() ? it->first.Scalar() : std::string();
      bool known = false;
      for (const char* key : keys) known = known || k == key;
      if (!known) {
        std::string list;
        for (const char* key : keys) list += std::string(list.empty() ? "" : ", ") + key;
        fail(it->first, path, "unknown key '" + k + "' (expected " + list + ")");
      }
    }
  }
  double number(const YAML::Node& n, const std::string& path) const {
    double v = 0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
      fail(n, path, "expected a finite number, got " + kind(n));
    }
    return v;
  }
  long long integer(const YAML::Node& n, const std::string& path) const {
    long long v = 0;
    if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v))
      fail(n, path, "expected an integer, got " + kind(n));
    return v;
  }
  std::string string(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) fail(n, path, "expected a string, got " + kind(n));
    // YAML is UTF-8; yaml-cpp passes other bytes through, and writing them back (escaped as code
    // points) would change the string. (Found by fuzz_registry.)
    if (const std::size_t bad = invalid_utf8_at(n.Scalar()); bad != std::string::npos) {
      fail(n, path, "not valid UTF-8 (byte " + std::to_string(bad) + " of the string)");
    }
    return n.Scalar();
  }
  std::vector<double> numbers(const YAML::Node& n, const std::string& path, std::size_t size) const {
    if (!n.IsSequence())
      fail(n, path, "expected a sequence of " + std::to_string(size) + " numbers, got " + kind(n));
    if (n.size() != size) {
      fail(n, path, "expected " + std::to_string(size) + " numbers, got " + std::to_string(n.size()));
    }
    std::vector<double> out;
    for (std::size_t i = 0; i < size; ++i) out.push_back(number(n[i], path + "[" + std::to_string(i) + "]"));
    return out;
  }

 private:
  std::string source_;
};

}  // namespace qrl::detail

// libFuzzer target: the landmark registry reader (`map localize --registry FILE`). Properties: only
// qrl::Error escapes; an accepted registry validates and writes back to YAML that reads back to the
// same YAML.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/map.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  qrl::map::Registry registry;
  try {
    registry = qrl::map::parse_registry(text, "fuzz");
  } catch (const qrl::Error&) {
    return 0;
  }
  QRL_FUZZ_CHECK(registry.validate().empty(), "an accepted registry must validate");
  const std::string yaml = qrl::map::to_yaml(registry);
  qrl::map::Registry again;
  try {
    again = qrl::map::parse_registry(yaml, "written");
  } catch (const qrl::Error&) {
    QRL_FUZZ_CHECK(false, "an accepted registry must read back from its own YAML");
  }
  QRL_FUZZ_CHECK(qrl::map::to_yaml(again) == yaml, "registry YAML must round-trip");
  return 0;
}

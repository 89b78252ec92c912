// libFuzzer target: the landmark registry reader (map::read_registry). Properties: only qrl::Error
// escapes; an accepted registry validates and writes back to YAML that reads back to the same registry:
// ids, kinds, names, frame, xyz and covariances exactly (docs/maps.md: shortest exact doubles), the
// rotation to rounding (it is written as a quaternion, whatever it was read as).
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
  QRL_FUZZ_CHECK(again.frame == registry.frame && again.landmarks.size() == registry.landmarks.size(),
                 "registry YAML must round-trip");
  for (std::size_t i = 0; i < registry.landmarks.size(); ++i) {
    const qrl::map::RegistryEntry &a = registry.landmarks[i], &b = again.landmarks[i];
    QRL_FUZZ_CHECK(a.id == b.id && a.kind == b.kind && a.name == b.name, "entry fields must round-trip");
    QRL_FUZZ_CHECK(a.map_T_landmark.translation() == b.map_T_landmark.translation(), "xyz must round-trip exactly");
    QRL_FUZZ_CHECK(a.map_T_landmark.linear().isApprox(b.map_T_landmark.linear(), 1e-12),
                   "the rotation must round-trip to rounding");
    QRL_FUZZ_CHECK(a.covariance.has_value() == b.covariance.has_value() && (!a.covariance || *a.covariance == *b.covariance),
                   "the covariance must round-trip exactly");
  }
  return 0;
}

// libFuzzer target: the extrinsics YAML reader (robot_T_cam, `--extrinsics FILE`). Property: only
// qrl::Error escapes, and what is accepted is a finite rigid transform.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_check.hpp"
#include "qrlandmark/calib.hpp"
#include "qrlandmark/common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const Eigen::Isometry3d robot_T_cam = qrl::calib::parse_extrinsics(text, "fuzz");
    QRL_FUZZ_CHECK(robot_T_cam.matrix().allFinite(), "an accepted transform must be finite");
    QRL_FUZZ_CHECK(std::abs(robot_T_cam.linear().determinant() - 1.0) < 1e-5, "an accepted rotation has det 1");
  } catch (const qrl::Error&) {
  }
  return 0;
}

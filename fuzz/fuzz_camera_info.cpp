// libFuzzer target: the ROS camera_info YAML reader (`--camera FILE` of every command). Properties:
// only qrl::Error escapes; an accepted camera writes back to YAML that reads back to the same YAML, and
// projecting / undistorting with it does not trip the sanitizers.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  qrl::camera::Camera camera;
  try {
    camera = qrl::camera::parse_camera_info(text, "fuzz");
  } catch (const qrl::Error&) {
    return 0;
  }
  const std::string yaml = qrl::camera::camera_info_yaml(camera);
  qrl::camera::Camera again;
  try {
    again = qrl::camera::parse_camera_info(yaml, "written");
  } catch (const qrl::Error&) {
    QRL_FUZZ_CHECK(false, "a camera that was accepted must read back from its own YAML");
  }
  QRL_FUZZ_CHECK(qrl::camera::camera_info_yaml(again) == yaml, "camera YAML must round-trip");
  (void)camera.project(Eigen::Vector3d(0.1, -0.2, 1.0));
  (void)camera.unproject(Eigen::Vector2d(0.0, 0.0));
  (void)camera.unproject(Eigen::Vector2d(camera.width - 1.0, camera.height - 1.0));
  return 0;
}

// Renders a landmark 1.5 m from the paper's camera, locates it and prints the corners, the pose and
// the payload; with an image file argument, locates the landmarks in that image instead.
// Exit code 0 when a landmark was located (and, for the rendered view, its corners lie within 0.1 px
// and its position within 1 cm of the truth).
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "qrlandmark/camera.hpp"
#include "qrlandmark/common.hpp"
#include "qrlandmark/detect.hpp"
#include "qrlandmark/imaging.hpp"
#include "qrlandmark/payload.hpp"

int main(int argc, char** argv) {
  try {
    const qrl::camera::Camera camera = qrl::camera::paper_camera();
    qrl::payload::ObjectLandmark fridge;
    fridge.id = 1;
    fridge.name = "fridge";
    fridge.length_cm = 60, fridge.width_cm = 70, fridge.height_cm = 180;
    fridge.room = "kitchen";
    auto encoded = qrl::payload::encode(fridge);
    if (!encoded) {
      std::fprintf(stderr, "encode: %s\n", encoded.error.to_string().c_str());
      return 1;
    }
    const qrl::marker::Pattern pattern(encoded.value->text);

    cv::Mat image;
    std::optional<qrl::imaging::LandmarkTruth> truth;
    if (argc > 1) {
      image = qrl::camera::read_image(argv[1], cv::IMREAD_GRAYSCALE);
    } else {
      const qrl::imaging::SceneLandmark scene{
          &pattern, qrl::imaging::view_pose(1.5, qrl::deg2rad(25), qrl::deg2rad(5))};
      qrl::imaging::Rendered r = qrl::imaging::render(camera, scene);
      image = r.image;
      truth = r.truth[0];
    }

    const qrl::detect::Detections found = qrl::detect::detect(image, camera);
    if (found.landmarks.empty()) {
      std::fprintf(stderr, "no landmark found\n");
      return 1;
    }
    bool ok = true;
    for (const qrl::detect::Landmark& lm : found.landmarks) {
      std::printf("landmark (%s), %.2f ms\n", qrl::detect::to_string(lm.stage), found.timing.total);
      for (int i = 0; i < 4; ++i) {
        std::printf("  P%d (%.3f, %.3f) px", i + 1, lm.corners_px[i].x(), lm.corners_px[i].y());
        if (truth) {
          const double e = (lm.corners_px[i] - truth->corners_px[i]).norm();
          std::printf("  error %.4f px", e);
          ok = ok && e < 0.1;
        }
        std::printf("\n");
      }
      if (lm.pose) {
        const Eigen::Vector3d t = lm.pose->best.cam_T_landmark.translation();
        std::printf("  cam_T_landmark t = (%.4f, %.4f, %.4f) m\n", t.x(), t.y(), t.z());
        if (truth) ok = ok && (t - truth->cam_T_landmark.translation()).norm() < 0.01;
      } else {
        ok = false;
      }
      if (!lm.payload_text.empty()) std::printf("  payload \"%s\"\n", lm.payload_text.c_str());
    }
    if (!ok) std::fprintf(stderr, "the located landmark is off the truth\n");
    return ok ? 0 : 1;
  } catch (const qrl::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}

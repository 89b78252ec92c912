# One library per pipeline stage; `qrlandmark` bundles them all.
qrl_stage(common   DEPS Eigen3::Eigen)
qrl_stage(payload  DEPS qrl_common)
qrl_stage(marker   DEPS qrl_payload PkgConfig::QRENCODE PkgConfig::CAIRO opencv_core opencv_imgproc opencv_imgcodecs)
qrl_stage(camera   DEPS qrl_common yaml-cpp opencv_core)
qrl_stage(pose     DEPS qrl_camera)
qrl_stage(imaging  DEPS qrl_marker qrl_camera opencv_imgproc opencv_imgcodecs)

get_property(stages GLOBAL PROPERTY QRL_STAGES)
add_library(qrlandmark INTERFACE)
target_link_libraries(qrlandmark INTERFACE ${stages})
add_library(qrlandmark::qrlandmark ALIAS qrlandmark)

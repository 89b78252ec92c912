include(GoogleTest)
qrl_test(common   DEPS qrl_common qrl_map qrl_calib qrl_camera)
qrl_test(payload  DEPS qrl_payload)
qrl_test(marker   DEPS qrl_marker ZXing::ZXing)
qrl_test(camera   DEPS qrl_camera opencv_calib3d)
qrl_test(pose     DEPS qrl_pose opencv_calib3d)
qrl_test(imaging  DEPS qrl_imaging nlohmann_json::nlohmann_json)
qrl_test(robot    DEPS qrl_robot)
qrl_test(calib    DEPS qrl_calib qrl_imaging yaml-cpp opencv_imgcodecs opencv_imgproc)
qrl_test(map      DEPS qrl_map)
qrl_test(detect   DEPS qrl_detect qrl_imaging)
qrl_test(servo    DEPS qrl_servo qrl_imaging)
qrl_test(sim      DEPS qrl_sim LABELS no_sanitize)
qrl_test(cli      DEPS qrlandmark ZXing::ZXing nlohmann_json::nlohmann_json)
qrl_test(tour     DEPS qrl_tour)
qrl_test(soak     DEPS qrl_detect qrl_imaging LABELS no_sanitize)

# The installed package: cmake --install to a temporary prefix, then examples/cpp built against it.
# Not in the sanitizer or fuzz trees (their libraries need the sanitizer runtime the example lacks).
if(NOT QRL_SANITIZE AND NOT QRL_FUZZ)
  add_test(NAME install_example
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DWORK_DIR=${PROJECT_BINARY_DIR}/install_test -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
                   -DBUILD_TYPE=${CMAKE_BUILD_TYPE} -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.cmake)
  set_tests_properties(install_example PROPERTIES LABELS "install" TIMEOUT 600)
endif()

# The Python module's tests (pytest), with the module from build/python.
if(QRL_HAVE_PYTHON)
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_tests PROPERTIES LABELS "python"
                       ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;QRL_CLI=$<TARGET_FILE:qrlandmark_cli>"
                       TIMEOUT 600)
endif()

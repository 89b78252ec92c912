# One library per pipeline stage; `qrlandmark` bundles them all.
qrl_stage(common   DEPS Eigen3::Eigen)
qrl_stage(payload  DEPS qrl_common nlohmann_json::nlohmann_json)
qrl_stage(marker   DEPS qrl_payload PkgConfig::QRENCODE PkgConfig::CAIRO png opencv_core opencv_imgproc opencv_imgcodecs)
qrl_stage(camera   DEPS qrl_common yaml-cpp opencv_core opencv_imgcodecs)
qrl_stage(pose     DEPS qrl_common)
qrl_stage(imaging  DEPS qrl_marker qrl_camera opencv_imgproc opencv_imgcodecs)
qrl_stage(detect   DEPS qrl_marker qrl_camera qrl_pose qrl_payload ZXing::ZXing opencv_imgproc)
qrl_stage(robot    DEPS Eigen3::Eigen qrl_common)
qrl_stage(calib    DEPS qrl_camera qrl_pose qrl_robot yaml-cpp opencv_calib3d opencv_imgproc opencv_imgcodecs)
qrl_stage(servo    DEPS qrl_robot qrl_camera qrl_marker qrl_pose)
qrl_stage(sim      DEPS qrl_servo qrl_imaging qrl_detect)
qrl_stage(map      DEPS qrl_payload nlohmann_json::nlohmann_json yaml-cpp opencv_core opencv_imgproc opencv_imgcodecs)
qrl_stage(tour     DEPS qrl_sim qrl_map qrl_detect qrl_imaging yaml-cpp)

# The demo's default scenario, compiled into the tour stage.
set(home_scenario ${PROJECT_SOURCE_DIR}/scenarios/home.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${home_scenario})
file(READ ${home_scenario} QRL_HOME_SCENARIO)
configure_file(tour/default_scenario.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/tour/default_scenario.cpp @ONLY)
target_sources(qrl_tour PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/tour/default_scenario.cpp)

get_property(stages GLOBAL PROPERTY QRL_STAGES)
add_library(qrlandmark INTERFACE)
target_link_libraries(qrlandmark INTERFACE ${stages})
add_library(qrlandmark::qrlandmark ALIAS qrlandmark)

# ---------------------------------------------------------------- install: libraries, headers, package
# find_package(qrlandmark) gives qrlandmark::qrlandmark (and each stage as qrlandmark::qrl_STAGE);
# pkg-config --cflags --libs qrlandmark for other build systems. The warning/sanitizer target
# qrl_build_flags is linked as $<BUILD_INTERFACE:...> and is not part of the export.
include(CMakePackageConfigHelpers)
install(TARGETS ${stages} qrlandmark EXPORT qrlandmarkTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/qrlandmark DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(QRL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/qrlandmark)
install(EXPORT qrlandmarkTargets NAMESPACE qrlandmark:: DESTINATION ${QRL_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/qrlandmarkConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/qrlandmarkConfig.cmake INSTALL_DESTINATION ${QRL_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/qrlandmarkConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/qrlandmarkConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/qrlandmarkConfigVersion.cmake
        DESTINATION ${QRL_CMAKE_DIR})
# Static libraries in link order (dependents first).
set(QRL_PC_LIBS "")
foreach(stage sim servo detect imaging calib map robot pose marker camera payload common)
  if(TARGET qrl_${stage})
    string(APPEND QRL_PC_LIBS " -lqrl_${stage}")
  endif()
endforeach()
# The prefix relative to the .pc file, so the installed tree can be moved.
file(RELATIVE_PATH QRL_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" QRL_PC_TO_PREFIX "${QRL_PC_TO_PREFIX}")
configure_file(${PROJECT_SOURCE_DIR}/cmake/qrlandmark.pc.in ${CMAKE_CURRENT_BINARY_DIR}/qrlandmark.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/qrlandmark.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

file(GLOB cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_executable(qrlandmark_cli ${cli_sources})
set_target_properties(qrlandmark_cli PROPERTIES OUTPUT_NAME qrlandmark)
target_link_libraries(qrlandmark_cli PRIVATE qrlandmark CLI11::CLI11 nlohmann_json::nlohmann_json qrl_build_flags
                      opencv_calib3d opencv_videoio)
if(QRL_HAVE_APRILTAG)
  target_link_libraries(qrlandmark_cli PRIVATE apriltag::apriltag)
  target_compile_definitions(qrlandmark_cli PRIVATE QRL_HAVE_APRILTAG=1)
endif()

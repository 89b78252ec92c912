# libFuzzer targets (QRL_FUZZ=ON, clang): fuzz/fuzz_NAME.cpp is the target fuzz_NAME, its seeds are in
# fuzz/corpus/NAME/. scripts/fuzz.sh builds and runs them. A new target is one source file and one line
# here naming the stages it links.
function(qrl_fuzzer name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_DEPS} qrl_build_flags)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(qrl_fuzzers fuzz_${name})
endfunction()

add_custom_target(qrl_fuzzers)
qrl_fuzzer(payload      DEPS qrl_payload nlohmann_json::nlohmann_json)
qrl_fuzzer(camera_info  DEPS qrl_camera)
qrl_fuzzer(registry     DEPS qrl_map)
qrl_fuzzer(extrinsics   DEPS qrl_calib)
qrl_fuzzer(detect_image DEPS qrl_detect opencv_imgcodecs)
qrl_fuzzer(detect_raw   DEPS qrl_detect)

# CTest: `cmake --install` into a fresh prefix under the build tree, then the example project in
# examples/cpp configured against it with find_package(qrlandmark), built and run; and the installed
# pkg-config file resolved with all its Requires and the example built with its flags alone.
# Variables: BUILD_DIR, SOURCE_DIR, WORK_DIR, CXX_COMPILER, BUILD_TYPE.
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f include/qrlandmark/detect.hpp bin/qrlandmark)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "not installed: ${f}")
  endif()
endforeach()
file(GLOB_RECURSE config "${prefix}/*/qrlandmarkConfig.cmake")
file(GLOB_RECURSE pc "${prefix}/*/qrlandmark.pc")
if(NOT config OR NOT pc)
  message(FATAL_ERROR "no qrlandmarkConfig.cmake or qrlandmark.pc under ${prefix}")
endif()
file(GLOB_RECURSE targets "${prefix}/*/qrlandmarkTargets*.cmake")
foreach(t ${targets})
  file(READ "${t}" text)
  if(text MATCHES "qrl_build_flags")
    message(FATAL_ERROR "the internal target qrl_build_flags leaked into ${t}")
  endif()
endforeach()

# pkg-config: every Requires found, our include dir and libraries listed.
get_filename_component(pcdir "${pc}" DIRECTORY)
set(ENV{PKG_CONFIG_PATH} "${pcdir}")
run(pkg-config --print-errors --cflags --libs qrlandmark)
if(NOT last_output MATCHES "-lqrl_detect" OR NOT last_output MATCHES "include")
  message(FATAL_ERROR "pkg-config qrlandmark gives: ${last_output}")
endif()
# The example built with nothing but the pkg-config flags, and run.
string(STRIP "${last_output}" pc_flags)
separate_arguments(pc_flags UNIX_COMMAND "${pc_flags}")
run(${CXX_COMPILER} -O1 "${SOURCE_DIR}/examples/cpp/locate_example.cpp" -o "${WORK_DIR}/locate_example_pc" ${pc_flags})
run("${WORK_DIR}/locate_example_pc")

run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/cpp" -B "${WORK_DIR}/example" -DCMAKE_PREFIX_PATH=${prefix}
    -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_BUILD_TYPE=${BUILD_TYPE})
run(${CMAKE_COMMAND} --build "${WORK_DIR}/example")
run("${WORK_DIR}/example/locate_example")
message(STATUS "${last_output}")

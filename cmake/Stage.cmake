# Warnings and sanitizers for the project's own targets.
add_library(qrl_build_flags INTERFACE)
target_compile_options(qrl_build_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
if(QRL_WERROR)
  # -Wrestrict is kept as a warning: GCC 12 reports false positives inside libstdc++ for
  # `"literal" + std::to_string(...)` (GCC bug 105329).
  target_compile_options(qrl_build_flags INTERFACE -Werror)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")  # clang has no -Wrestrict (the fuzz tree is clang)
    target_compile_options(qrl_build_flags INTERFACE -Wno-error=restrict)
  endif()
endif()
if(QRL_SANITIZE)
  target_compile_options(qrl_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(qrl_build_flags INTERFACE -fsanitize=address,undefined)
  # GCC 12 reports false -Wmaybe-uninitialized inside libstdc++ (<regex>) under the sanitizers.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(qrl_build_flags INTERFACE -Wno-error=maybe-uninitialized)
  endif()
endif()

if(QRL_FUZZ)
  # Coverage instrumentation for libFuzzer plus both sanitizers in every stage; the fuzz targets link
  # the fuzzer runtime (fuzz/CMakeLists.txt).
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "QRL_FUZZ=ON needs clang: configure a separate tree with CC=clang CXX=clang++")
  endif()
  target_compile_options(qrl_build_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
endif()

# qrl_stage(NAME DEPS ...): the library of one pipeline stage, built from src/NAME/*.cpp.
function(qrl_stage name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(NOT sources)
    message(STATUS "stage ${name}: no sources yet, skipped")
    return()
  endif()
  add_library(qrl_${name} STATIC ${sources})
  target_include_directories(qrl_${name}
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(qrl_${name} PUBLIC ${ARG_DEPS} PRIVATE $<BUILD_INTERFACE:qrl_build_flags>)
  set_property(GLOBAL APPEND PROPERTY QRL_STAGES qrl_${name})
endfunction()

# qrl_test(STAGE DEPS ...): tests/STAGE/*_test.cpp as one GoogleTest binary test_STAGE.
function(qrl_test stage)
  cmake_parse_arguments(ARG "" "" "DEPS;LABELS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cpp")
  if(NOT sources)
    return()
  endif()
  add_executable(test_${stage} ${sources})
  target_link_libraries(test_${stage} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main qrl_build_flags)
  target_include_directories(test_${stage} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(test_${stage} PRIVATE
    QRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    QRL_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    QRL_CLI_PATH="$<TARGET_FILE:qrlandmark_cli>")
  # Labels: gtest_discover_tests (CMake 3.25) writes PROPERTIES unquoted, so a list "a;b" would become
  # LABELS a plus a stray b (then `ctest -LE no_sanitize` excluded nothing). The labels are set by an
  # include file run after the discovered tests' own, on their list.
  gtest_discover_tests(test_${stage} DISCOVERY_TIMEOUT 120 TEST_LIST test_${stage}_list)
  set(labels_file ${CMAKE_CURRENT_BINARY_DIR}/test_${stage}_labels.cmake)
  file(WRITE ${labels_file}
       "if(test_${stage}_list)\n  set_tests_properties(\${test_${stage}_list} PROPERTIES LABELS \"${stage};${ARG_LABELS}\")\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${labels_file})
endfunction()

# Every dependency comes from a Debian 12 package (see scripts/deps.sh).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d videoio)
find_package(ZXing REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(QRENCODE REQUIRED IMPORTED_TARGET libqrencode)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

# AprilTag 3 (peer in evaluations and benchmarks only).
find_path(APRILTAG_INCLUDE_DIR apriltag/apriltag.h)
find_library(APRILTAG_LIBRARY apriltag)
if(APRILTAG_INCLUDE_DIR AND APRILTAG_LIBRARY)
  add_library(apriltag::apriltag UNKNOWN IMPORTED)
  set_target_properties(apriltag::apriltag PROPERTIES
    IMPORTED_LOCATION "${APRILTAG_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${APRILTAG_INCLUDE_DIR};${APRILTAG_INCLUDE_DIR}/apriltag")
  set(QRL_HAVE_APRILTAG ON)
endif()

# A project using the installed qrlandmark package:
#   cmake -S examples/cpp -B build-example -DCMAKE_PREFIX_PATH=/where/qrlandmark/is/installed
cmake_minimum_required(VERSION 3.25)
project(qrlandmark_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(qrlandmark 0.1 REQUIRED)
add_executable(locate_example locate_example.cpp)
target_link_libraries(locate_example PRIVATE qrlandmark::qrlandmark)

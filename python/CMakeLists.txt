# The Python module `qrlandmark` (pybind11), built into build/python/ so that
# PYTHONPATH=build/python python3 -c 'import qrlandmark' works.
pybind11_add_module(qrlandmark_python MODULE module.cpp)
set_target_properties(qrlandmark_python PROPERTIES OUTPUT_NAME qrlandmark
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(qrlandmark_python PRIVATE qrlandmark nlohmann_json::nlohmann_json opencv_videoio
                      $<BUILD_INTERFACE:qrl_build_flags>)

cmake_minimum_required(VERSION 3.25)
# PCL's CMake config pulls VTK, which needs the C language enabled.
project(ajar VERSION 0.1.0 DESCRIPTION "Perception for robot door opening" LANGUAGES C CXX)

# A default, not a forced value: users and packagers pick their own build type.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_SHARED_LIBS "Build libajar as a shared library" ON)
option(AJAR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(AJAR_BUILD_BENCH "Build the Google Benchmark target" ON)
option(AJAR_BUILD_TOOLS "Build the ajar command-line tool and the evaluation programs" ON)
option(AJAR_WITH_VISP "Build the optional ViSP controller example/test when ViSP is found" ON)
option(AJAR_SANITIZE "Instrument everything with AddressSanitizer + UndefinedBehaviorSanitizer (make test-sanitize)" OFF)
option(AJAR_BUILD_FUZZ "Build the libFuzzer harnesses in fuzz/ (needs clang; make fuzz)" OFF)
option(AJAR_BUILD_PYTHON "Build the Python bindings (python/, pybind11) when pybind11 is found" ON)
option(AJAR_BUILD_ROS "Build the ROS 1 adapter (ros/: ajar_ros_node, bag input) when ROS 1 is found" ON)

# Sanitizers (issue 36): -O1 -g1 after the build type's flags, so reports have lines and the
# build stays about as fast as Release; UB aborts (no recovery) so ctest sees it as a failure.
if(AJAR_SANITIZE OR AJAR_BUILD_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=address,undefined)
endif()
if(AJAR_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "AJAR_BUILD_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++")
  endif()
  # Coverage feedback in the library code the harnesses call; the harnesses link -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
# calib3d, features2d, video and tracking: for the tests, benchmarks and evaluations (baselines).
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio dnn calib3d features2d video tracking)
find_package(PCL 1.13 REQUIRED COMPONENTS common io sample_consensus segmentation)
find_package(Ceres 2.1 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/ajarOnnxRuntime.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/ajarRos.cmake)

add_subdirectory(lib)
# Python bindings (issue 35): a shared, uninstrumented build only (an ASan extension would need
# libasan preloaded into the interpreter; a static libajar is for C++ consumers).
set(AJAR_HAVE_PYTHON OFF)
if(AJAR_BUILD_PYTHON AND (AJAR_SANITIZE OR AJAR_BUILD_FUZZ OR NOT BUILD_SHARED_LIBS))
  message(STATUS "ajar: Python bindings off in a sanitizer, fuzz or static build")
elseif(AJAR_BUILD_PYTHON)
  # Debian's system interpreter (python3-numpy, python3-pytest) rather than another python3 on PATH.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 3.9 QUIET COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.6 CONFIG QUIET)
  if(Python3_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
    set(AJAR_HAVE_PYTHON ON)
  else()
    message(STATUS "ajar: Python bindings off: pybind11-dev or python3-dev not found (scripts/install-deps installs them)")
  endif()
endif()
if(AJAR_HAVE_ROS)
  add_subdirectory(ros)
endif()
if(AJAR_BUILD_TOOLS)
  add_subdirectory(cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/eval/CMakeLists.txt)
    add_subdirectory(eval)
  endif()
elseif(AJAR_BUILD_TESTS)
  message(FATAL_ERROR "AJAR_BUILD_TESTS needs AJAR_BUILD_TOOLS (the tests run the ajar tool)")
endif()

if(AJAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(AJAR_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
if(AJAR_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
# Optional ViSP controller component (issue 6): built only when ViSP (libvisp-dev) is found.
if(AJAR_WITH_VISP)
  find_package(VISP QUIET)
  if(VISP_FOUND)
    add_subdirectory(examples/visp_pbvs)
  endif()
endif()

# Package export: find_package(ajar [COMPONENTS m...]) + target_link_libraries(x ajar::ajar or ajar::m).
include(CMakePackageConfigHelpers)
set(AJAR_CONFIG_MODULE_DEPS "")
foreach(m ${AJAR_MODULES})
  string(APPEND AJAR_CONFIG_MODULE_DEPS "set(_ajar_deps_${m} ${AJAR_MODULE_DEPS_${m}})\n")
endforeach()
if(BUILD_SHARED_LIBS)
  set(AJAR_STATIC OFF)
else()
  set(AJAR_STATIC ON)
endif()
configure_package_config_file(cmake/ajarConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ajarConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ajar)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ajarConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ajarConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/ajarConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ajar)
# Every committed model with its sidecars, and the detector profiles that name them.
file(GLOB AJAR_MODEL_FILES ${CMAKE_CURRENT_SOURCE_DIR}/models/*.onnx ${CMAKE_CURRENT_SOURCE_DIR}/models/*.names
  ${CMAKE_CURRENT_SOURCE_DIR}/models/*.json)
list(FILTER AJAR_MODEL_FILES EXCLUDE REGEX "\\.metrics\\.json$")
install(FILES ${AJAR_MODEL_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/ajar/models OPTIONAL)

# ROS 1 adapter (issue 35): the library ajar_ros (message conversions, bag reader / writer) and the
# node ajar_ros_node, on the ROS 1 that Debian 12 ships (ros-core-dev, libroscpp-dev,
# librosbag-dev, libcv-bridge-dev, libmessage-filters-dev, ros-*-msgs). Optional: the top-level
# CMakeLists.txt adds this folder only when AjarFindRos found everything.
#
# The ROS libraries are found by name here rather than through their catkin CMake configs: those
# configs run catkin's Python (catkin_pkg, ament_package; not the python3 first on PATH), and
# rosbag's and tf2_ros's pull in catkin's test setup (it defines its own gtest targets) into every
# project that finds them.

# Static: linked into ajar_ros_node and the ajar tool, nothing more to install.
add_library(ajar_ros STATIC src/convert.cpp src/bag.cpp)
add_library(ajar::ros ALIAS ajar_ros)
# C++17 (below), so against libajar's include directory and files, as eval/ajar_eval_stereo: the
# ajar targets carry the cxx_std_20 requirement of the library's own sources.
set(_ajar_files)
foreach(m ${AJAR_MODULES})
  list(APPEND _ajar_files $<TARGET_FILE:ajar_${m}>)
endforeach()
target_include_directories(ajar_ros PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<TARGET_PROPERTY:ajar_core,INTERFACE_INCLUDE_DIRECTORIES> ${AJAR_ROS_INCLUDE_DIRS})
target_link_libraries(ajar_ros PUBLIC ${_ajar_files} Eigen3::Eigen nlohmann_json::nlohmann_json ${AJAR_ROS_LIBRARIES}
  opencv_imgproc opencv_core)
foreach(m ${AJAR_MODULES})
  add_dependencies(ajar_ros ajar_${m})
endforeach()
target_compile_options(ajar_ros PRIVATE -Wall -Wextra)
# ROS 1's generated message headers use std::allocator<void>::rebind, which C++20 removed: the
# adapter is C++17 code (ajar's public headers compile as C++17 too). bag.hpp, the one header the
# C++20 ajar tool includes, has no ROS header in it.
target_compile_options(ajar_ros PRIVATE -Wno-deprecated-declarations)
set_target_properties(ajar_ros PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(ajar_ros_node src/node.cpp)
target_link_libraries(ajar_ros_node PRIVATE ajar_ros)
target_compile_options(ajar_ros_node PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
set_target_properties(ajar_ros_node PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/ros INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

set_target_properties(ajar_ros ajar_ros_node PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
install(TARGETS ajar_ros_node COMPONENT ros RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

file(GLOB AJAR_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(ajar_cli ${AJAR_CLI_SOURCES})
set_target_properties(ajar_cli PROPERTIES OUTPUT_NAME ajar
  INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_compile_options(ajar_cli PRIVATE -Wall -Wextra)
target_compile_definitions(ajar_cli PRIVATE AJAR_VERSION="${PROJECT_VERSION}")
target_link_libraries(ajar_cli PRIVATE ajar::ajar CLI11::CLI11 opencv_imgcodecs)  # pictures (--draw)
# ROS 1 bag inputs (--topics) when the adapter is built (cmake/ajarRos.cmake).
if(AJAR_HAVE_ROS)
  target_link_libraries(ajar_cli PRIVATE ajar_ros)
  target_compile_definitions(ajar_cli PRIVATE AJAR_HAVE_ROS)
endif()
install(TARGETS ajar_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

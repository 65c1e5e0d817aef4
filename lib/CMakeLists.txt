# Every module's sources: lib/src/<module>/*.cpp.
file(GLOB_RECURSE AJAR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ajar ${AJAR_SOURCES})
add_library(ajar::ajar ALIAS ajar)
set_target_properties(ajar PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME ajar)
target_compile_features(ajar PUBLIC cxx_std_20)
target_compile_options(ajar PRIVATE -Wall -Wextra)
target_include_directories(ajar PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(ajar PRIVATE AJAR_VERSION="${PROJECT_VERSION}")
target_link_libraries(ajar
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE opencv_calib3d opencv_features2d opencv_dnn opencv_video opencv_tracking
          ${PCL_LIBRARIES} Ceres::ceres yaml-cpp)
# PCL 1.13 exposes include dirs/definitions as variables, kept private to libajar.
target_include_directories(ajar SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(ajar PRIVATE ${PCL_DEFINITIONS})
# The detector's ONNX Runtime engine: headers at build time, the library dlopen'ed at run time
# (cmake/ajarOnnxRuntime.cmake); the copy found now is installed beside libajar.
target_link_libraries(ajar PRIVATE ${CMAKE_DL_LIBS})
if(AJAR_HAVE_ONNXRUNTIME)
  target_include_directories(ajar SYSTEM PRIVATE ${AJAR_ORT_INCLUDE_DIR})
  target_compile_definitions(ajar PRIVATE AJAR_HAVE_ONNXRUNTIME=1)
  if(AJAR_ORT_LIBRARY_FILE)
    target_compile_definitions(ajar PRIVATE AJAR_ORT_BUILD_LIBRARY="${AJAR_ORT_LIBRARY_FILE}"
      AJAR_ORT_INSTALL_LIBRARY="${CMAKE_INSTALL_FULL_LIBDIR}/ajar/libonnxruntime.so.1")
    install(FILES ${AJAR_ORT_LIBRARY_FILE} DESTINATION ${CMAKE_INSTALL_LIBDIR}/ajar RENAME libonnxruntime.so.1)
  endif()
else()
  target_compile_definitions(ajar PRIVATE AJAR_HAVE_ONNXRUNTIME=0)
endif()

install(TARGETS ajar EXPORT ajarTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ajar DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

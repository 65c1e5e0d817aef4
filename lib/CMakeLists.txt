# One library per module (issue 32): lib/src/<module>/*.cpp -> target ajar_<module>, exported as
# ajar::<module>, file libajar_<module>.so. Each links only what its sources include, by named
# component, so a consumer of ajar::detect loads neither PCL, VTK nor Ceres. ajar::ajar is the
# umbrella (every module) for the consumers that existed before the split.
#
#   module    depends on (public)   links privately
#   core      Eigen, nlohmann-json,  yaml-cpp (rig files)
#             OpenCV core/imgproc
#   io        core                   opencv_imgcodecs (image files; on Debian it loads GDAL, HDF5, ...),
#                                    opencv_videoio (video files, cameras: io/video.hpp)
#   pcd       core                   pcl_io, pcl_common (PCD files in and out)
#   detect    core                   opencv_dnn, libdl (ONNX Runtime is dlopen'ed)
#   context   core
#   features  core                   pcl_segmentation, pcl_sample_consensus, pcl_common (RANSAC plane)
#   stereo    core                   Ceres (door-axis solve)
#   fusion    core                   Ceres (hand/vision smoother)
#   synth     core, io, pcd          yaml-cpp (scene files), opencv_imgcodecs
#   servo     Eigen
#   eval      core, stereo (axis distances of the track metrics)
#   perception core, io, detect, context, features, stereo, fusion: DoorPerception, one call per frame
#
# AJAR_MODULE_DEPS is read again by cmake/ajarConfig.cmake.in (find_package(ajar COMPONENTS ...)).
set(AJAR_MODULES core io pcd detect context features stereo fusion synth servo eval perception)
set(AJAR_MODULE_DEPS_core "")
set(AJAR_MODULE_DEPS_io core)
set(AJAR_MODULE_DEPS_pcd core)
set(AJAR_MODULE_DEPS_detect core)
set(AJAR_MODULE_DEPS_context core)
set(AJAR_MODULE_DEPS_features core)
set(AJAR_MODULE_DEPS_stereo core)
set(AJAR_MODULE_DEPS_fusion core)
set(AJAR_MODULE_DEPS_synth core io pcd)
set(AJAR_MODULE_DEPS_servo "")
set(AJAR_MODULE_DEPS_eval core stereo)
set(AJAR_MODULE_DEPS_perception core io detect context features stereo fusion)
foreach(m ${AJAR_MODULES})
  set(AJAR_MODULE_DEPS_${m} "${AJAR_MODULE_DEPS_${m}}" PARENT_SCOPE)
endforeach()
set(AJAR_MODULES "${AJAR_MODULES}" PARENT_SCOPE)

# Each module's sources compile in an OBJECT library (ajar_<module>_obj) that carries only the
# external usage requirements, so the Makefile generator does not hold a module's compiles back
# until the modules it links are built: every object of the library compiles in parallel, as in
# the single-library build. (Measured, issue 32, 2 cores, no ccache: a clean library + CLI build
# took 194 s as one library, 196-201 s as modules, 194 s with these object libraries and the CLI's
# stereo code compiled once.)
function(ajar_add_module name)
  cmake_parse_arguments(M "" "" "PUBLIC;PRIVATE" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${name}/*.cpp)
  set(t ajar_${name})
  set(o ajar_${name}_obj)
  add_library(${o} OBJECT ${sources})
  # -fPIC always (the objects go into a shared or a static library), and no
  # -Dajar_<module>_EXPORTS: a static build compiles with the shared build's exact flags, so
  # ccache serves it (the static consumer test relies on that).
  set_target_properties(${o} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_features(${o} PUBLIC cxx_std_20)
  target_compile_options(${o} PRIVATE -Wall -Wextra)
  target_include_directories(${o} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  # The public external dependencies of this module and of the modules it depends on (their
  # headers are included), without a build-order dependency on those modules.
  set(ext ${M_PUBLIC})
  foreach(d ${AJAR_MODULE_DEPS_${name}})
    list(APPEND ext ${AJAR_MODULE_PUBLIC_${d}})
  endforeach()
  target_link_libraries(${o} PRIVATE ${ext} ${M_PRIVATE})
  add_library(${t} $<TARGET_OBJECTS:${o}>)
  add_library(ajar::${name} ALIAS ${t})
  set_target_properties(${t} PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
    EXPORT_NAME ${name} OUTPUT_NAME ajar_${name} DEFINE_SYMBOL "")
  # Installed, each module finds the modules it links beside itself (a loader that did not come
  # through the CLI's RPATH: the Python extension, a dlopen'ed plugin; RUNPATH is not transitive).
  set_target_properties(${t} PROPERTIES INSTALL_RPATH "$ORIGIN")
  target_compile_features(${t} PUBLIC cxx_std_20)
  target_include_directories(${t} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  set(deps)
  foreach(d ${AJAR_MODULE_DEPS_${name}})
    list(APPEND deps ajar_${d})
  endforeach()
  target_link_libraries(${t} PUBLIC ${deps} ${M_PUBLIC} PRIVATE ${M_PRIVATE})
  set(AJAR_MODULE_PUBLIC_${name} ${ext} PARENT_SCOPE)
  install(TARGETS ${t} EXPORT ajar_${name}Targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(EXPORT ajar_${name}Targets NAMESPACE ajar:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ajar)
endfunction()

ajar_add_module(core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json opencv_core opencv_imgproc
  PRIVATE yaml-cpp)
target_compile_definitions(ajar_core_obj PRIVATE AJAR_VERSION="${PROJECT_VERSION}")
# The source tree's models/ is the resolver's last folder (a build that was not installed).
set_source_files_properties(src/core/models.cpp TARGET_DIRECTORY ajar_core_obj PROPERTIES COMPILE_DEFINITIONS AJAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(ajar_core PRIVATE ${CMAKE_DL_LIBS})  # dladdr: the installed model folder (core/models.cpp)
ajar_add_module(io PRIVATE opencv_imgcodecs opencv_videoio)
ajar_add_module(pcd PRIVATE pcl_io pcl_common)
ajar_add_module(detect PRIVATE opencv_dnn ${CMAKE_DL_LIBS})
ajar_add_module(context)
ajar_add_module(features PRIVATE pcl_segmentation pcl_sample_consensus pcl_common)
ajar_add_module(stereo PRIVATE Ceres::ceres)
ajar_add_module(fusion PRIVATE Ceres::ceres)
ajar_add_module(synth PRIVATE yaml-cpp opencv_imgcodecs)
ajar_add_module(servo PUBLIC Eigen3::Eigen)
ajar_add_module(eval)
ajar_add_module(perception)

# The detector's ONNX Runtime engine: headers at build time, the library dlopen'ed at run time
# (cmake/ajarOnnxRuntime.cmake); the copy found now is installed beside the libraries.
if(AJAR_HAVE_ONNXRUNTIME)
  target_include_directories(ajar_detect_obj SYSTEM PRIVATE ${AJAR_ORT_INCLUDE_DIR})
  target_compile_definitions(ajar_detect_obj PRIVATE AJAR_HAVE_ONNXRUNTIME=1)
  if(AJAR_ORT_LIBRARY_FILE)
    target_compile_definitions(ajar_detect_obj PRIVATE AJAR_ORT_BUILD_LIBRARY="${AJAR_ORT_LIBRARY_FILE}"
      AJAR_ORT_INSTALL_LIBRARY="${CMAKE_INSTALL_FULL_LIBDIR}/ajar/libonnxruntime.so.1")
    install(FILES ${AJAR_ORT_LIBRARY_FILE} DESTINATION ${CMAKE_INSTALL_LIBDIR}/ajar RENAME libonnxruntime.so.1)
  endif()
else()
  target_compile_definitions(ajar_detect_obj PRIVATE AJAR_HAVE_ONNXRUNTIME=0)
endif()

# The umbrella: ajar::ajar = every module (find_package(ajar) without COMPONENTS).
add_library(ajar INTERFACE)
add_library(ajar::ajar ALIAS ajar)
set_target_properties(ajar PROPERTIES EXPORT_NAME ajar)
foreach(m ${AJAR_MODULES})
  target_link_libraries(ajar INTERFACE ajar_${m})
endforeach()
install(TARGETS ajar EXPORT ajar_ajarTargets)
install(EXPORT ajar_ajarTargets NAMESPACE ajar:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ajar)
install(DIRECTORY include/ajar DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

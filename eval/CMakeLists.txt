# Evaluation programs (DESIGN §6); scripts/eval.sh runs them and writes eval/report.md.
add_executable(ajar_eval_detection detection_eval.cpp)
target_compile_options(ajar_eval_detection PRIVATE -Wall -Wextra)
target_link_libraries(ajar_eval_detection PRIVATE ajar::ajar CLI11::CLI11)

# Stereo evaluation (issue 6; eval/run_stereo.sh runs it): compares with OpenCV CSRT/KCF and ViSP
# vpDot2, so it is built only when ViSP is found, as C++17 (ViSP 3.5's headers do not compile as
# C++20) against libajar's include directories and file, like examples/visp_pbvs.
if(AJAR_WITH_VISP)
  find_package(VISP QUIET)
  if(VISP_FOUND)
    add_executable(ajar_eval_stereo stereo_eval.cpp)
    set_target_properties(ajar_eval_stereo PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
    target_include_directories(ajar_eval_stereo PRIVATE $<TARGET_PROPERTY:ajar_core,INTERFACE_INCLUDE_DIRECTORIES>
                               ${VISP_INCLUDE_DIRS})
    set(_ajar_files)
    foreach(m synth pcd io stereo fusion detect core)
      list(APPEND _ajar_files $<TARGET_FILE:ajar_${m}>)
    endforeach()
    target_link_libraries(ajar_eval_stereo PRIVATE ${_ajar_files} Eigen3::Eigen ${VISP_LIBRARIES}
                          opencv_tracking opencv_video opencv_imgcodecs opencv_imgproc opencv_core)
    add_dependencies(ajar_eval_stereo ajar_synth ajar_pcd ajar_io ajar_stereo ajar_fusion ajar_detect ajar_core)
  endif()
endif()

file(GLOB AJAR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(ajar_bench ${AJAR_BENCH_SOURCES})
target_compile_options(ajar_bench PRIVATE -Wall -Wextra)
target_link_libraries(ajar_bench PRIVATE ajar::ajar benchmark::benchmark_main opencv_calib3d opencv_dnn
  opencv_video opencv_tracking opencv_imgcodecs)
target_compile_definitions(ajar_bench PRIVATE AJAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

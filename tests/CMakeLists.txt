find_package(GTest REQUIRED)
include(GoogleTest)

# One gtest executable per library module: tests/<module>/*_test.cpp -> ajar_<module>_tests.
file(GLOB AJAR_TEST_MODULES LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(module ${AJAR_TEST_MODULES})
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${module} OR module STREQUAL "consumer" OR module STREQUAL "data")
    continue()
  endif()
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  if(NOT sources)
    continue()
  endif()
  add_executable(ajar_${module}_tests ${sources})
  target_compile_options(ajar_${module}_tests PRIVATE -Wall -Wextra)
  target_include_directories(ajar_${module}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ajar_${module}_tests PRIVATE ajar::ajar GTest::gtest GTest::gtest_main
    opencv_calib3d opencv_dnn opencv_video opencv_tracking)
  target_compile_definitions(ajar_${module}_tests PRIVATE
    AJAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" AJAR_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    AJAR_CLI="$<TARGET_FILE:ajar_cli>" AJAR_TEST_ORT_COMPILED_IN=$<BOOL:${AJAR_HAVE_ONNXRUNTIME}>)
  gtest_discover_tests(ajar_${module}_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endforeach()

# The library-linking use case: install into a temp prefix, build a consumer with find_package(ajar).
add_test(NAME consumer.find_package
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_work -DCXX=${CMAKE_CXX_COMPILER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer.find_package PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)

find_package(GTest REQUIRED)
include(GoogleTest)

# One gtest executable per library module: tests/<module>/*_test.cpp -> ajar_<module>_tests.
file(GLOB AJAR_TEST_MODULES LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(module ${AJAR_TEST_MODULES})
  if(NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${module} OR module STREQUAL "consumer" OR module STREQUAL "data"
     OR module STREQUAL "ros")
    continue()
  endif()
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  if(NOT sources)
    continue()
  endif()
  add_executable(ajar_${module}_tests ${sources})
  # One translation unit per test program: gtest and the ajar headers are parsed once, not per file.
  set_target_properties(ajar_${module}_tests PROPERTIES UNITY_BUILD ON)
  target_compile_options(ajar_${module}_tests PRIVATE -Wall -Wextra)
  target_include_directories(ajar_${module}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ajar_${module}_tests PRIVATE ajar::ajar GTest::gtest GTest::gtest_main
    opencv_calib3d opencv_dnn opencv_video opencv_tracking opencv_imgcodecs opencv_videoio)
  if(module STREQUAL "pcd")
    target_link_libraries(ajar_${module}_tests PRIVATE pcl_common pcl_io)  # PCL console level; PCL-written files
  endif()
  target_compile_definitions(ajar_${module}_tests PRIVATE
    AJAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}" AJAR_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    AJAR_CLI="$<TARGET_FILE:ajar_cli>" AJAR_TEST_ORT_COMPILED_IN=$<BOOL:${AJAR_HAVE_ONNXRUNTIME}>)
  gtest_discover_tests(ajar_${module}_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endforeach()

# The library-linking use cases (tests/consumer/run_consumer_test.cmake): an installed copy with the
# umbrella and a detect-only consumer, and a static build of the library with a consumer.
add_test(NAME consumer.find_package
  COMMAND ${CMAKE_COMMAND} -DMODE=shared -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_work -DCXX=${CMAKE_CXX_COMPILER} -DSANITIZE=${AJAR_SANITIZE}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer.find_package PROPERTIES TIMEOUT 600)
if(BUILD_SHARED_LIBS)
  cmake_host_system_information(RESULT _ajar_cores QUERY NUMBER_OF_LOGICAL_CORES)
  add_test(NAME consumer.static
    COMMAND ${CMAKE_COMMAND} -DMODE=static -DPROJECT_DIR=${PROJECT_SOURCE_DIR}
            -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_static
            -DCXX=${CMAKE_CXX_COMPILER} -DJOBS=${_ajar_cores} -DSANITIZE=${AJAR_SANITIZE}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
  set_tests_properties(consumer.static PROPERTIES TIMEOUT 1500)
endif()

# The README's library snippet (examples/readme/task_frames.cpp, shown whole in README.md): compiled
# here, run from the repository root on the bundled sample; it must print task frames, and README
# must show the file as it is.
add_executable(ajar_readme_example ${PROJECT_SOURCE_DIR}/examples/readme/task_frames.cpp)
target_link_libraries(ajar_readme_example PRIVATE ajar::perception)
add_test(NAME readme.library_snippet
  COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:ajar_readme_example> -DSNIPPET=${PROJECT_SOURCE_DIR}/examples/readme/task_frames.cpp
          -DREADME=${PROJECT_SOURCE_DIR}/README.md -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_snippet_test.cmake
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(readme.library_snippet PROPERTIES TIMEOUT 300)
add_test(NAME readme.commands
  COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DCLI=$<TARGET_FILE:ajar_cli> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/readme_commands -DHAVE_ROS=${AJAR_HAVE_ROS}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_commands_test.cmake)
set_tests_properties(readme.commands PROPERTIES TIMEOUT 600)


# The bad-input corpus (issues 36, 37; tests/badinput/corpus.py): one test per kind of bad input,
# each running the real CLI on files the script makes from the bundled samples. Under sanitizers
# (make test-sanitize) the time bounds are 4x longer.
find_program(AJAR_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(AJAR_SYSTEM_PYTHON)
  execute_process(COMMAND ${AJAR_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/badinput/corpus.py --list
    OUTPUT_VARIABLE _ajar_bad_kinds OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _ajar_bad_rc)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/badinput/corpus.py)
  if(NOT _ajar_bad_rc EQUAL 0)
    message(FATAL_ERROR "tests/badinput/corpus.py --list failed")
  endif()
  foreach(kind ${_ajar_bad_kinds})
    add_test(NAME badinput.${kind}
      COMMAND ${AJAR_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/badinput/corpus.py --cli $<TARGET_FILE:ajar_cli>
              --work ${CMAKE_CURRENT_BINARY_DIR}/badinput --case ${kind})
    set_tests_properties(badinput.${kind} PROPERTIES TIMEOUT 900
      ENVIRONMENT "AJAR_CORPUS_TIME_SCALE=$<IF:$<BOOL:${AJAR_SANITIZE}>,4,1>")
  endforeach()
else()
  message(WARNING "no /usr/bin/python3: the bad-input corpus tests are not registered")
endif()

# The ROS 1 adapter (issue 35; ros/): conversions and bags (gtest, C++17 like the adapter), and the
# node's round trips with a real ROS master, rosbag play and the CLI's JSON (tests/ros/node_roundtrip.py).
if(AJAR_HAVE_ROS)
  add_executable(ajar_ros_tests ros/ros_test.cpp)
  set_target_properties(ajar_ros_tests PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
  target_compile_options(ajar_ros_tests PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
  target_include_directories(ajar_ros_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ajar_ros_tests PRIVATE ajar_ros GTest::gtest GTest::gtest_main opencv_imgcodecs)
  target_compile_definitions(ajar_ros_tests PRIVATE AJAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    AJAR_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared" AJAR_CLI="$<TARGET_FILE:ajar_cli>")
  add_dependencies(ajar_ros_tests ajar_cli)
  gtest_discover_tests(ajar_ros_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
  if(AJAR_SYSTEM_PYTHON)
    foreach(mode rgbd stereo)
      add_test(NAME ros.node_roundtrip_${mode}
        COMMAND ${AJAR_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/ros/node_roundtrip.py --ajar $<TARGET_FILE:ajar_cli>
                --node $<TARGET_FILE:ajar_ros_node> --mode ${mode} --work ${CMAKE_CURRENT_BINARY_DIR}/ros_roundtrip_${mode})
      # Each starts its own ROS master on a free port: they may run in parallel.
      set_tests_properties(ros.node_roundtrip_${mode} PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77)
    endforeach()
    # README.md's ROS block as written; it takes ROS's default port 11311 (RUN_SERIAL keeps the
    # other ROS tests, on their own ports, from running beside it).
    add_test(NAME ros.readme_block COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ros/readme_ros_block.sh ${PROJECT_SOURCE_DIR}
             ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/ros_readme_block)
    set_tests_properties(ros.readme_block PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
  endif()
endif()

# eval/track_eval.py (issue 33's fresh-sequence evaluation) end to end on one short dev sequence.
if(AJAR_SYSTEM_PYTHON)
  add_test(NAME eval.track_fresh_smoke
    COMMAND ${AJAR_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/eval/track_eval.py --ajar $<TARGET_FILE:ajar_cli> --set dev
            --limit 1 --frames 12 --force --work ${CMAKE_CURRENT_BINARY_DIR}/track_fresh_smoke
            --md ${CMAKE_CURRENT_BINARY_DIR}/track_fresh_smoke.md)
  set_tests_properties(eval.track_fresh_smoke PROPERTIES TIMEOUT 300
    PASS_REGULAR_EXPRESSION "measured on visible frames, pooled \\[[^]]*\\] \\| [0-9]+ % \\| [0-9]+ %")
endif()

# The Python bindings (issue 35): pytest on the build tree's package, against the CLI.
if(AJAR_HAVE_PYTHON)
  add_test(NAME python.pytest
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python.pytest PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${AJAR_PYTHON_PACKAGE_DIR};AJAR_CLI=$<TARGET_FILE:ajar_cli>;AJAR_BUILD_DIR=${PROJECT_BINARY_DIR}")
endif()

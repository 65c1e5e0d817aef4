# libFuzzer harnesses, one per reader (issue 36): configured by `make fuzz` (clang, AJAR_BUILD_FUZZ,
# static libraries so the harnesses can reach the internal readers of lib/src). fuzz/run.sh runs
# them on the seed corpus fuzz/make_seeds.py writes from the bundled samples.
set(AJAR_FUZZERS rig:core camera_info:core opencv_stereo:core scan_csv:core scan_json:core trajectory:fusion
  jsonl:core depth:io image:io pcd:pcd yolo_labels:eval,context model_sidecar:detect onnx_input:detect
  detector_profiles:detect keypoint_model:features location_prior:context)
add_custom_target(ajar_fuzzers)
foreach(entry ${AJAR_FUZZERS})
  string(REPLACE ":" ";" parts ${entry})
  list(GET parts 0 name)
  list(GET parts 1 modules)
  string(REPLACE "," ";" modules ${modules})
  set(t ajar_fuzz_${name})
  add_executable(${t} fuzz_${name}.cpp)
  target_compile_options(${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/lib/src)
  foreach(m ${modules})
    target_link_libraries(${t} PRIVATE ajar::${m})
  endforeach()
  if(name STREQUAL "model_sidecar" OR name STREQUAL "onnx_input")
    target_link_libraries(${t} PRIVATE nlohmann_json::nlohmann_json)
  endif()
  add_dependencies(ajar_fuzzers ${t})
endforeach()

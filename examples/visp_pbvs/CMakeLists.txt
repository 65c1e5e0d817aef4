# Optional ViSP controller component (issue 6): a real PBVS controller (ViSP 3.5 vpServo +
# vpSimulatorCamera, the library of the Romeo/Nao papers) consuming ajar's task frame, and a test
# that ajar's (t, θu) equals ViSP's vpFeatureTranslation / vpFeatureThetaU.
# ViSP 3.5's headers do not compile as C++20, so these targets are C++17 and use libajar's include
# directories and the servo, stereo and core library files rather than the targets (which requires C++20 of its users).
set(_ajar_inc $<TARGET_PROPERTY:ajar_core,INTERFACE_INCLUDE_DIRECTORIES>)
foreach(t ajar_visp_pbvs ajar_visp_pbvs_test)
  if(t STREQUAL "ajar_visp_pbvs")
    add_executable(${t} visp_pbvs.cpp)
  else()
    add_executable(${t} visp_pbvs_test.cpp)
  endif()
  set_target_properties(${t} PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
  target_include_directories(${t} PRIVATE ${_ajar_inc} ${VISP_INCLUDE_DIRS})
  target_link_libraries(${t} PRIVATE $<TARGET_FILE:ajar_servo> $<TARGET_FILE:ajar_stereo> $<TARGET_FILE:ajar_core>
                        Eigen3::Eigen ${VISP_LIBRARIES})
  add_dependencies(${t} ajar_servo ajar_stereo ajar_core)
endforeach()
if(AJAR_BUILD_TESTS)
  add_test(NAME visp_pbvs.features_equal_and_converges COMMAND ajar_visp_pbvs_test)
  set_tests_properties(visp_pbvs.features_equal_and_converges PROPERTIES TIMEOUT 60)
endif()

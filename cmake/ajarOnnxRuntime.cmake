# ONNX Runtime for the detector's `ort` engine (issue 31). Optional: without it libajar builds with
# the OpenCV dnn engine only, and every test still runs (the engine comparison tests skip).
# Order: an installed ONNX Runtime (find_package(onnxruntime), e.g. a user's own build), then
# AJAR_ONNXRUNTIME_ROOT, then the project's cache filled by scripts/install-onnxruntime
# ($AJAR_CACHE/onnxruntime, default ~/.cache/ajar/onnxruntime).
# libajar does not link ONNX Runtime: it needs the headers at build time and loads the library at
# run time (dlopen), so a machine without it still runs the OpenCV engine.
# Defines AJAR_HAVE_ONNXRUNTIME, AJAR_ORT_INCLUDE_DIR and AJAR_ORT_LIBRARY_FILE (the library found
# now: the first one the engine tries, and the copy installed beside libajar).
option(AJAR_WITH_ONNXRUNTIME "Build the detector's ONNX Runtime engine when ONNX Runtime is found" ON)
set(AJAR_ONNXRUNTIME_ROOT "" CACHE PATH "Folder holding include/onnxruntime_cxx_api.h and lib/libonnxruntime.so")
set(AJAR_HAVE_ONNXRUNTIME OFF)
set(AJAR_ORT_LIBRARY_FILE "")

if(AJAR_WITH_ONNXRUNTIME)
  find_package(onnxruntime CONFIG QUIET)
  if(onnxruntime_FOUND AND TARGET onnxruntime::onnxruntime)
    get_target_property(AJAR_ORT_INCLUDE_DIR onnxruntime::onnxruntime INTERFACE_INCLUDE_DIRECTORIES)
    foreach(_prop IMPORTED_LOCATION_RELEASE IMPORTED_LOCATION IMPORTED_LOCATION_NOCONFIG)
      get_target_property(_loc onnxruntime::onnxruntime ${_prop})
      if(_loc AND NOT AJAR_ORT_LIBRARY_FILE)
        set(AJAR_ORT_LIBRARY_FILE ${_loc})
      endif()
    endforeach()
    set(AJAR_HAVE_ONNXRUNTIME ON)
    message(STATUS "ajar: ONNX Runtime ${onnxruntime_VERSION} (find_package): ${AJAR_ORT_LIBRARY_FILE}")
  else()
    set(_ort_hints)
    if(AJAR_ONNXRUNTIME_ROOT)
      list(APPEND _ort_hints ${AJAR_ONNXRUNTIME_ROOT})
    endif()
    if(DEFINED ENV{AJAR_CACHE})
      list(APPEND _ort_hints $ENV{AJAR_CACHE}/onnxruntime)
    endif()
    if(DEFINED ENV{HOME})
      list(APPEND _ort_hints $ENV{HOME}/.cache/ajar/onnxruntime)
    endif()
    find_path(AJAR_ORT_INCLUDE_DIR onnxruntime_cxx_api.h HINTS ${_ort_hints}
      PATH_SUFFIXES include include/onnxruntime NO_DEFAULT_PATH)
    find_library(AJAR_ORT_LIBRARY NAMES onnxruntime libonnxruntime.so.1 HINTS ${_ort_hints}
      PATH_SUFFIXES lib lib64 NO_DEFAULT_PATH)
    if(AJAR_ORT_INCLUDE_DIR AND AJAR_ORT_LIBRARY)
      get_filename_component(AJAR_ORT_LIBRARY_FILE ${AJAR_ORT_LIBRARY} REALPATH)
      set(AJAR_HAVE_ONNXRUNTIME ON)
      message(STATUS "ajar: ONNX Runtime from ${AJAR_ORT_LIBRARY} (headers ${AJAR_ORT_INCLUDE_DIR})")
    else()
      message(STATUS "ajar: ONNX Runtime not found (scripts/install-onnxruntime fetches it); "
                     "the detector has the OpenCV dnn engine only")
    endif()
  endif()
endif()

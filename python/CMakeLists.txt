# Python bindings (issue 35): the extension ajar._ajar (pybind11, Debian pybind11-dev) and the
# package around it, laid out in the build tree as <build>/python/ajar/ so that
#   PYTHONPATH=<build>/python /usr/bin/python3 -c "import ajar"
# works without installing; `cmake --install` puts the package in AJAR_PYTHON_INSTALL_DIR.
# Python3 and pybind11 are found by the top-level CMakeLists.txt.

pybind11_add_module(ajar_python MODULE ajar_module.cpp)
target_link_libraries(ajar_python PRIVATE ajar::ajar)
target_compile_options(ajar_python PRIVATE -Wall -Wextra)
set(_pkg ${PROJECT_BINARY_DIR}/python/ajar)
set_target_properties(ajar_python PROPERTIES OUTPUT_NAME _ajar LIBRARY_OUTPUT_DIRECTORY ${_pkg})
# The pure-Python part of the package, copied beside the extension at build time.
add_custom_command(TARGET ajar_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/ajar/__init__.py ${_pkg}/__init__.py)

# Debian's interpreter looks in /usr/lib/python3/dist-packages (prefix /usr) and in
# <prefix>/lib/python3.X/dist-packages (e.g. /usr/local); other prefixes need PYTHONPATH.
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(_py_default lib/python3/dist-packages)
else()
  set(_py_default lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages)
endif()
set(AJAR_PYTHON_INSTALL_DIR ${_py_default} CACHE STRING "Where `cmake --install` puts the ajar Python package (relative to the prefix)")
# The installed extension finds the installed libajar_*.so relative to itself.
file(RELATIVE_PATH _rel /${AJAR_PYTHON_INSTALL_DIR}/ajar /${CMAKE_INSTALL_LIBDIR})
set_target_properties(ajar_python PROPERTIES INSTALL_RPATH "$ORIGIN/${_rel}")
install(TARGETS ajar_python LIBRARY DESTINATION ${AJAR_PYTHON_INSTALL_DIR}/ajar COMPONENT python)
install(FILES ajar/__init__.py DESTINATION ${AJAR_PYTHON_INSTALL_DIR}/ajar COMPONENT python)
set(AJAR_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python PARENT_SCOPE)

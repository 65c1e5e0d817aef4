# A tiny user project: find_package(ajar) + target_link_libraries(x ajar::ajar).
cmake_minimum_required(VERSION 3.25)
project(ajar_consumer LANGUAGES C CXX)
find_package(ajar REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE ajar::ajar)

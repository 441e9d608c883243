# A separate project that uses an installed iloc, as another C++ tool would.
cmake_minimum_required(VERSION 3.16)
project(iloc_consumer LANGUAGES CXX)
find_package(iloc 0.2 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE iloc::all)
add_executable(build_map_example build_map_example.cc)
target_link_libraries(build_map_example PRIVATE iloc::solvers)

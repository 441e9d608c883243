cmake_minimum_required(VERSION 3.16)
project(iloc VERSION 0.1.0 LANGUAGES CXX)

# Release unless asked otherwise.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(ILOC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ILOC_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(ILOC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ILOC_FUZZ "Build only the core library and the libFuzzer targets (clang; make fuzz)" OFF)
if(ILOC_SANITIZE OR ILOC_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  # Eigen allocates by hand under ASan (it then stores the offset before each
  # block), the uninstrumented system Ceres with malloc: an Eigen matrix made
  # by Ceres and freed here would be a false heap overflow. Keep the ABI.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Ceres 2.1 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(glog REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

# Warnings for our own targets only.
function(iloc_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()

# The shared recordings live beside the project (never in it). The tests
# extract their zip archives into the build tree on first use
# (tests/test_util.h SharedZip), so a ../shared that appears after
# configuring is picked up.
get_filename_component(ILOC_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(ILOC_EXTRACTED_DIR "${CMAKE_BINARY_DIR}/shared_extracted")

if(ILOC_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
  add_subdirectory(lib)
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(lib)
add_subdirectory(factors)
add_subdirectory(solvers)
add_subdirectory(tools)

if(ILOC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ILOC_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()

# Package export: find_package(iloc) + iloc::core / iloc::factors / iloc::solvers.
install(EXPORT ilocTargets
        NAMESPACE iloc::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/iloc)
configure_package_config_file(
  ${CMAKE_CURRENT_SOURCE_DIR}/ilocConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ilocConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/iloc)
write_basic_package_version_file(
  ${CMAKE_CURRENT_BINARY_DIR}/ilocConfigVersion.cmake
  VERSION ${PROJECT_VERSION}
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ilocConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/ilocConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/iloc)

cmake_minimum_required(VERSION 3.16)
project(iloc VERSION 0.2.0 LANGUAGES CXX)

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

# The BLAS of CHOLMOD's dense kernels (Ceres's sparse Cholesky spends most of
# its time there). Debian's Ceres links ATLAS's libf77blas, built for a
# generic CPU, and CHOLMOD's dgemm_/dsyrk_ bind to whichever BLAS the
# executable loads first; OpenBLAS, linked first here, made the solve 1.5x
# faster at 0.3M residuals and 1.2x at 1M (after SerialOpenMp), for the
# same answer (docs/offline-solver.md). The build's only: an installed
# iloc's consumers link their own BLAS.
find_library(ILOC_OPENBLAS_LIBRARY NAMES openblas)
add_library(iloc_blas INTERFACE)
set_target_properties(iloc_blas PROPERTIES EXPORT_NAME blas)
if(ILOC_OPENBLAS_LIBRARY)
  target_link_options(iloc_blas INTERFACE
    "$<BUILD_INTERFACE:SHELL:-Wl,--push-state,--no-as-needed ${ILOC_OPENBLAS_LIBRARY} -Wl,--pop-state>")
  message(STATUS "BLAS for CHOLMOD: ${ILOC_OPENBLAS_LIBRARY}")
else()
  message(STATUS "OpenBLAS not found (Debian: libopenblas-dev): CHOLMOD keeps the BLAS "
                 "that Ceres links, 1.2-1.5x slower on large maps")
endif()
install(TARGETS iloc_blas EXPORT ilocTargets)

# Warnings for our own targets only.
function(iloc_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()

# iloc_module(NAME SOURCES ... [DEPS iloc::x ...] [PRIVATE_DEPS ...]
#             [INCLUDE_DIR dir]): one module of the library (docs/modules.md)
# as the static library iloc::NAME, its public headers under INCLUDE_DIR
# (default: lib/include). Its dependencies are declared here and nowhere
# else, and the build holds the module to them: the module's objects are
# also linked alone into a shared library with --no-undefined against
# DEPS and PRIVATE_DEPS only (iloc_NAME_link_check), so a call into a
# module it does not declare fails the build, and the test
# module_dependencies fails on an #include of one.
function(iloc_module name)
  cmake_parse_arguments(M "" "INCLUDE_DIR" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT M_INCLUDE_DIR)
    set(M_INCLUDE_DIR ${PROJECT_SOURCE_DIR}/lib/include)
  endif()
  # For the test module_dependencies: NAME=its iloc modules.
  set(iloc_deps "")
  foreach(dep IN LISTS M_DEPS M_PRIVATE_DEPS)
    if(dep MATCHES "^iloc::(.+)$")
      list(APPEND iloc_deps ${CMAKE_MATCH_1})
    endif()
  endforeach()
  string(REPLACE ";" "," iloc_deps "${iloc_deps}")
  set_property(GLOBAL APPEND PROPERTY ILOC_MODULE_DEPS "${name}=${iloc_deps}")
  add_library(iloc_${name}_objects OBJECT ${M_SOURCES})
  target_compile_features(iloc_${name}_objects PUBLIC cxx_std_17)
  target_include_directories(iloc_${name}_objects
    PUBLIC $<BUILD_INTERFACE:${M_INCLUDE_DIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/lib/src)
  target_link_libraries(iloc_${name}_objects PUBLIC ${M_DEPS} PRIVATE ${M_PRIVATE_DEPS})
  iloc_warnings(iloc_${name}_objects)
  add_library(iloc_${name} STATIC $<TARGET_OBJECTS:iloc_${name}_objects>)
  add_library(iloc::${name} ALIAS iloc_${name})
  set_target_properties(iloc_${name} PROPERTIES EXPORT_NAME ${name})
  target_compile_features(iloc_${name} PUBLIC cxx_std_17)
  target_include_directories(iloc_${name} PUBLIC
    $<BUILD_INTERFACE:${M_INCLUDE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(iloc_${name} PUBLIC ${M_DEPS} PRIVATE ${M_PRIVATE_DEPS})
  install(TARGETS iloc_${name} EXPORT ilocTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  # Sanitizer and fuzzer objects need their runtimes, which only an
  # executable links: no link check there.
  if(NOT ILOC_SANITIZE AND NOT ILOC_FUZZ)
    add_library(iloc_${name}_link_check SHARED $<TARGET_OBJECTS:iloc_${name}_objects>)
    target_link_libraries(iloc_${name}_link_check PRIVATE ${M_DEPS} ${M_PRIVATE_DEPS})
    target_link_options(iloc_${name}_link_check PRIVATE -Wl,--no-undefined)
  endif()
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
# Every module (iloc/iloc.h includes every public header).
add_library(iloc_all INTERFACE)
add_library(iloc::all ALIAS iloc_all)
set_target_properties(iloc_all PROPERTIES EXPORT_NAME all)
target_link_libraries(iloc_all INTERFACE iloc::solvers iloc::sim)
install(TARGETS iloc_all EXPORT ilocTargets)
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

# Package export: find_package(iloc) + iloc::<module> (docs/modules.md); iloc::solvers
# brings every module.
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
  # 0.x: a minor release may break the API (0.2 split the library into modules).
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ilocConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/ilocConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/iloc)

# Benchmarks (Google Benchmark). Run with `make bench`; figures go in notes.
add_executable(session_io_bench session_io_bench.cc)
target_link_libraries(session_io_bench PRIVATE iloc::io iloc::sim benchmark::benchmark)
target_compile_definitions(session_io_bench PRIVATE
  ILOC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
iloc_warnings(session_io_bench)
# simdjson (Debian: libsimdjson-dev) only for the measurement of what a reader
# on it could reach (issue 20); the reader itself does not use it.
find_package(simdjson QUIET)
if(simdjson_FOUND)
  target_link_libraries(session_io_bench PRIVATE simdjson::simdjson)
  target_compile_definitions(session_io_bench PRIVATE ILOC_BENCH_SIMDJSON)
endif()

add_executable(step_counter_cv step_counter_cv.cc)
target_link_libraries(step_counter_cv PRIVATE iloc::io iloc::motion)
target_compile_definitions(step_counter_cv PRIVATE
  ILOC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
iloc_warnings(step_counter_cv)

add_executable(motion_bench motion_bench.cc)
target_link_libraries(motion_bench PRIVATE iloc::motion iloc::sim benchmark::benchmark)
iloc_warnings(motion_bench)

add_executable(filters_bench filters_bench.cc)
target_link_libraries(filters_bench PRIVATE iloc::filters benchmark::benchmark)
iloc_warnings(filters_bench)

add_executable(map_builder_scale map_builder_scale.cc)
target_link_libraries(map_builder_scale PRIVATE iloc::solvers iloc::sim)
iloc_warnings(map_builder_scale)

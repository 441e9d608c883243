# Benchmarks (Google Benchmark). Run with `make bench`; figures go in notes.
add_executable(session_io_bench session_io_bench.cc)
target_link_libraries(session_io_bench PRIVATE iloc::core benchmark::benchmark)
target_compile_definitions(session_io_bench PRIVATE
  ILOC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
iloc_warnings(session_io_bench)

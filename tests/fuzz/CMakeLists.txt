# libFuzzer targets (configure with -DILOC_FUZZ=ON and clang; `make fuzz`).
foreach(name session_fuzz file_readers_fuzz)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE iloc::io)
  # The session reader's internal header (its fast path).
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/io)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()

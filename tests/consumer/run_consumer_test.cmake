# Installs the build tree into a temporary prefix, configures and builds the
# consumer project against it, and runs the consumer.
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()
run(${CMAKE_COMMAND} --install ${ILOC_BUILD_DIR} --prefix ${WORK_DIR}/prefix)
run(${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${WORK_DIR}/build
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix)
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run(${WORK_DIR}/build/consumer ${WORK_DIR})
message(STATUS "${last_output}")
if(NOT last_output MATCHES "consumer: ok")
  message(FATAL_ERROR "consumer did not report ok: ${last_output}")
endif()
run(${WORK_DIR}/build/build_map_example ${DATA_DIR})
message(STATUS "${last_output}")
if(NOT last_output MATCHES "build_map_example: ok")
  message(FATAL_ERROR "build_map_example did not report ok: ${last_output}")
endif()
# The command and the library on the same files: a map of the folder, then
# one session refined by `iloc refine` and by RefineSession.
# The installed command: what a user of the package runs.
set(ILOC_BINARY ${WORK_DIR}/prefix/bin/iloc)
run(${ILOC_BINARY} build-map --input ${DATA_DIR} --out ${WORK_DIR}/map --quiet)
file(GLOB sessions ${DATA_DIR}/*.session.jsonl)
list(SORT sessions)
list(GET sessions 0 session)
run(${ILOC_BINARY} refine --input ${session} --map ${WORK_DIR}/map/map.json
    --out ${WORK_DIR}/cli.csv --quiet)
run(${WORK_DIR}/build/refine_example ${WORK_DIR}/map/map.json ${session} ${WORK_DIR}/cli.csv
    ${WORK_DIR}/lib.csv)
message(STATUS "${last_output}")
if(NOT last_output MATCHES "refine_example: ok")
  message(FATAL_ERROR "refine_example did not report ok: ${last_output}")
endif()
file(REMOVE_RECURSE ${WORK_DIR})

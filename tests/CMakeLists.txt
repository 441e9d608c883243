find_package(GTest REQUIRED)
include(GoogleTest)

# iloc_add_test(name SOURCES a.cc ... LIBS iloc::core ...)
function(iloc_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    ILOC_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    ILOC_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    ILOC_EXTRACTED_DIR="${ILOC_EXTRACTED_DIR}"
    ILOC_CMAKE_COMMAND="${CMAKE_COMMAND}"
    ILOC_BINARY="$<TARGET_FILE:iloc>")
  iloc_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endfunction()

iloc_add_test(core_test
  SOURCES core/angles_test.cc core/time_test.cc
  LIBS iloc::core)
iloc_add_test(io_test
  SOURCES io/session_io_test.cc io/ilc_reader_test.cc io/ground_truth_io_test.cc
          io/atomic_file_test.cc io/floor_plan_test.cc
  LIBS iloc::io nlohmann_json::nlohmann_json)
iloc_add_test(sim_test
  SOURCES sim/simulator_test.cc
  LIBS iloc::sim iloc::io)
iloc_add_test(factors_test
  SOURCES factors/position_prior_factor_test.cc factors/rssi_factor_test.cc
          factors/range_factor_test.cc factors/odometry_factor_test.cc
          factors/interpolated_position_factor_test.cc factors/prior_factors_test.cc
          factors/whitening_test.cc factors/walkable_factor_test.cc solvers/solver_options_test.cc
  LIBS iloc::solvers)
iloc_add_test(tools_test
  SOURCES tools/cli_test.cc tools/report_test.cc tools/output_lock_test.cc
          ${PROJECT_SOURCE_DIR}/tools/output_lock.cc
  LIBS iloc_report iloc::solvers iloc::sim nlohmann_json::nlohmann_json)
add_dependencies(tools_test iloc)

# The build-map report in a real browser (headless Chromium).
add_test(NAME report_renders_in_chromium
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tools/report_render_test.sh $<TARGET_FILE:iloc>
    ${PROJECT_SOURCE_DIR}/data/corridor ${CMAKE_CURRENT_BINARY_DIR}/report_render_work
    ${ILOC_SHARED_DATA_DIR})
set_tests_properties(report_renders_in_chromium PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

# `iloc plan` as Slurm job arrays on a one-node cluster started on localhost
# (munged, slurmctld, slurmd; docs/scaling-out.md): the same bytes as a
# serial run. Skipped when Slurm or MUNGE is not installed.
add_test(NAME plan_runs_as_slurm_job_array
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/cluster/slurm_array_test.sh $<TARGET_FILE:iloc>
    ${PROJECT_SOURCE_DIR})
set_tests_properties(plan_runs_as_slurm_job_array PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS cluster)

# Each module includes only the modules it declares (iloc_module's DEPS),
# and iloc/iloc.h includes every public header (docs/modules.md).
get_property(iloc_module_deps GLOBAL PROPERTY ILOC_MODULE_DEPS)
add_test(NAME module_dependencies
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    "-DMODULE_DEPS=${iloc_module_deps}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/modules/check_module_includes.cmake)

# A separate project links the installed package (find_package(iloc)).
add_test(NAME consumer_build_against_install
  COMMAND ${CMAKE_COMMAND}
    -DILOC_BUILD_DIR=${PROJECT_BINARY_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
    -DDATA_DIR=${PROJECT_SOURCE_DIR}/data/corridor
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
set_tests_properties(consumer_build_against_install PROPERTIES TIMEOUT 600)

iloc_add_test(motion_test
  SOURCES motion/step_detector_test.cc motion/orientation_test.cc motion/pdr_test.cc
          motion/oxford_reader_test.cc motion/motion_real_data_test.cc
  LIBS iloc::motion iloc::io iloc::sim)

iloc_add_test(radio_test
  SOURCES radio/radio_test.cc radio/wifi_datasets_test.cc radio/radio_real_data_test.cc
  LIBS iloc::solvers)
iloc_add_test(radio_solvers_test
  SOURCES radio/radio_solvers_test.cc
  LIBS iloc::solvers)

iloc_add_test(filters_test
  SOURCES filters/filters_test.cc
  LIBS iloc::filters iloc::io)

iloc_add_test(map_builder_test
  SOURCES solvers/map_builder_test.cc
  LIBS iloc::solvers iloc::sim nlohmann_json::nlohmann_json)
iloc_add_test(refine_test
  SOURCES solvers/refine_test.cc
  LIBS iloc::solvers)
iloc_add_test(session_tracker_test
  SOURCES solvers/session_tracker_test.cc
  LIBS iloc::solvers)

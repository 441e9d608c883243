# The report (SVG figures and the HTML page), also used by the tests.
add_library(iloc_report STATIC svg.cc report.cc report_index.cc)
target_include_directories(iloc_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(iloc_report PUBLIC iloc::solvers iloc::sim nlohmann_json::nlohmann_json)
iloc_warnings(iloc_report)

add_executable(iloc
  main.cc
  args.cc
  common.cc
  output_lock.cc
  radio_common.cc
  cmd_import.cc
  cmd_fit_pathloss.cc
  cmd_info.cc
  cmd_locate.cc
  cmd_pdr.cc
  cmd_simulate.cc
  cmd_steps.cc
  cmd_track.cc
  cmd_validate.cc
  cmd_build_map.cc
  cmd_plan.cc
  cmd_report.cc
  map_outputs.cc
  scoring.cc)
target_link_libraries(iloc PRIVATE iloc_report iloc::solvers iloc::sim glog::glog
  nlohmann_json::nlohmann_json)
iloc_warnings(iloc)
install(TARGETS iloc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

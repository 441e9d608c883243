add_executable(iloc
  main.cc
  args.cc
  common.cc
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
  map_outputs.cc
  scoring.cc)
target_link_libraries(iloc PRIVATE iloc::solvers iloc::core glog::glog
  nlohmann_json::nlohmann_json)
iloc_warnings(iloc)
install(TARGETS iloc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_library(iloc_core
  src/atomic_file.cc
  src/ekf.cc
  src/ground_truth_io.cc
  src/landmark_init.cc
  src/range_slam.cc
  src/particle_map_matcher.cc
  src/ilc_reader.cc
  src/file_walk.cc
  src/orientation.cc
  src/map_io.cc
  src/floor_plan.cc
  src/radio_map_io.cc
  src/oxford_reader.cc
  src/path_loss_fit.cc
  src/pdr.cc
  src/plaza_reader.cc
  src/radio_dataset.cc
  src/radio_evaluation.cc
  src/radio_map.cc
  src/locators.cc
  src/wifi_datasets.cc
  src/step_detector.cc
  src/scenarios.cc
  src/session.cc
  src/session_fast_parse.cc
  src/session_io.cc
  src/session_rules.cc
  src/simulator.cc
  src/version.cc)
add_library(iloc::core ALIAS iloc_core)
set_target_properties(iloc_core PROPERTIES EXPORT_NAME core)
target_compile_features(iloc_core PUBLIC cxx_std_17)
target_include_directories(iloc_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(iloc_core PRIVATE
  ILOC_VERSION_STRING="${PROJECT_VERSION}")
target_link_libraries(iloc_core
  PUBLIC Eigen3::Eigen
  PRIVATE glog::glog nlohmann_json::nlohmann_json)
iloc_warnings(iloc_core)

install(TARGETS iloc_core EXPORT ilocTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

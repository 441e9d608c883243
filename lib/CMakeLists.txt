# The library's modules (docs/modules.md), each with the modules it may use.
# The sources of module M are src/M/, its headers include/iloc/M/.
iloc_module(core
  SOURCES src/core/scoring.cc src/core/session.cc src/core/version.cc src/core/walkable_grid.cc
  DEPS Eigen3::Eigen)
target_compile_definitions(iloc_core_objects PRIVATE ILOC_VERSION_STRING="${PROJECT_VERSION}")

iloc_module(radio
  SOURCES src/radio/locators.cc src/radio/path_loss_fit.cc src/radio/radio_dataset.cc
          src/radio/radio_evaluation.cc src/radio/radio_map.cc
  DEPS iloc::core)

iloc_module(motion
  SOURCES src/motion/orientation.cc src/motion/pdr.cc src/motion/step_detector.cc
  DEPS iloc::core)

iloc_module(io
  SOURCES src/io/csv.cc src/io/atomic_file.cc src/io/file_walk.cc src/io/floor_plan.cc
          src/io/ground_truth_io.cc src/io/ilc_reader.cc src/io/map_io.cc
          src/io/oxford_reader.cc src/io/plaza_reader.cc src/io/radio_map_io.cc
          src/io/session_fast_parse.cc src/io/session_io.cc src/io/session_rules.cc
          src/io/wifi_datasets.cc
  DEPS iloc::core iloc::radio
  PRIVATE_DEPS glog::glog nlohmann_json::nlohmann_json)

iloc_module(filters
  SOURCES src/filters/ekf.cc src/filters/landmark_init.cc src/filters/particle_map_matcher.cc
          src/filters/range_slam.cc src/filters/slam_map.cc
  DEPS iloc::core)

iloc_module(sim
  SOURCES src/sim/scenarios.cc src/sim/simulator.cc
  DEPS iloc::core iloc::radio)

install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# The offline solver and what it builds on: every library module and the
# factors (docs/modules.md).
iloc_module(solvers
  INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/include
  SOURCES src/path_loss_fit_ls.cc src/radio_locators.cc src/robust_lateration.cc
          src/solver_options.cc src/map_builder.cc src/map_builder_problem.cc
          src/map_builder_solve.cc src/map_builder_results.cc src/map_builder_reseed.cc src/global_start.cc src/refine.cc
          src/build_outputs.cc src/track_builder.cc src/session_tracker.cc src/seeded_ekf_choice.cc src/fingerprint_table.cc
          src/map_changes.cc
  DEPS iloc::core iloc::radio iloc::motion iloc::io iloc::filters iloc::factors Ceres::ceres iloc_blas
  PRIVATE_DEPS nlohmann_json::nlohmann_json Threads::Threads)

install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

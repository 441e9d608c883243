add_library(iloc_solvers
  src/path_loss_fit_ls.cc
  src/radio_locators.cc
  src/robust_lateration.cc
  src/solver_options.cc
  src/map_builder.cc
  src/global_start.cc
  src/refine.cc
  src/track_builder.cc
  src/fingerprint_table.cc
  src/map_changes.cc)
add_library(iloc::solvers ALIAS iloc_solvers)
set_target_properties(iloc_solvers PROPERTIES EXPORT_NAME solvers)
target_compile_features(iloc_solvers PUBLIC cxx_std_17)
target_include_directories(iloc_solvers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(iloc_solvers PUBLIC iloc::core iloc::factors Ceres::ceres
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
iloc_warnings(iloc_solvers)

install(TARGETS iloc_solvers EXPORT ilocTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# Header-only Ceres cost functors (one header per factor).
add_library(iloc_factors INTERFACE)
add_library(iloc::factors ALIAS iloc_factors)
set_target_properties(iloc_factors PROPERTIES EXPORT_NAME factors)
target_include_directories(iloc_factors INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The modules it uses, once: for the link and for the test module_dependencies.
set(factors_modules core radio)
list(TRANSFORM factors_modules PREPEND "iloc::" OUTPUT_VARIABLE factors_targets)
target_link_libraries(iloc_factors INTERFACE ${factors_targets} Ceres::ceres)
string(REPLACE ";" "," factors_modules "${factors_modules}")
set_property(GLOBAL APPEND PROPERTY ILOC_MODULE_DEPS "factors=${factors_modules}")

install(TARGETS iloc_factors EXPORT ilocTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# Command-line programs.
add_executable(insat-inspect insat_inspect.cc)
target_link_libraries(insat-inspect PRIVATE insat_core insat_workers fmt::fmt CLI11::CLI11)
add_executable(insat-plan insat_plan.cc)
target_link_libraries(insat-plan PRIVATE insat_core insat_workers fmt::fmt CLI11::CLI11)

# Benchmark programs (not tests): run through scripts/bench-*.
add_executable(insat-bench-dynamics bench_dynamics.cc)
target_link_libraries(insat-bench-dynamics PRIVATE insat_core fmt::fmt CLI11::CLI11)
add_executable(insat-bench-trajopt bench_trajopt.cc)
target_link_libraries(insat-bench-trajopt PRIVATE insat_core fmt::fmt CLI11::CLI11)
add_executable(insat-scvx-probe scvx_probe.cc)
target_link_libraries(insat-scvx-probe PRIVATE insat_core fmt::fmt CLI11::CLI11)

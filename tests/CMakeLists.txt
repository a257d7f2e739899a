include(Catch)

add_library(insat_test_main OBJECT test_main.cc)
target_link_libraries(insat_test_main PUBLIC Catch2::Catch2)

# One executable per component, as core/foo.cc ↔ tests/foo_test.cc.
function(insat_add_test name)
  add_executable(${name} ${name}.cc $<TARGET_OBJECTS:insat_test_main>)
  target_link_libraries(${name} PRIVATE insat_core insat_workers Catch2::Catch2 fmt::fmt)
  target_compile_definitions(${name} PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(${name} TEST_PREFIX "${name}:")
endfunction()

insat_add_test(mujoco_support_test)
insat_add_test(virtual_contact_model_test)
insat_add_test(scenario_test)
insat_add_test(contact_dynamics_test)
insat_add_test(static_torque_test)
insat_add_test(linearization_test)
insat_add_test(scvx_optimizer_test)
insat_add_test(interior_point_qp_solver_test)
add_subdirectory(bench)
insat_add_test(insat_planner_test)

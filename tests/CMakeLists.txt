include(Catch)

add_library(insat_test_main OBJECT test_main.cc)
target_link_libraries(insat_test_main PUBLIC Catch2::Catch2)

# One executable per component, as core/DIR/foo.cc ↔ tests/DIR/foo_test.cc (insat_add_test(DIR/foo_test));
# the end-to-end tests of the programs stay in tests/.
function(insat_add_test path)
  get_filename_component(name ${path} NAME)
  add_executable(${name} ${path}.cc $<TARGET_OBJECTS:insat_test_main>)
  target_link_libraries(${name} PRIVATE insat_core insat_workers Catch2::Catch2 fmt::fmt)
  target_compile_definitions(${name} PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(${name} TEST_PREFIX "${name}:")
endfunction()

insat_add_test(dynamics/mujoco_support_test)
insat_add_test(dynamics/virtual_contact_model_test)
insat_add_test(dynamics/scenario_test)
insat_add_test(dynamics/contact_dynamics_test)
insat_add_test(dynamics/surface_contacts_test)
insat_add_test(dynamics/static_torque_test)
insat_add_test(search/bracing_refinement_test)
insat_add_test(dynamics/linearization_test)
insat_add_test(optimization/scvx_optimizer_test)
insat_add_test(optimization/inverse_dynamics_optimizer_test)
insat_add_test(qp/interior_point_qp_solver_test)
add_subdirectory(bench)
insat_add_test(search/insat_planner_test)
insat_add_test(plan/robustness_test)
insat_add_test(settings/planner_settings_test)

# The planner issue's proof, end to end through the insat-plan command (about 5 minutes on 2 cores;
# scheduled first with a high COST so that the rest of the suite runs beside it).
add_executable(insat_plan_test insat_plan_test.cc $<TARGET_OBJECTS:insat_test_main>)
target_link_libraries(insat_plan_test PRIVATE insat_core Catch2::Catch2 fmt::fmt)
target_include_directories(insat_plan_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(insat_plan_test PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" INSAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(insat_plan_test insat-plan)
catch_discover_tests(insat_plan_test TEST_PREFIX "insat_plan_test:" PROPERTIES TIMEOUT 1500 COST 10000)
# hyper9_tube_step solved with 2 threads (about a minute on 2 cores; scheduled early, like insat_plan_test).
add_executable(static_rrt_test search/static_rrt_test.cc $<TARGET_OBJECTS:insat_test_main>)
target_link_libraries(static_rrt_test PRIVATE insat_core insat_workers Catch2::Catch2 fmt::fmt)
target_compile_definitions(static_rrt_test PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(static_rrt_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
catch_discover_tests(static_rrt_test TEST_PREFIX "static_rrt_test:" PROPERTIES TIMEOUT 1200 COST 5000)
insat_add_test(robot_bridge_test)
target_link_libraries(robot_bridge_test PRIVATE insat_robot)

# Integration tests of the planning service: real processes over loopback LCM.
insat_add_test(service_test)
find_package(SQLite3 REQUIRED)
target_link_libraries(service_test PRIVATE insat_task_client SQLite::SQLite3)
target_compile_definitions(service_test PRIVATE INSAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(service_test insat-server insat-client insat-bridge)
target_link_libraries(robot_bridge_test PRIVATE insat_lcmtypes insat_service nlohmann_json::nlohmann_json)
target_compile_definitions(robot_bridge_test PRIVATE INSAT_BRIDGE_EXE="$<TARGET_FILE:insat-bridge>"
  INSAT_CLIENT_EXE="$<TARGET_FILE:insat-client>" INSAT_PLAN_EXE="$<TARGET_FILE:insat-plan>")
add_dependencies(robot_bridge_test insat-bridge insat-client insat-plan)
# server/messages: plan.json ⇄ plan_t.
insat_add_test(messages_test)
target_link_libraries(messages_test PRIVATE insat_service)

# The Java types jar, checked by decoding the recorded session in Java too (what lcm-spy does).
set(_decoder_dir ${CMAKE_CURRENT_BINARY_DIR}/java)
add_custom_command(
  OUTPUT ${_decoder_dir}/DecodeLcmLog.class
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_decoder_dir}
  COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -cp ${LCM_JAR} -d ${_decoder_dir} ${CMAKE_CURRENT_SOURCE_DIR}/java/DecodeLcmLog.java
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/java/DecodeLcmLog.java
  COMMENT "javac DecodeLcmLog (tests)")
add_custom_target(insat_java_log_decoder DEPENDS ${_decoder_dir}/DecodeLcmLog.class)
add_dependencies(service_test insat_java_log_decoder insat_lcmtypes_java)
target_compile_definitions(service_test PRIVATE INSAT_JAVA="${Java_JAVA_EXECUTABLE}"
  INSAT_JAVA_CLASSPATH="${LCM_JAR}:${INSAT_LCMTYPES_JAR}:${_decoder_dir}")

# The paper's baseline: RRT-Connect (OMPL) + direct collocation (Ipopt).
insat_add_test(baseline/baseline_planner_test)

# insat-render through its command line (offscreen EGL rendering; a few seconds).
insat_add_test(render_test)
target_link_libraries(render_test PRIVATE PNG::PNG)
target_compile_definitions(render_test PRIVATE INSAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(render_test insat-render)

# scripts/trr and scripts/fig8 (the paper's TRR and Fig. 8) on a real baseline plan.
add_test(NAME evaluation_scripts_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/evaluation_scripts_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(evaluation_scripts_test PROPERTIES TIMEOUT 300)

# insat-inspect --configuration: the lattice's static check of given configurations, and bad input.
# hyper9_tube_step: a free-space configuration near joint2's limit (a node with the whole limit,
# not within the planner's 0.95 headroom), and the goal with joint2 0.2 rad lower, whose tip goes
# through the tube floor into the ground.
add_test(NAME insat_inspect_configuration
         COMMAND insat-inspect ${PROJECT_SOURCE_DIR}/configs/scenarios/hyper9_tube_step.xml
                 --configuration "0.5 0.8 0 0 -0.6 0.2 1.2 -0.4 0"
                 --configuration "0 1.7707963 0 0 -0.4201563 0.4201563 0.8226282 -0.8226282 0")
set_tests_properties(insat_inspect_configuration PROPERTIES
                     PASS_REGULAR_EXPRESSION "not a node: static torque limit: gravity torque of joint2 is 0\\.976x its limit \\(nodes hold within 0\\.95x\\)[^\n]*\n.*not a node: collision: wrist_3_geom penetrates ground")
add_test(NAME insat_inspect_configuration_whole_limit
         COMMAND insat-inspect ${PROJECT_SOURCE_DIR}/configs/scenarios/hyper9_tube_step.xml --torque-headroom 1
                 --configuration "0.5 0.8 0 0 -0.6 0.2 1.2 -0.4 0")
set_tests_properties(insat_inspect_configuration_whole_limit PROPERTIES
                     PASS_REGULAR_EXPRESSION "valid lattice node, in free space; static torque 0\\.976")
add_test(NAME insat_inspect_configuration_rejects_bad_input
         COMMAND insat-inspect ${PROJECT_SOURCE_DIR}/configs/scenarios/hyper9_tube_step.xml --configuration "0 1 x")
set_tests_properties(insat_inspect_configuration_rejects_bad_input PROPERTIES
                     PASS_REGULAR_EXPRESSION "'x' is not a finite number")

# docs/settings.md holds the table `insat-plan --list-settings` prints (the one settings table).
add_test(NAME settings_doc_current
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_settings_doc.sh $<TARGET_FILE:insat-plan> ${PROJECT_SOURCE_DIR}/docs/settings.md)

# core/'s folders are layers: every include runs down (docs/ARCHITECTURE.md, "core/ components").
add_test(NAME core_layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_core_layers.sh ${PROJECT_SOURCE_DIR})

# Fuzz targets (tests/fuzz, issue 19 §2) replayed on their seed corpora and on every input that once
# crashed one (tests/fuzz/regressions/TARGET): each target's LLVMFuzzerTestOneInput under a plain main
# (tests/fuzz/replay_main.cc), so the normal build and CI run them without clang. insat-fuzz-seeds
# writes the seed corpora (scripts/fuzz --seeds).
add_executable(insat-fuzz-seeds fuzz/make_seeds.cc)
target_link_libraries(insat-fuzz-seeds PRIVATE insat_service)
target_compile_definitions(insat-fuzz-seeds PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set(_fuzz_libraries task_t:insat_service service_messages:insat_service bridge_plan:insat_bridge_plan
    scenario_xml:insat_core plan_json:insat_service render_plan:insat_render_plan settings_json:insat_core)
foreach(entry IN LISTS _fuzz_libraries)
  string(REPLACE ":" ";" entry "${entry}")
  list(GET entry 0 target)
  list(GET entry 1 library)
  add_executable(fuzz_replay_${target} fuzz/fuzz_${target}.cc fuzz/replay_main.cc)
  target_link_libraries(fuzz_replay_${target} PRIVATE ${library})
  target_compile_definitions(fuzz_replay_${target} PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(fuzz_replay_${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME fuzz_replay:${target}
           COMMAND fuzz_replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${target}
                   ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions/${target})
endforeach()
target_link_libraries(fuzz_replay_bridge_plan PRIVATE insat_service)  # DecodeMessage, as insat-bridge

# Issue 20: cmake --install into a temporary prefix; the installed headers, programs and scenarios;
# examples/downstream built with find_package(insat) against it, planning the ledge's last phase.
add_test(NAME install_downstream
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(install_downstream PROPERTIES TIMEOUT 1200 COST 8000)
# lcm-spy decoding a live session under Xvfb, with a screenshot (docs/messages.md, "lcm-spy").
add_test(NAME lcm_spy_live COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/lcm_spy_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(lcm_spy_live PROPERTIES TIMEOUT 120)

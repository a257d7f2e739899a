# libFuzzer targets (issue 19 §2): each runs one input channel through the code the server, the
# bridge or a command runs on it. Built by scripts/fuzz (clang, -fsanitize=fuzzer-no-link on every
# library, ASan + UBSan); seeds in corpus/TARGET, crashes found become tests in tests/fuzz_regression_test.cc.
set(INSAT_FUZZ_TARGETS task_t service_messages bridge_plan scenario_xml plan_json render_plan settings_json)
foreach(target IN LISTS INSAT_FUZZ_TARGETS)
  add_executable(fuzz_${target} fuzz_${target}.cc)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_${target} PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(fuzz_${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
endforeach()
target_link_libraries(fuzz_task_t PRIVATE insat_service)
target_link_libraries(fuzz_service_messages PRIVATE insat_service)
target_link_libraries(fuzz_bridge_plan PRIVATE insat_bridge_plan insat_service)
target_link_libraries(fuzz_scenario_xml PRIVATE insat_core)
target_link_libraries(fuzz_plan_json PRIVATE insat_service)
target_link_libraries(fuzz_render_plan PRIVATE insat_render_plan)
target_link_libraries(fuzz_settings_json PRIVATE insat_core)

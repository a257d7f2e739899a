# Command-line programs.
add_executable(insat-inspect insat_inspect.cc)
target_link_libraries(insat-inspect PRIVATE insat_core insat_workers fmt::fmt CLI11::CLI11)
add_executable(insat-plan insat_plan.cc)
target_link_libraries(insat-plan PRIVATE insat_core insat_workers fmt::fmt CLI11::CLI11)
target_compile_definitions(insat-plan PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The service clients (issue 5): the task client library, insat-client.
add_library(insat_task_client task_client.cc)
target_link_libraries(insat_task_client PUBLIC insat_service)
set_target_properties(insat_task_client PROPERTIES EXPORT_NAME task_client)
# Robot bridge (client/robot/README.md): robot backends behind RobotInterface, insat-bridge over LCM.
add_subdirectory(robot)
add_executable(insat-client insat_client.cc execute_command.cc)
target_link_libraries(insat-client PRIVATE insat_task_client insat_robot CLI11::CLI11)
# The bridge's reading of a received plan_t (PrepareBridgeJob), shared with its fuzz target.
add_library(insat_bridge_plan bridge_plan.cc)
target_link_libraries(insat_bridge_plan PUBLIC insat_robot insat_lcmtypes PRIVATE fmt::fmt)
add_executable(insat-bridge insat_bridge.cc)
target_link_libraries(insat-bridge PRIVATE insat_bridge_plan insat_robot insat_service insat_lcmtypes fmt::fmt CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(insat-bridge PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Film strips of plans (docs/ARCHITECTURE.md, "Rendering"): MuJoCo's offscreen renderer on an
# EGL context without a window system, PNG by libpng.
# insat-render's reading of plan.json (ParsePlan, SelectFrames), shared with its fuzz target.
add_library(insat_render_plan render_plan.cc)
target_link_libraries(insat_render_plan PUBLIC insat_core PRIVATE fmt::fmt nlohmann_json::nlohmann_json)
add_executable(insat-render insat_render.cc)
target_link_libraries(insat-render PRIVATE insat_render_plan insat_core fmt::fmt CLI11::CLI11 nlohmann_json::nlohmann_json OpenGL::EGL PNG::PNG)

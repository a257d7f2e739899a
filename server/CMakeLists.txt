# insat_service: what server and clients share (channel names, message conversions, the task
# client with its resubmission protocol, the service and its journal); insat-server: the long-running planning service.
find_package(SQLite3 REQUIRED)
add_library(insat_service channels.cc messages.cc lcm_subscribe.cc)
target_link_libraries(insat_service PUBLIC insat_core insat_workers insat_lcmtypes fmt::fmt nlohmann_json::nlohmann_json
                      PRIVATE SQLite::SQLite3)
target_include_directories(insat_service PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${INSAT_INSTALL_INCLUDEDIR}>)
set_target_properties(insat_service PROPERTIES EXPORT_NAME service)
target_sources(insat_service PRIVATE planning_service.cc task_journal.cc)

add_executable(insat-server insat_server.cc)
target_link_libraries(insat-server PRIVATE insat_service CLI11::CLI11)
target_compile_definitions(insat-server PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

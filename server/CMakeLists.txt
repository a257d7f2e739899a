# insat_service: what server and clients share (channel names, message conversions, the task
# client with its resubmission protocol); insat-server: the long-running planning service.
add_library(insat_service channels.cc)
target_link_libraries(insat_service PUBLIC insat_core insat_workers insat_lcmtypes fmt::fmt nlohmann_json::nlohmann_json)
target_include_directories(insat_service PUBLIC ${PROJECT_SOURCE_DIR})

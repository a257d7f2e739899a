# insat_workers: the per-worker contexts (and, with the planner, the thread pool).
add_library(insat_workers worker_context.cc)
target_link_libraries(insat_workers PUBLIC insat_core)

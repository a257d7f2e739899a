# insat_workers: the thread pool of multithreaded INSAT (each worker's own model copy, data and
# optimizers are InsatPlanner::Worker's, core/search/insat_planner.cc).
add_library(insat_workers thread_pool.cc)
target_link_libraries(insat_workers PUBLIC insat_core Threads::Threads)
set_target_properties(insat_workers PROPERTIES EXPORT_NAME workers)

# insat_workers: the per-worker contexts and the thread pool of multithreaded INSAT.
add_library(insat_workers worker_context.cc thread_pool.cc)
target_link_libraries(insat_workers PUBLIC insat_core Threads::Threads)

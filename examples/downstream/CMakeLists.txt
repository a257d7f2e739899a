# A program outside the INSAT project that plans with the installed library: find_package(insat).
#   cmake -S examples/downstream -B B -DCMAKE_PREFIX_PATH=PREFIX && cmake --build B && B/plan_ledge_last_phase
# (PREFIX: where `cmake --install build --prefix PREFIX` or the Debian package (/usr) put INSAT.)
cmake_minimum_required(VERSION 3.25)
project(insat_downstream_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(insat 0.1 REQUIRED)

add_executable(plan_ledge_last_phase plan_ledge_last_phase.cc)
target_link_libraries(plan_ledge_last_phase PRIVATE insat::core insat::workers)
# The installed scenarios (insatConfig.cmake's insat_SCENARIO_DIR).
target_compile_definitions(plan_ledge_last_phase PRIVATE INSAT_SCENARIO_DIR="${insat_SCENARIO_DIR}")

# The service's side: a task_t encoded, decoded and checked as insat-server would (insat::service, insat::lcmtypes).
add_executable(check_task check_task.cc)
target_link_libraries(check_task PRIVATE insat::service)
target_compile_definitions(check_task PRIVATE INSAT_SCENARIO_DIR="${insat_SCENARIO_DIR}")

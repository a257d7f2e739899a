# insat_core: the planning library, free of LCM.
add_library(insat_core
  mujoco_support.cc
  scenario.cc
  virtual_contact_model.cc
  contact_dynamics.cc
  static_torque.cc
  bracing_refinement.cc
  linearization.cc
  trajectory.cc
  trajectory_json.cc
  robustness.cc
  trajectory_validator.cc
  trajectory_optimizer.cc
  ipopt_qp_solver.cc
  interior_point_qp_solver.cc
  scvx_optimizer.cc
  lattice.cc
  static_rrt.cc
  insat_planner.cc
  plan_result.cc
  plan_json.cc
  planner_settings.cc
)
target_include_directories(insat_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(insat_core
  PUBLIC mujoco::mujoco Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fmt::fmt PkgConfig::IPOPT)

# The paper's baseline (core/baseline_planner.h): OMPL's RRT-Connect + direct collocation (Ipopt).
target_sources(insat_core PRIVATE collocation.cc baseline_planner.cc)
target_include_directories(insat_core SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(insat_core PRIVATE ${INSAT_OMPL_LIBRARY})

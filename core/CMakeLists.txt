# insat_core: the planning library, free of LCM.
add_library(insat_core
  # qp/: the convex QP solvers (the SCvx subproblem, the static-torque check)
  qp/interior_point_qp_solver.cc
  qp/ipopt_qp_solver.cc
  # dynamics/: the scenario, MuJoCo contact dynamics, the virtual contact model, static torque, Eq. 6
  dynamics/mujoco_support.cc
  dynamics/scenario.cc
  dynamics/virtual_contact_model.cc
  dynamics/contact_dynamics.cc
  dynamics/surface_contacts.cc
  dynamics/static_torque.cc
  dynamics/linearization.cc
  # optimization/: trajectories, the validator (Eq. 8), the optimizers O and O_w (SCvx)
  optimization/trajectory.cc
  optimization/trajectory_validator.cc
  optimization/trajectory_optimizer.cc
  optimization/scvx_optimizer.cc
  optimization/inverse_dynamics_optimizer.cc
  # plan/: the planner-neutral vocabulary of a plan, its robustness check, its trajectory as JSON
  plan/trajectory_json.cc
  plan/robustness.cc
  plan/plan_result.cc
  # search/: the lattice, static paths, INSAT (Alg. 1), the bracing refinement
  search/lattice.cc
  search/static_rrt.cc
  search/bracing_refinement.cc
  search/insat_planner.cc
  # settings/: the one settings table and plan.json
  settings/planner_settings.cc
  settings/plan_json.cc
)
target_include_directories(insat_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${INSAT_INSTALL_INCLUDEDIR}>)
set_target_properties(insat_core PROPERTIES EXPORT_NAME core)
# DataDirectory() (core/dynamics/scenario.h): the installed share/insat relative to the programs, else this tree.
file(RELATIVE_PATH _insat_data_relative ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/insat)
target_compile_definitions(insat_core PRIVATE INSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           INSAT_INSTALL_DATA_RELATIVE="${_insat_data_relative}")
target_link_libraries(insat_core
  PUBLIC mujoco::mujoco Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fmt::fmt PkgConfig::IPOPT)

# The paper's baseline (core/baseline/baseline_planner.h): OMPL's RRT-Connect + direct collocation (Ipopt).
target_sources(insat_core PRIVATE baseline/collocation.cc baseline/baseline_planner.cc)
target_include_directories(insat_core SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(insat_core PRIVATE ${INSAT_OMPL_LIBRARY})

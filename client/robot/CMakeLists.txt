# insat_robot: robot backends behind RobotInterface (SimRobot: MuJoCo), the joint torque servo with
# its safety layer, and plan execution. LCM-free; insat-bridge (client/insat_bridge.cc) adds LCM.
add_library(insat_robot sim_robot.cc joint_torque_servo.cc plan_execution.cc)
target_include_directories(insat_robot PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(insat_robot PUBLIC insat_core Threads::Threads PRIVATE fmt::fmt)

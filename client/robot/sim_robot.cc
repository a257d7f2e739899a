#include "client/robot/sim_robot.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

namespace insat::robot {

void SimRobotOptions::Validate() const {
  if (!(rate == 0.0 || (std::isfinite(rate) && rate >= 10.0 && rate <= 100000.0))) {
    throw std::invalid_argument(fmt::format("servo rate {} Hz: must be in [10, 100000] (or 0: the scenario's timestep)", rate));
  }
  if (!(std::isfinite(realtime_factor) && realtime_factor >= 0.0)) {
    throw std::invalid_argument(fmt::format("realtime factor {}: must be >= 0 (0: as fast as possible)", realtime_factor));
  }
}

SimRobot::SimRobot(std::shared_ptr<const Scenario> scenario, const SimRobotOptions& options)
    : scenario_(std::move(scenario)), options_(options) {
  if (!scenario_) throw std::invalid_argument("SimRobot: no scenario");
  options_.Validate();
  InstallMujocoErrorHandlers();
  model_ = CopyModel(scenario_->model());
  if (options_.rate > 0.0) model_->opt.timestep = 1.0 / options_.rate;
  options_.rate = 1.0 / model_->opt.timestep;
  data_ = MakeData(*model_);
  const int n = dof();
  tau_applied_ = Eigen::VectorXd::Zero(n);
  disturbance_ = Eigen::VectorXd::Zero(n);
  Reset(scenario_->start());
}

std::string SimRobot::name() const {
  return fmt::format("sim ({}, {:g} Hz, realtime factor {:g})", scenario_->name(), options_.rate,
                     options_.realtime_factor);
}

void SimRobot::Reset(const State& x) {
  scenario_->ValidateState(x, "robot reset state", /*check_velocity=*/false);
  mj_resetData(model_.get(), data_.get());
  const int n = dof();
  for (int i = 0; i < n; ++i) {
    data_->qpos[i] = x.q[i];
    data_->qvel[i] = x.qd[i];
  }
  tau_applied_.setZero();
  mj_forward(model_.get(), data_.get());
  // mj_forward leaves its constraint solution as the next step's warm start; a replay of the planner
  // (ContactDynamics::InitialMemory) starts from none, and so does the sim, to reproduce it exactly.
  mju_zero(data_->qacc_warmstart, model_->nv);
  pace_origin_ = Clock::now();
  pace_origin_sim_time_ = 0.0;
}

void SimRobot::SetDisturbance(const Eigen::VectorXd& qfrc) {
  if (qfrc.size() != dof()) throw std::invalid_argument("SimRobot::SetDisturbance: wrong size");
  disturbance_ = qfrc;
}

RobotState SimRobot::ReadState() const {
  const int n = dof();
  RobotState s;
  s.time = data_->time;
  s.q = Eigen::Map<const Eigen::VectorXd>(data_->qpos, n);
  s.qd = Eigen::Map<const Eigen::VectorXd>(data_->qvel, n);
  s.tau_measured = tau_applied_;
  // MuJoCo resets an unstable simulation to qpos0 with a warning: report that as an invalid state.
  if (data_->warning[mjWARN_BADQACC].number + data_->warning[mjWARN_BADQVEL].number +
          data_->warning[mjWARN_BADQPOS].number > 0) {
    s.q.setConstant(std::numeric_limits<double>::quiet_NaN());
    s.qd.setConstant(std::numeric_limits<double>::quiet_NaN());
  }
  return s;
}

void SimRobot::ApplyTorque(const Eigen::VectorXd& tau) {
  const int n = dof();
  if (tau.size() != n) throw std::invalid_argument("SimRobot::ApplyTorque: wrong size");
  for (int i = 0; i < n; ++i) {
    const double lo = model_->actuator_ctrlrange[2 * i], hi = model_->actuator_ctrlrange[2 * i + 1];
    const double t = std::isfinite(tau[i]) ? std::clamp(tau[i], lo, hi) : 0.0;
    tau_applied_[i] = t;
    data_->ctrl[i] = t;
    data_->qfrc_applied[i] = disturbance_[i];
  }
  mj_step(model_.get(), data_.get());
  Pace();
}

void SimRobot::Pace() {
  if (options_.realtime_factor <= 0.0) return;
  const double ahead = (data_->time - pace_origin_sim_time_) / options_.realtime_factor;
  const Clock::time_point due =
      pace_origin_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(ahead));
  const Clock::time_point now = Clock::now();
  if (now > due + std::chrono::milliseconds(100)) {  // fell behind: restart the schedule, no burst
    ++overruns_;
    pace_origin_ = now;
    pace_origin_sim_time_ = data_->time;
    return;
  }
  if (due > now) std::this_thread::sleep_until(due);
}

}  // namespace insat::robot

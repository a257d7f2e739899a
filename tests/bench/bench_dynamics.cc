// insat-bench-dynamics: rollout throughput of ContactDynamics (virtual forces off and on) against
// raw mj_step on the same model in the same run, and the cost of linearizing one control interval.
// Each measurement is repeated in interleaved rounds and the median is reported, so that the ratios
// hold on a shared, noisy machine. Driven by scripts/bench-dynamics.

#include <algorithm>
#include <chrono>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/linearization.h"
#include "core/dynamics/static_torque.h"

using namespace insat;
using Clock = std::chrono::steady_clock;

namespace {
double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the contact dynamics of one scenario (see scripts/bench-dynamics)."};
  std::string file;
  int intervals = 200, rounds = 5, substeps = 10;
  app.add_option("scenario", file, "scenario MJCF file")->required()->check(CLI::ExistingFile);
  app.add_option("--intervals", intervals, "control intervals per rollout")->capture_default_str();
  app.add_option("--rounds", rounds, "interleaved repetitions (median reported)")->capture_default_str();
  app.add_option("--substeps", substeps, "MuJoCo steps per control interval")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto scenario = std::make_shared<const Scenario>(Scenario::Load(file));
  const mjModel& m = scenario->model();
  ContactDynamicsOptions options;
  options.substeps = substeps;
  ContactDynamics dynamics(scenario, options);
  MjDataPtr raw = MakeData(m);
  const int n = scenario->dof();
  // Holding torque at the start, clamped to the limits, plus a slow excitation so that the arm moves.
  const Eigen::VectorXd g = GravityTorque(m, *raw, scenario->start().q);
  std::vector<Eigen::VectorXd> u(intervals);
  for (int i = 0; i < intervals; ++i) {
    u[i] = (g + 0.2 * scenario->limits().torque * std::sin(0.05 * i)).cwiseMax(-scenario->limits().torque).cwiseMin(scenario->limits().torque);
  }
  const std::vector<std::vector<VirtualContactParameters>> theta_on(
      intervals, std::vector<VirtualContactParameters>(dynamics.num_pairs(), VirtualContactParameters{20.0, 2.0, 0.5}));
  const Eigen::VectorXd x0 = StackState(scenario->start());

  std::vector<double> t_raw, t_off, t_on, t_lin;
  int lin_rollouts = 0;
  const double steps = static_cast<double>(intervals) * substeps;
  for (int r = 0; r < rounds; ++r) {
    auto t0 = Clock::now();
    mj_resetData(&m, raw.get());
    std::copy_n(x0.data(), n, raw->qpos);
    for (int i = 0; i < intervals; ++i) {
      std::copy_n(u[i].data(), n, raw->ctrl);
      for (int s = 0; s < substeps; ++s) mj_step(&m, raw.get());
    }
    t_raw.push_back(Seconds(t0));

    t0 = Clock::now();
    Rollout(dynamics, x0, u);
    t_off.push_back(Seconds(t0));

    t0 = Clock::now();
    const RolloutResult on = Rollout(dynamics, x0, u, theta_on);
    t_on.push_back(Seconds(t0));

    // Linearize a handful of intervals along the virtual-on rollout (forward differences).
    const int samples = std::min(intervals, 10);
    DynamicsMemory memory = dynamics.InitialMemory();
    IntervalJacobians J;
    t0 = Clock::now();
    for (int i = 0; i < samples; ++i) {
      const int k = i * (intervals / samples);
      LinearizeInterval(dynamics, on.x[k], u[k], theta_on[k], memory, {}, J);
    }
    t_lin.push_back(Seconds(t0) / samples);
    lin_rollouts = J.rollouts;
  }
  const double raw_rate = steps / Median(t_raw), off_rate = steps / Median(t_off), on_rate = steps / Median(t_on);
  fmt::print("{:<26} N={} pairs={:<3} raw mj_step {:>9.0f} steps/s | virtual off {:>9.0f} ({:.2f}x raw) | "
             "virtual on {:>9.0f} ({:.2f}x raw) | linearize 1 interval {:.2f} ms ({} interval rollouts, {:.1f} us each)\n",
             scenario->name(), n, dynamics.num_pairs(), raw_rate, off_rate, off_rate / raw_rate, on_rate, on_rate / raw_rate,
             1e3 * Median(t_lin), lin_rollouts, 1e6 * Median(t_lin) / lin_rollouts);
  return 0;
}

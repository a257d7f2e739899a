#include "core/optimization/trajectory.h"

#include <algorithm>

namespace insat {

double Trajectory::contact_fraction() const {
  if (contact.empty()) return 0.0;
  const auto touching = std::count_if(contact.begin(), contact.end(), [](std::uint64_t c) { return c != 0; });
  return static_cast<double>(touching) / static_cast<double>(contact.size());
}

bool Trajectory::virtual_forces_off() const {
  for (const auto& step : theta) {
    for (const auto& p : step) {
      if (!p.is_zero()) return false;
    }
  }
  return true;
}

Eigen::VectorXd Trajectory::FeedbackTorque(int k, const Eigen::VectorXd& state, const Eigen::VectorXd& torque_limit) const {
  const auto i = static_cast<size_t>(k);
  if (feedback.empty()) return u[i].cwiseMax(-torque_limit).cwiseMin(torque_limit);
  return (u[i] + *feedback[i] * (state - x[i])).cwiseMax(-torque_limit).cwiseMin(torque_limit);
}

FeedbackLaw ShareGains(const std::vector<Eigen::MatrixXd>& gains) {
  FeedbackLaw law;
  law.reserve(gains.size());
  for (const Eigen::MatrixXd& K : gains) law.push_back(std::make_shared<const Eigen::MatrixXd>(K));
  return law;
}

Eigen::VectorXd SlewLimited(const Eigen::VectorXd& u, const Eigen::VectorXd& previous, const Eigen::VectorXd& max_step) {
  if (previous.size() == 0 || max_step.size() == 0) return u;
  return u.cwiseMax(previous - max_step).cwiseMin(previous + max_step);
}

void AverageWithin(std::vector<Eigen::VectorXd>& v, int begin, int end, int half) {
  if (half <= 0 || begin >= end) return;
  const std::vector<Eigen::VectorXd> raw(v.begin() + begin, v.begin() + end);
  const int n = end - begin;
  for (int i = 0; i < n; ++i) {
    const int first = std::max(0, i - half), last = std::min(n - 1, i + half);
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(raw[static_cast<size_t>(i)].size());
    for (int k = first; k <= last; ++k) sum += raw[static_cast<size_t>(k)];
    v[static_cast<size_t>(begin + i)] = sum / (last - first + 1);
  }
}

}  // namespace insat

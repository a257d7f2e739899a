#include "core/plan/trajectory_json.h"

#include <stdexcept>

#include <fmt/format.h>

namespace insat {

namespace {

nlohmann::json Array(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

const nlohmann::json& Key(const nlohmann::json& j, const char* key) {
  if (!j.is_object() || !j.contains(key)) throw std::invalid_argument(fmt::format("plan: no \"{}\"", key));
  return j.at(key);
}

Eigen::VectorXd Vector(const nlohmann::json& a, int size, const std::string& what) {
  if (!a.is_array() || static_cast<int>(a.size()) != size) {
    throw std::invalid_argument(fmt::format("plan: {} must be an array of {} numbers", what, size));
  }
  Eigen::VectorXd v(size);
  for (int i = 0; i < size; ++i) {
    if (!a[static_cast<size_t>(i)].is_number()) throw std::invalid_argument(fmt::format("plan: {}[{}] is not a number", what, i));
    v[i] = a[static_cast<size_t>(i)].get<double>();
  }
  return v;
}

const nlohmann::json& Rows(const nlohmann::json& j, const char* key) {
  const nlohmann::json& a = Key(j, key);
  if (!a.is_array()) throw std::invalid_argument(fmt::format("plan: \"{}\" must be an array", key));
  return a;
}

}  // namespace

void WriteTrajectoryJson(const Trajectory& traj, nlohmann::json& j) {
  const int n = traj.dof();
  j["dt"] = traj.dt;
  nlohmann::json t = nlohmann::json::array(), q = nlohmann::json::array(), qd = nlohmann::json::array(),
                 u = nlohmann::json::array();
  for (size_t i = 0; i < traj.x.size(); ++i) {
    t.push_back(static_cast<double>(i) * traj.dt);
    q.push_back(Array(traj.x[i].head(n)));
    qd.push_back(Array(traj.x[i].tail(n)));
  }
  for (const auto& ui : traj.u) u.push_back(Array(ui));
  j["t"] = std::move(t);
  j["q"] = std::move(q);
  j["qd"] = std::move(qd);
  j["u"] = std::move(u);
  if (traj.has_feedback()) {
    nlohmann::json gains = nlohmann::json::array();
    for (const FeedbackGain& K : traj.feedback) {
      nlohmann::json rows = nlohmann::json::array();
      for (Eigen::Index r = 0; r < K->rows(); ++r) rows.push_back(Array(K->row(r).transpose()));
      gains.push_back(std::move(rows));
    }
    j["feedback"] = {{"type", kFeedbackType}, {"K", std::move(gains)}};
  }
}

Trajectory ReadTrajectoryJson(const nlohmann::json& j, int n) {
  Trajectory traj;
  const nlohmann::json& dt = Key(j, "dt");
  if (!dt.is_number() || !(dt.get<double>() > 0.0)) throw std::invalid_argument("plan: \"dt\" must be a positive number");
  traj.dt = dt.get<double>();
  const nlohmann::json &q = Rows(j, "q"), &qd = Rows(j, "qd"), &u = Rows(j, "u");
  if (q.size() != qd.size()) throw std::invalid_argument(fmt::format("plan: {} q but {} qd states", q.size(), qd.size()));
  if (q.size() != u.size() + 1) throw std::invalid_argument(fmt::format("plan: {} states for {} torques (need T+1)", q.size(), u.size()));
  for (size_t i = 0; i < q.size(); ++i) {
    Eigen::VectorXd x(2 * n);
    x << Vector(q[i], n, fmt::format("q[{}]", i)), Vector(qd[i], n, fmt::format("qd[{}]", i));
    traj.x.push_back(std::move(x));
  }
  for (size_t i = 0; i < u.size(); ++i) traj.u.push_back(Vector(u[i], n, fmt::format("u[{}]", i)));
  if (j.contains("feedback")) {
    const nlohmann::json& f = j.at("feedback");
    if (!f.is_object() || Key(f, "type") != kFeedbackType) {
      throw std::invalid_argument(fmt::format("plan: \"feedback\" must be {{\"type\": \"{}\", \"K\": [...]}}", kFeedbackType));
    }
    const nlohmann::json& K = Rows(f, "K");
    if (K.size() != u.size()) throw std::invalid_argument(fmt::format("plan: feedback.K has {} gains for {} intervals", K.size(), u.size()));
    for (size_t k = 0; k < K.size(); ++k) {
      if (!K[k].is_array() || static_cast<int>(K[k].size()) != n) {
        throw std::invalid_argument(fmt::format("plan: feedback.K[{}] must have {} rows", k, n));
      }
      Eigen::MatrixXd gain(n, 2 * n);
      for (int r = 0; r < n; ++r) gain.row(r) = Vector(K[k][static_cast<size_t>(r)], 2 * n, fmt::format("feedback.K[{}][{}]", k, r)).transpose();
      traj.feedback.push_back(std::make_shared<const Eigen::MatrixXd>(std::move(gain)));
    }
  }
  return traj;
}

}  // namespace insat

#include "client/render_plan.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace insat::render {
namespace {

std::vector<double> Row(const nlohmann::json& row, const std::string& what) {
  if (!row.is_array()) throw InputError(fmt::format("{} is not an array", what));
  std::vector<double> v;
  for (const auto& x : row) {
    if (!x.is_number()) throw InputError(fmt::format("{} holds a non-number", what));
    v.push_back(x.get<double>());
    if (!std::isfinite(v.back())) throw InputError(fmt::format("{} holds a non-finite value", what));
  }
  return v;
}

std::vector<std::vector<double>> Rows(const nlohmann::json& rows, const char* key) {
  if (!rows.is_array()) throw InputError(fmt::format("'{}' is not an array", key));
  std::vector<std::vector<double>> out;
  for (size_t i = 0; i < rows.size(); ++i) out.push_back(Row(rows[i], fmt::format("{}[{}]", key, i)));
  return out;
}

// The fields of a solved plan; throws InputError or nlohmann's exceptions (ParsePlan names the plan).
PlanData Fields(const nlohmann::json& j) {
  PlanData p;
  p.scenario = j.value("scenario", std::string());
  for (const char* key : {"q", "qd"}) {
    if (!j.contains(key)) throw InputError(fmt::format("has no array '{}'", key));
  }
  p.q = Rows(j["q"], "q");
  p.qd = Rows(j["qd"], "qd");
  if (j.contains("u")) p.u = Rows(j["u"], "u");
  if (j.contains("t")) p.t = Row(j["t"], "t");
  if (j.contains("contact")) {
    if (!j["contact"].is_array()) throw InputError("'contact' is not an array");
    for (const auto& step : j["contact"]) p.contact.push_back(step.get<std::vector<std::string>>());
  }
  if (j.contains("joint_names")) p.joint_names = j["joint_names"].get<std::vector<std::string>>();
  if (j.contains("payload_mass") && !j["payload_mass"].is_null()) {
    const nlohmann::json& m = j["payload_mass"];
    if (!m.is_number() || !std::isfinite(m.get<double>()) || m.get<double>() < 0.0) {
      throw InputError(fmt::format("'payload_mass' is {}, not a mass >= 0 [kg]", m.dump()));
    }
    p.payload_mass = m.get<double>();
  }
  return p;
}

}  // namespace

PlanData ParsePlan(const std::string& text, const std::string& name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("plan {} is not valid JSON: {}", name, e.what()));
  }
  if (!j.is_object()) throw InputError(fmt::format("plan {} is not a JSON object", name));
  const nlohmann::json status = j.contains("status") ? j["status"] : nlohmann::json("(missing)");
  if (status != "solved") {
    const nlohmann::json message = j.contains("message") ? j["message"] : nlohmann::json("no message");
    throw InputError(fmt::format("plan {} has status {} ({}): only a solved plan holds a trajectory to render", name,
                                 status.is_string() ? "'" + status.get<std::string>() + "'" : status.dump(),
                                 message.is_string() ? message.get<std::string>() : message.dump()));
  }
  PlanData p;
  try {
    p = Fields(j);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("plan {}: {}", name, e.what()));
  } catch (const InputError& e) {
    throw InputError(fmt::format("plan {}: {}", name, e.what()));
  }
  if (p.q.empty()) throw InputError(fmt::format("plan {} is solved but holds no states", name));
  const size_t states = p.q.size(), intervals = states - 1;
  auto check_size = [&](size_t size, size_t expected, const char* key) {
    if (size != expected) {
      throw InputError(fmt::format("plan {}: '{}' has {} entries, expected {} (q has {} states)", name, key, size,
                                   expected, states));
    }
  };
  check_size(p.qd.size(), states, "qd");
  if (!p.t.empty()) check_size(p.t.size(), states, "t");
  if (!p.u.empty()) check_size(p.u.size(), intervals, "u");
  if (!p.contact.empty()) check_size(p.contact.size(), intervals, "contact");
  return p;
}

PlanData ReadPlan(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw InputError(fmt::format("cannot open plan {}", file));
  std::ostringstream text;
  text << in.rdbuf();
  return ParsePlan(text.str(), file);
}

void CheckPlanMatchesScenario(const PlanData& plan, const Scenario& scenario, const std::string& plan_file) {
  const size_t n = static_cast<size_t>(scenario.dof());
  if (!plan.joint_names.empty() && plan.joint_names != scenario.joint_names()) {
    throw InputError(fmt::format("DoF mismatch: plan {} is for joints [{}], scenario {} has joints [{}]", plan_file,
                                 fmt::join(plan.joint_names, " "), scenario.source(),
                                 fmt::join(scenario.joint_names(), " ")));
  }
  auto check_rows = [&](const std::vector<std::vector<double>>& rows, const char* key) {
    for (size_t i = 0; i < rows.size(); ++i) {
      if (rows[i].size() != n) {
        throw InputError(fmt::format("DoF mismatch: plan {} {}[{}] has {} values, scenario {} has {} joints", plan_file,
                                     key, i, rows[i].size(), scenario.source(), n));
      }
    }
  };
  check_rows(plan.q, "q");
  check_rows(plan.qd, "qd");
  check_rows(plan.u, "u");
}

std::set<std::string> DropUnknownSurfaces(PlanData& plan, const Scenario& scenario) {
  std::set<std::string> unknown;
  for (auto& step : plan.contact) {
    std::erase_if(step, [&](const std::string& name) {
      const int g = mj_name2id(&scenario.model(), mjOBJ_GEOM, name.c_str());
      if (g >= 0 && scenario.is_contact_surface(g)) return false;
      unknown.insert(name);
      return true;
    });
  }
  return unknown;
}

std::vector<int> FrameIndices(int states, int frames) {
  std::vector<int> idx;
  if (frames == 1) return {states - 1};
  for (int k = 0; k < frames; ++k) {
    idx.push_back(static_cast<int>(std::lround(static_cast<double>(k) * (states - 1) / (frames - 1))));
  }
  return idx;
}

std::vector<Frame> SelectFrames(const PlanData& plan, int frames) {
  const int states = static_cast<int>(plan.q.size());
  std::vector<Frame> out;
  for (int i : FrameIndices(states, frames)) {
    Frame f;
    f.index = i;
    f.t = plan.t.empty() ? 0.0 : plan.t[i];
    f.q = plan.q[i];
    f.qd = plan.qd[i];
    // The torque and the contact of the interval that starts at state i (the last state: the last interval's).
    const int interval = std::min(i, states - 2);
    if (interval >= 0 && !plan.u.empty()) f.u = plan.u[interval];
    if (interval >= 0 && !plan.contact.empty()) f.contact = plan.contact[interval];
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace insat::render

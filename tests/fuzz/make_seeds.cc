// insat-fuzz-seeds DIR: writes the fuzz targets' seed corpora (DIR/TARGET/NAME) from real messages
// and files — the tasks the tests submit, the scenarios in configs/, a committed plan cut to a few
// intervals — through the same encoders the server and the clients use. scripts/fuzz --seeds runs it;
// the output is committed as tests/fuzz/corpus.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/settings/planner_settings.h"
#include "insat/cancel_t.hpp"
#include "insat/plan_request_t.hpp"
#include "insat/plan_t.hpp"
#include "insat/task_t.hpp"
#include "server/messages.h"

namespace fs = std::filesystem;
using namespace insat;

namespace {
const fs::path kSource = INSAT_SOURCE_DIR;

std::string ReadFile(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void Write(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

template <class Message>
std::string Encode(const Message& m) {
  std::string bytes(static_cast<std::size_t>(m.getEncodedSize()), '\0');
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

task_t BaseTask(const std::string& id) {
  task_t t{};
  t.task_id = id;
  t.payload_mass = -1.0;
  return t;
}

// A committed plan cut to its first `intervals` intervals (q, qd, t to intervals+1 states).
plan_t CutPlan(plan_t p, int intervals) {
  p.num_intervals = intervals;
  p.num_states = intervals + 1;
  p.t.resize(p.num_states);
  p.q.resize(p.num_states);
  p.qd.resize(p.num_states);
  p.u.resize(intervals);
  p.contact.resize(intervals);
  if (p.num_gains > 0) {
    p.num_gains = intervals;
    p.K.resize(intervals);
  }
  p.robustness.clear();
  return p;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::cout << "Usage: insat-fuzz-seeds DIR\n  Writes the fuzz seed corpora to DIR/TARGET/ (scripts/fuzz --seeds).\n";
    return argc == 2 ? 0 : 1;
  }
  const fs::path out = argv[1];
  try {
    // task_t: by name, by path, inline MJCF, overrides and settings (the shapes the tests submit).
    {
      task_t t = BaseTask("seed-by-name");
      t.scenario_path = "planar_ledge";
      Write(out / "task_t", "by_name", Encode(t));
      t = BaseTask("seed-overrides");
      t.scenario_path = "planar_ledge";
      t.num_joints = 5;
      t.has_start = t.has_goal = true;
      t.start_q = {-1.5707963, 0, 0, 0, -0.1};
      t.start_qd = t.goal_q = t.goal_qd = {0, 0, 0, 0, 0};
      t.payload_mass = 0.3;
      t.threads = 2;
      t.settings = R"({"time_limit": 5, "torque_headroom": 0.2})";
      Write(out / "task_t", "overrides", Encode(t));
      t = BaseTask("seed-inline");
      t.scenario_xml = ReadFile(kSource / "configs/scenarios/planar_ledge.xml");
      Write(out / "task_t", "inline_planar_ledge", Encode(t));
      t = BaseTask("seed-gen3");
      t.scenario_path = "configs/scenarios/gen3_cabinets.xml";
      t.settings = R"({"planner": "baseline"})";
      Write(out / "task_t", "gen3_baseline", Encode(t));
    }
    // cancel_t / plan_request_t: the first byte picks the channel (fuzz_service_messages.cc).
    {
      cancel_t c{};
      c.utime = 1;
      c.task_id = "seed-task";
      Write(out / "service_messages", "cancel", std::string(1, '\0') + Encode(c));
      plan_request_t r{};
      r.utime = 1;
      r.task_id = "seed-task";
      Write(out / "service_messages", "plan_request", std::string(1, '\1') + Encode(r));
    }
    // plan_t at the bridge and plan.json: the committed planar_ledge plan, cut to 8 intervals.
    {
      const nlohmann::json plan_json = nlohmann::json::parse(ReadFile(kSource / "docs/figures/defaults/planar_ledge.json"));
      plan_t plan = CutPlan(service::PlanJsonToMessage(plan_json), 8);
      plan.scenario_path = "configs/scenarios/planar_ledge.xml";
      Write(out / "bridge_plan", "planar_ledge_8_intervals", Encode(plan));
      plan_t open_loop = plan;
      open_loop.num_gains = 0;
      open_loop.K.clear();
      open_loop.scenario_path.clear();
      open_loop.scenario_xml = ReadFile(kSource / "configs/scenarios/planar_ledge.xml");
      Write(out / "bridge_plan", "planar_ledge_inline_open_loop", Encode(open_loop));
      Write(out / "plan_json", "planar_ledge_8_intervals.json", service::PlanMessageToJson(plan).dump(1));
      nlohmann::json cut = plan_json;  // insat-plan's own plan.json layout, cut the same way
      for (const char* key : {"t", "q", "qd"}) cut[key] = std::vector<nlohmann::json>(cut[key].begin(), cut[key].begin() + 9);
      for (const char* key : {"u", "contact"}) cut[key] = std::vector<nlohmann::json>(cut[key].begin(), cut[key].begin() + 8);
      nlohmann::json& K = cut["feedback"]["K"];
      K = std::vector<nlohmann::json>(K.begin(), K.begin() + 8);
      cut.erase("robustness");
      Write(out / "plan_json", "insat_plan_layout_8_intervals.json", cut.dump(1));
      // insat-render reads the same files; one more with a surface planar_ledge lacks and no payload.
      Write(out / "render_plan", "planar_ledge_8_intervals.json", service::PlanMessageToJson(plan).dump(1));
      Write(out / "render_plan", "insat_plan_layout_8_intervals.json", cut.dump(1));
      nlohmann::json other = cut;
      other["contact"][0] = {"cabinet_top"};
      other.erase("payload_mass");
      Write(out / "render_plan", "unknown_surface_8_intervals.json", other.dump(1));
      Write(out / "settings_json", "plan_options.json", plan_json.at("options").dump(1));
    }
    // scenario_xml: every scenario of configs/ as a task's inline MJCF.
    for (const auto& entry : fs::directory_iterator(kSource / "configs/scenarios")) {
      Write(out / "scenario_xml", entry.path().filename().string(), ReadFile(entry.path()));
    }
    // settings_json: every setting at its default, and a few of them.
    Write(out / "settings_json", "defaults.json", SettingsJson(PlannerConfiguration{}).dump(1));
    Write(out / "settings_json", "few.json", R"({"time_limit": 30, "planner": "baseline", "torque_headroom": 0.1})");
  } catch (const std::exception& e) {
    std::cerr << "insat-fuzz-seeds: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

#include "core/dynamics/scenario.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <sstream>

#include <catch2/catch.hpp>

#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/static_torque.h"
#include "test_paths.h"

using namespace insat;
namespace fs = std::filesystem;

namespace {
std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Writes `text` as a scenario file in a fresh temporary directory and returns its path.
std::string WriteTemp(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / "insat_scenario_test";
  fs::create_directories(dir);
  const fs::path file = dir / (name + ".xml");
  std::ofstream(file) << text;
  return file.string();
}

// The two-link test scenario with `from` replaced by `to` (which must occur).
std::string Mutated(const std::string& name, const std::string& from, const std::string& to) {
  std::string text = ReadFile(test::TestModelPath("two_link_table"));
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), to);
  return WriteTemp(name, text);
}
}  // namespace

TEST_CASE("a valid scenario loads with its contract", "[scenario]") {
  const Scenario dut = Scenario::Load(test::TestModelPath("two_link_table"));
  CHECK(dut.name() == "two_link_table");
  CHECK(dut.dof() == 2);
  CHECK(dut.joint_names() == std::vector<std::string>{"shoulder", "elbow"});
  CHECK(dut.limits().torque == Eigen::Vector2d(12, 6));
  CHECK(dut.limits().velocity == Eigen::Vector2d(3, 3));
  CHECK(dut.limits().q_max[1] == Approx(2.8));
  CHECK(dut.start().q == Eigen::Vector2d(0.3, 0.0));
  CHECK(dut.goal().q == Eigen::Vector2d(-0.15, 0.1));
  REQUIRE(dut.contact_surface_geoms().size() == 1);
  CHECK(ObjectName(dut.model(), mjOBJ_GEOM, dut.contact_surface_geoms()[0]) == "table");
  CHECK(dut.robot_geoms().size() == 3);
  CHECK(dut.contact_pairs().size() == 3);
  CHECK(dut.payload_body().has_value());
  // Near-contact detection: margin = gap on the surface only, so the physics are unchanged.
  const int table = dut.contact_surface_geoms()[0];
  CHECK(dut.model().geom_margin[table] == Approx(dut.options().contact_detection_range));
  CHECK(dut.model().geom_gap[table] == dut.model().geom_margin[table]);
}

TEST_CASE("bad scenario input gets a clear error naming the file and the problem", "[scenario]") {
  SECTION("missing file") {
    CHECK_THROWS_WITH(Scenario::Load("/no/such/scenario.xml"),
                      Catch::Contains("/no/such/scenario.xml") && Catch::Contains("not found"));
  }
  SECTION("MJCF parse error carries MuJoCo's message") {
    const std::string text = ReadFile(test::TestModelPath("two_link_table"));
    const std::string path = WriteTemp("truncated", text.substr(0, text.size() / 2));
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("truncated.xml") && Catch::Contains("does not load"));
  }
  SECTION("missing keyframe") {
    const auto path = Mutated("no_goal", R"(<key name="goal" qpos="-0.15 0.1" qvel="0 0"/>)", "");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("no_goal.xml") && Catch::Contains("key name=\"goal\""));
  }
  SECTION("actuator/joint mismatch") {
    const auto path = Mutated("one_motor",
                              R"(<motor name="elbow_motor" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-6 6"/>)", "");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("one_motor.xml") && Catch::Contains("2 joints but 1 actuators"));
  }
  SECTION("actuator with a gear other than 1") {
    const auto path = Mutated("gear2", R"(joint="elbow" gear="1")", R"(joint="elbow" gear="2")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("gear 1"));
  }
  SECTION("limits of the wrong length") {
    const auto path = Mutated("short_limits", R"(data="3 3")", R"(data="3")");
    CHECK_THROWS_WITH(Scenario::Load(path),
                      Catch::Contains("insat_velocity_limit") && Catch::Contains("1 values, expected 2"));
  }
  SECTION("NaN in a keyframe") {
    const auto path = Mutated("nan_start", R"(qpos="0.3 0")", R"(qpos="nan 0")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("nan_start.xml") && Catch::Contains("NaN"));
  }
  SECTION("NaN in a limit") {
    const auto path = Mutated("nan_limit", R"(name="insat_acceleration_limit" data="20 20")",
                              R"(name="insat_acceleration_limit" data="20 nan")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("insat_acceleration_limit") && Catch::Contains("finite"));
  }
  SECTION("start outside joint limits") {
    const auto path = Mutated("start_out", R"(qpos="0.3 0")", R"(qpos="0.3 2.9")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("keyframe 'start'") && Catch::Contains("elbow") &&
                                                Catch::Contains("outside its limits"));
  }
  SECTION("unknown contact surface") {
    const auto path = Mutated("bad_surface", R"(data="table")", R"(data="table shelf")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("'shelf', which does not exist"));
  }
  SECTION("missing contact surface list") {
    const auto path = Mutated("no_surfaces", R"(<text name="insat_contact_surfaces" data="table"/>)", "");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("insat_contact_surfaces"));
  }
  SECTION("non-Euler integrator") {
    const auto path = Mutated("rk4", R"(integrator="Euler")", R"(integrator="RK4")");
    CHECK_THROWS_WITH(Scenario::Load(path), Catch::Contains("Euler"));
  }
  SECTION("inline MJCF text") {
    CHECK_THROWS_WITH(Scenario::LoadFromString("<mujoco><worldbody>", "inline_task", "/tmp"),
                      Catch::Contains("inline_task") && Catch::Contains("does not load"));
    const std::string text = ReadFile(test::TestModelPath("two_link_table"));
    const Scenario ok = Scenario::LoadFromString(text, "inline_task", test::SourceDir() / "tests" / "models");
    CHECK(ok.dof() == 2);
  }
  SECTION("a model that asks for more memory than a scenario may have (kModelCompileBudget)") {
    // fuzz_scenario_xml's input: planar_ledge with a 1 111 111 x 256 texture asked MuJoCo for 1.7 GB
    // and 14 s of compiling (twice 853 MB = 814 MiB of pixels); now the first allocation over the budget fails.
    std::string text = ReadFile((test::SourceDir() / "configs" / "scenarios" / "planar_ledge.xml").string());
    const std::string grid = R"(builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="256")";
    REQUIRE(text.find(grid) != std::string::npos);
    text.replace(text.find(grid), grid.size(), R"(builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="1111111")");
    const auto t0 = std::chrono::steady_clock::now();
    CHECK_THROWS_WITH(Scenario::LoadFromString(text, "big_texture", test::SourceDir() / "configs" / "scenarios"),
                      Catch::Contains("big_texture") && Catch::Contains("more memory than a scenario may have") &&
                          Catch::Contains("814 MiB in one allocation"));
    CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 5.0);
    // The same file with its own texture still loads, on the same thread.
    CHECK(Scenario::Load(test::SourceDir() / "configs" / "scenarios" / "planar_ledge.xml").dof() == 5);
    // What that compile took, as insat-inspect reports it: well inside the budget, and more than the
    // texture's own 256 x 256 x 6 faces x 3 bytes.
    CHECK(LastModelCompileBytes() > std::size_t{256} * 256 * 6 * 3);
    CHECK(LastModelCompileBytes() < kModelCompileBudget / 4);
  }
}

TEST_CASE("states given for a scenario are validated", "[scenario]") {
  const Scenario dut = Scenario::Load(test::TestModelPath("two_link_table"));
  State x = dut.start();
  CHECK_NOTHROW(dut.ValidateState(x, "x"));
  x.qd[0] = 3.5;
  CHECK_THROWS_WITH(dut.ValidateState(x, "override"), Catch::Contains("override") && Catch::Contains("velocity"));
  x = dut.start();
  x.q.resize(3);
  CHECK_THROWS_WITH(dut.ValidateState(x, "x"), Catch::Contains("expected 2"));
  CHECK_THROWS_WITH(dut.WithPayloadMass(-1.0), Catch::Contains("payload mass"));
  CHECK_THROWS_WITH(dut.WithPayloadMass(std::nan("")), Catch::Contains("payload mass"));
  State goal = dut.goal();
  goal.q[0] = 0.5;
  CHECK(dut.WithStartGoal(std::nullopt, goal).goal().q[0] == 0.5);
}

// ---- The product's scenarios (configs/scenarios) -------------------------------------------------

TEST_CASE("every product scenario loads and its keyframes are collision-free", "[scenario][configs]") {
  for (const char* name : {"planar_ledge", "hyper9_tube_step", "gen3_shelf_to_table", "gen3_cabinets",
                           "gen3_cabinets_freespace"}) {
    INFO(name);
    ClearLastMujocoWarning();
    const Scenario dut = Scenario::Load(test::ScenarioPath(name));
    CHECK(dut.dof() == (std::string(name) == "planar_ledge" ? 5 : std::string(name) == "hyper9_tube_step" ? 9 : 7));
    MjDataPtr data = MakeData(dut.model());
    for (const State* x : {&dut.start(), &dut.goal()}) {
      std::copy_n(x->q.data(), dut.dof(), data->qpos);
      mj_forward(&dut.model(), data.get());
      for (int c = 0; c < data->ncon; ++c) {
        const mjContact& con = data->contact[c];
        const int other = dut.is_robot_geom(con.geom1) ? con.geom2 : con.geom1;
        INFO(ObjectName(dut.model(), mjOBJ_GEOM, con.geom1) << " / " << ObjectName(dut.model(), mjOBJ_GEOM, con.geom2));
        if (dut.is_contact_surface(other)) {
          CHECK(con.dist >= -0.005);  // may touch (within beta), never penetrate
        } else {
          CHECK(con.dist >= 0.0);
        }
      }
    }
    INFO("MuJoCo warning: " << LastMujocoWarning());
    CHECK(LastMujocoWarning().empty());
  }
}

TEST_CASE("Gen3 model: total mass and published limits", "[scenario][configs]") {
  const Scenario dut = Scenario::Load(test::ScenarioPath("gen3_cabinets"));
  double arm_mass = 0.0;
  for (const char* link : {"base_link", "shoulder_link", "half_arm_1_link", "half_arm_2_link", "forearm_link",
                           "spherical_wrist_1_link", "spherical_wrist_2_link", "bracelet_link"}) {
    const int b = mj_name2id(&dut.model(), mjOBJ_BODY, link);
    INFO(link);
    REQUIRE(b >= 0);
    arm_mass += dut.model().body_mass[b];
  }
  CHECK(arm_mass == Approx(8.2).margin(0.05));  // Kinova Gen3 7-DoF: 8.2 kg
  CHECK(dut.payload_mass() == Approx(2.5));
  for (int j = 0; j < 7; ++j) {
    CHECK(dut.limits().torque[j] == (j < 4 ? 39.0 : 9.0));
    CHECK(dut.limits().velocity[j] == Approx(j < 4 ? 1.3963 : 1.2218));
  }
  CHECK(Scenario::Load(test::ScenarioPath("gen3_shelf_to_table")).payload_mass() == Approx(4.7));
  CHECK(Scenario::Load(test::ScenarioPath("gen3_cabinets_freespace")).contact_surface_geoms().empty());
}

namespace {
void CheckNeedsSupport(const std::string& name, const State& (Scenario::*which)() const) {
  const Scenario loaded = Scenario::Load(test::ScenarioPath(name));
  const Scenario empty = loaded.WithPayloadMass(0.0);
  MjDataPtr data = MakeData(loaded.model());
  const Eigen::VectorXd q = (loaded.*which)().q;
  const StaticTorqueCheck with_payload = CheckStaticTorque(loaded, *data, q);
  const StaticTorqueCheck without = CheckStaticTorque(empty, *data, q);
  INFO(name << ": G with payload " << with_payload.gravity.transpose() << ", without " << without.gravity.transpose()
            << ", limits " << loaded.limits().torque.transpose());
  CHECK_FALSE(with_payload.feasible);  // some |G_i(q)| > τ_lim,i: cannot be held in free space
  CHECK(with_payload.worst_ratio > 1.0);
  CHECK(without.feasible);             // the arm alone can hold it
}
}  // namespace

TEST_CASE("gen3_shelf_to_table start is statically infeasible with 4.7 kg, feasible with 0 kg", "[scenario][configs]") {
  CheckNeedsSupport("gen3_shelf_to_table", &Scenario::start);
}

TEST_CASE("planar_ledge goal is statically infeasible with its payload, feasible with 0 kg", "[scenario][configs]") {
  CheckNeedsSupport("planar_ledge", &Scenario::goal);
}

TEST_CASE("DataDirectory is $INSAT_DATA_DIR if set, else this tree's configs/ for a program in the build folder", "[scenario]") {
  namespace fs = std::filesystem;
  // An installed program finds PREFIX/share/insat beside its bin/ (tests/install/install_test.sh).
  const char* given = std::getenv("INSAT_DATA_DIR");
  const std::string saved = given != nullptr ? given : "";
  unsetenv("INSAT_DATA_DIR");
  CHECK(DataDirectory() == fs::path(INSAT_SOURCE_DIR) / "configs");
  CHECK(fs::is_regular_file(DefaultScenarioDirectory() / "planar_ledge.xml"));
  setenv("INSAT_DATA_DIR", "/opt/elsewhere/insat", 1);
  CHECK(DataDirectory() == fs::path("/opt/elsewhere/insat"));
  CHECK(DefaultScenarioDirectory() == fs::path("/opt/elsewhere/insat/scenarios"));
  if (given != nullptr) {
    setenv("INSAT_DATA_DIR", saved.c_str(), 1);
  } else {
    unsetenv("INSAT_DATA_DIR");
  }
}

TEST_CASE("FindScenarioFile finds a file as given, then by name in the directories, and keeps it as found", "[scenario]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(INSAT_SOURCE_DIR) / "configs" / "scenarios";
  // By name: DIR/NAME.xml, as DIR was given (absolute here).
  const ScenarioLookup by_name = FindScenarioFile("planar_ledge", {dir});
  REQUIRE(by_name.file);
  CHECK(*by_name.file == dir / "planar_ledge.xml");
  // A relative path that exists from the working directory stays relative: plan.json records it
  // (scenario_file), and a plan made in a checkout must not name the machine's absolute path.
  const fs::path cwd = fs::current_path();
  fs::current_path(INSAT_SOURCE_DIR);
  const ScenarioLookup relative = FindScenarioFile("configs/scenarios/./planar_ledge.xml", {});
  fs::current_path(cwd);
  REQUIRE(relative.file);
  CHECK(relative.file->is_relative());
  CHECK(*relative.file == fs::path("configs/scenarios/planar_ledge.xml"));
  // Nowhere: every candidate tried is named.
  const ScenarioLookup missing = FindScenarioFile("no_such_scenario", {dir});
  CHECK_FALSE(missing.file);
  CHECK_THAT(missing.Tried(), Catch::Contains("no_such_scenario.xml"));
}

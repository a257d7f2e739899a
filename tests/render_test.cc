// insat-render, end to end through its command line: a plan.json written by PlanToJson from a real
// MuJoCo rollout of planar_ledge (zero torque from the goal, the arm stretched out on the ledge, so
// it touches the ledge; the renderer does not validate) becomes a PNG strip of the expected size
// whose frames are not a uniform colour (a broken OpenGL context renders nothing), and whose
// contact marks are really drawn. Plans that are not solved, do not match the scenario's joints,
// or are not JSON are refused with exit code 1. A few seconds (Mesa's software rasterizer).
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <png.h>

#include "child_process.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/settings/plan_json.h"
#include "core/optimization/trajectory_validator.h"
#include "test_paths.h"

using namespace insat;

namespace {

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
  const unsigned char* pixel(int x, int y) const { return &rgb[(static_cast<size_t>(y) * width + x) * 3]; }
};

Image ReadPng(const std::string& file) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, file.c_str())) throw std::runtime_error(image.message);
  image.format = PNG_FORMAT_RGB;
  Image out;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.rgb.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr)) throw std::runtime_error(image.message);
  return out;
}

/// Distinct colours in the rectangle [x0, x0 + w) × [0, h).
size_t DistinctColours(const Image& img, int x0, int w, int h) {
  std::set<unsigned> colours;
  for (int y = 0; y < h; ++y) {
    for (int x = x0; x < x0 + w; ++x) {
      const unsigned char* p = img.pixel(x, y);
      colours.insert((unsigned{p[0]} << 16) | (unsigned{p[1]} << 8) | p[2]);
    }
  }
  return colours.size();
}

/// Pixels clearly green (the renderer's touched-surface mark; no colour of planar_ledge is green).
int GreenPixels(const Image& img) {
  int n = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const unsigned char* p = img.pixel(x, y);
      if (p[1] > p[0] + 40 && p[1] > p[2] + 40) ++n;
    }
  }
  return n;
}

class RenderFixture {
 public:
  RenderFixture() : dir_(std::filesystem::path(INSAT_BINARY_DIR) / "test-scratch" / fmt::format("render-{}", getpid())) {
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  const std::string scenario_file = test::ScenarioPath("planar_ledge");

  /// plan.json of 0.4 s of plain MuJoCo from the goal (on the ledge) with zero torque.
  nlohmann::json Plan() const {
    const auto scenario = std::make_shared<const Scenario>(Scenario::Load(scenario_file));
    ContactDynamics dynamics(scenario);
    const std::vector<Eigen::VectorXd> u(20, Eigen::VectorXd::Zero(scenario->dof()));
    PlanResult result;
    result.validation = ValidateTrajectory(dynamics, scenario->goal(), u, {scenario->goal().q, std::nullopt, 0});
    result.trajectory = result.validation.replay;
    result.status = PlanStatus::kSolved;
    result.message = "render_test fixture: zero-torque replay, not a validated plan";
    return PlanToJson(result, *scenario, InsatOptions::Defaults());
  }
  std::string Write(const nlohmann::json& plan, const std::string& name) const {
    const std::string file = (dir_ / name).string();
    std::ofstream(file) << plan.dump();
    return file;
  }
  /// Runs insat-render with `args`; its exit code, the output in `log`.
  int Render(const std::vector<std::string>& args, std::string& log) const {
    const std::string log_file = (dir_ / "insat-render.log").string();
    test::ChildProcess p(std::string(INSAT_BINARY_DIR) + "/client/insat-render", args, log_file);
    if (!p.WaitExit(60.0)) return -1;
    log = p.log();
    return p.exit_code();
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

 private:
  std::filesystem::path dir_;
};

}  // namespace

TEST_CASE("insat-render draws a strip of a planar_ledge plan with the ledge contact marked") {
  RenderFixture fx;
  nlohmann::json plan = fx.Plan();
  REQUIRE(plan["q"].size() == 21);
  REQUIRE(plan["contact"].front() == nlohmann::json::array({"ledge"}));  // the fixture touches the ledge
  const std::string marked_plan = fx.Write(plan, "plan.json");
  for (auto& step : plan["contact"]) step = nlohmann::json::array();
  const std::string unmarked_plan = fx.Write(plan, "plan-no-contact.json");

  std::string log;
  const std::vector<std::string> size{"--frames", "2", "--width", "64", "--height", "48"};
  auto args = [&](const std::string& plan_file, const std::string& out) {
    std::vector<std::string> a{fx.scenario_file, plan_file, "--out", fx.Path(out)};
    a.insert(a.end(), size.begin(), size.end());
    return a;
  };
  const int exit_code = fx.Render(args(marked_plan, "strip.png"), log);
  INFO(log);
  REQUIRE(exit_code == 0);
  REQUIRE(std::filesystem::exists(fx.Path("strip.png")));
  const Image strip = ReadPng(fx.Path("strip.png"));
  CHECK(strip.width == 2 * 64 + 4);  // two frames side by side, 4 px apart
  CHECK(strip.height == 48);
  // Each frame is a picture, not a cleared buffer: sky, floor, ledge, arm and text in many shades.
  CHECK(DistinctColours(strip, 0, 64, 48) >= 50);
  CHECK(DistinctColours(strip, 68, 64, 48) >= 50);

  // The contact mark is drawn: the same plan without its `contact` entries has no green pixels.
  REQUIRE(fx.Render(args(unmarked_plan, "strip-no-contact.png"), log) == 0);
  const Image unmarked = ReadPng(fx.Path("strip-no-contact.png"));
  REQUIRE(unmarked.width == strip.width);
  CHECK(GreenPixels(unmarked) == 0);
  CHECK(GreenPixels(strip) > 64 * 48 / 10);

  // Beyond 4 frames: two rows.
  REQUIRE(fx.Render({fx.scenario_file, marked_plan, "--out", fx.Path("rows.png"), "--frames", "5", "--width", "32",
                     "--height", "24", "--camera", "90 -20 3 0.6 0 0.9"},
                    log) == 0);
  const Image rows = ReadPng(fx.Path("rows.png"));
  CHECK(rows.width == 3 * 32 + 2 * 4);
  CHECK(rows.height == 2 * 24 + 4);
}

TEST_CASE("insat-render refuses plans it cannot show, with exit code 1 and the reason") {
  RenderFixture fx;
  const nlohmann::json good = fx.Plan();
  std::string log;
  auto render = [&](const std::string& plan_file) {
    return fx.Render({fx.scenario_file, plan_file, "--out", fx.Path("refused.png")}, log);
  };

  SECTION("not solved") {
    nlohmann::json plan = good;
    plan["status"] = "no_path";
    CHECK(render(fx.Write(plan, "no-path.json")) == 1);
    CHECK_THAT(log, Catch::Contains("no_path") && Catch::Contains("only a solved plan"));
  }
  SECTION("DoF mismatch") {
    nlohmann::json plan = good;
    plan.erase("joint_names");
    for (auto& q : plan["q"]) q.erase(q.size() - 1);
    CHECK(render(fx.Write(plan, "four-joints.json")) == 1);
    CHECK_THAT(log, Catch::Contains("DoF mismatch") && Catch::Contains("has 4 values") && Catch::Contains("5 joints"));
  }
  SECTION("fields of the wrong type are bad input, not a rendering failure (exit 2 before the reader was fuzzed)") {
    nlohmann::json plan = good;
    plan["status"] = 3;
    CHECK(render(fx.Write(plan, "status-number.json")) == 1);
    CHECK_THAT(log, Catch::Contains("has status 3"));
    plan = good;
    plan["scenario"] = nlohmann::json::array();
    CHECK(render(fx.Write(plan, "scenario-array.json")) == 1);
    CHECK_THAT(log, Catch::Contains("type must be string"));
    plan = good;
    plan["payload_mass"] = -1.0;
    CHECK(render(fx.Write(plan, "negative-payload.json")) == 1);
    CHECK_THAT(log, Catch::Contains("payload_mass") && Catch::Contains("not a mass"));
  }
  SECTION("not JSON") {
    const std::string file = fx.Path("broken.json");
    std::ofstream(file) << "{\"status\": \"solved\", \"q\": [";
    CHECK(render(file) == 1);
    CHECK_THAT(log, Catch::Contains("not valid JSON"));
  }
  SECTION("missing plan file") {
    CHECK(render(fx.Path("absent.json")) != 0);
    CHECK_THAT(log, Catch::Contains("absent.json"));
  }
  CHECK_FALSE(std::filesystem::exists(fx.Path("refused.png")));
}

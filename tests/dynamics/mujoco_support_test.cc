#include "core/dynamics/mujoco_support.h"

#include <functional>
#include <string>
#include <thread>

#include <catch2/catch.hpp>

#include "core/dynamics/scenario.h"
#include "test_paths.h"
#include "core/dynamics/contact_dynamics.h"

using namespace insat;

TEST_CASE("a MuJoCo error inside the engine becomes a C++ exception", "[mujoco]") {
  InstallMujocoErrorHandlers();
  MjModelPtr model = LoadModelFromFile(test::TestModelPath("single_link"));
  MjDataPtr data = MakeData(*model);
  // Asking the engine's stack allocator for far more than it has raises mju_error inside MuJoCo;
  // the handler must unwind through the C frames instead of exiting the process.
  CHECK_THROWS_AS(mj_stackAlloc(data.get(), 1'000'000'000), MujocoError);
  // The process and the data are still usable afterwards.
  data->pstack = 0;
  mj_step(model.get(), data.get());
  CHECK(data->time > 0.0);
}

TEST_CASE("MJCF load failures carry MuJoCo's message", "[mujoco]") {
  CHECK_THROWS_WITH(LoadModelFromFile("/nonexistent/x.xml"), Catch::Contains("/nonexistent/x.xml"));
  CHECK_THROWS_WITH(LoadModelFromString("<mujoco><worldbody><geom type='sphere'/></worldbody>", "broken", "/tmp"),
                    Catch::Contains("broken"));
  MjModelPtr ok = LoadModelFromString("<mujoco><worldbody><geom type='sphere' size='0.1'/></worldbody></mujoco>",
                                      "inline", "/tmp");
  CHECK(ok->ngeom == 1);
}

TEST_CASE("inline MJCF that includes a directory is refused before MuJoCo reads it (2.2.2 leaks 8.6 kB there)", "[mujoco]") {
  for (const char* include : {R"(<include file=""/>)", R"(<include file="a/"/>)", R"(<include  file = '&#47;' />)",
                              R"(<include file="models&#x2F;"/>)"}) {
    INFO(include);
    CHECK_THROWS_WITH(LoadModelFromString(std::string("<mujoco>") + include + "</mujoco>", "inline", "/tmp"),
                      Catch::Contains("names a directory"));
  }
  // A file's name is no directory, whatever the element around it.
  CHECK_THROWS_WITH(LoadModelFromString(R"(<mujoco><include file="absent.xml"/></mujoco>)", "inline", "/tmp"),
                    !Catch::Contains("names a directory"));
}

TEST_CASE("inline MJCF loads on two threads at once, each through its own reused VFS", "[mujoco][workers]") {
  // LoadModelFromString keeps one in-memory file system per thread; a failed load leaves it clean.
  auto load_many = [](int geoms, int& wrong) {
    std::string xml = "<mujoco><worldbody>";
    for (int g = 0; g < geoms; ++g) xml += "<geom type='sphere' size='0.1' pos='" + std::to_string(g) + " 0 0'/>";
    xml += "</worldbody></mujoco>";
    for (int i = 0; i < 20; ++i) {
      try {
        LoadModelFromString("<mujoco><worldbody><geom type='sphere'/></worldbody>", "broken", "/tmp");
        ++wrong;
      } catch (const MujocoError&) {
      }
      if (LoadModelFromString(xml, "inline" + std::to_string(geoms) + ".xml", "/tmp")->ngeom != geoms) ++wrong;
    }
  };
  int wrong_a = 0, wrong_b = 0;
  std::thread a(load_many, 3, std::ref(wrong_a)), b(load_many, 5, std::ref(wrong_b));
  a.join();
  b.join();
  CHECK(wrong_a == 0);
  CHECK(wrong_b == 0);
}

TEST_CASE("a worker's model copy is its own, equal to the scenario's, with its own data", "[mujoco][workers]") {
  // What InsatPlanner::Worker builds per thread: CopyModel, then dynamics and scratch data on the copy.
  auto scenario = std::make_shared<const Scenario>(Scenario::Load(test::TestModelPath("two_link_table")));
  auto own = [&] {
    MjModelPtr copy = CopyModel(scenario->model());
    return std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{});
  };
  const std::shared_ptr<const mjModel> a = own(), b = own();
  CHECK(a.get() != &scenario->model());
  CHECK(a.get() != b.get());
  CHECK(a->ngeom == scenario->model().ngeom);
  CHECK(a->geom_margin[mj_name2id(a.get(), mjOBJ_GEOM, "table")] ==
        scenario->model().geom_margin[mj_name2id(&scenario->model(), mjOBJ_GEOM, "table")]);
  ContactDynamics da(scenario, a), db(scenario, b);
  CHECK(&da.model() == a.get());
  CHECK(&da.data() != &db.data());
}

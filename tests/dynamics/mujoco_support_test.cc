#include "core/dynamics/mujoco_support.h"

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

#include "core/dynamics/scenario.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/dynamics/mujoco_support.h"

namespace insat {
namespace {

constexpr const char* kVelocityLimit = "insat_velocity_limit";
constexpr const char* kAccelerationLimit = "insat_acceleration_limit";
constexpr const char* kContactSurfaces = "insat_contact_surfaces";
constexpr const char* kPayloadBody = "insat_payload_body";

std::optional<std::string> CustomText(const mjModel& m, const char* name) {
  const int id = mj_name2id(&m, mjOBJ_TEXT, name);
  if (id < 0) return std::nullopt;
  return std::string(m.text_data + m.text_adr[id]);
}

std::vector<std::string> SplitWords(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> words;
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

std::string Format(const Eigen::VectorXd& v) {
  return fmt::format("[{:.4g}]", fmt::join(v.data(), v.data() + v.size(), ", "));
}

}  // namespace

void ScenarioOptions::Validate() const {
  if (!(contact_detection_range > 0.0 && std::isfinite(contact_detection_range))) {
    throw ScenarioError(fmt::format("contact_detection_range must be positive and finite, got {}",
                                    contact_detection_range));
  }
}

void Scenario::Fail(const std::string& problem) const {
  throw ScenarioError(fmt::format("scenario '{}': {}", source_, problem));
}

Scenario Scenario::Load(const std::filesystem::path& file, const ScenarioOptions& options) {
  options.Validate();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    throw ScenarioError(fmt::format("scenario '{}': file not found", file.string()));
  }
  MjModelPtr model;
  try {
    model = LoadModelFromFile(file.string());
  } catch (const MujocoError& e) {
    throw ScenarioError(fmt::format("scenario '{}': MJCF does not load: {}", file.string(), e.what()));
  }
  Scenario s = FromModel(std::shared_ptr<mjModel>(model.release(), MjModelDeleter{}), file.string(), options);
  s.name_ = file.stem().string();
  return s;
}

Scenario Scenario::LoadFromString(const std::string& xml, const std::string& name,
                                  const std::filesystem::path& include_directory,
                                  const ScenarioOptions& options) {
  options.Validate();
  MjModelPtr model;
  try {
    model = LoadModelFromString(xml, name + ".xml", include_directory.string());
  } catch (const MujocoError& e) {
    throw ScenarioError(fmt::format("scenario '{}': MJCF does not load: {}", name, e.what()));
  }
  Scenario s = FromModel(std::shared_ptr<mjModel>(model.release(), MjModelDeleter{}), name, options);
  s.name_ = name;
  return s;
}

Scenario Scenario::FromModel(std::shared_ptr<mjModel> model, std::string source,
                             const ScenarioOptions& options) {
  Scenario s;
  s.source_ = std::move(source);
  s.options_ = options;
  mjModel& m = *model;
  const int n = m.njnt;
  s.dof_ = n;

  if (m.opt.integrator != mjINT_EULER) {
    s.Fail("the integrator must be Euler (<option integrator=\"Euler\"/>): rollouts split mj_step "
           "into mj_step1/mj_step2 to apply virtual contact forces");
  }
  if (n == 0) s.Fail("the model has no joints");
  if (m.nq != n || m.nv != n) {
    s.Fail(fmt::format("only hinge joints are supported (nq = nv = joints); got nq={}, nv={}, joints={}",
                       m.nq, m.nv, n));
  }
  if (m.nu != n) {
    s.Fail(fmt::format("need exactly one motor actuator per joint: {} joints but {} actuators", n, m.nu));
  }

  // Joints and their limits.
  s.limits_.q_min.resize(n);
  s.limits_.q_max.resize(n);
  for (int j = 0; j < n; ++j) {
    const std::string jname = ObjectName(m, mjOBJ_JOINT, j);
    s.joint_names_.push_back(jname);
    if (m.jnt_type[j] != mjJNT_HINGE) s.Fail(fmt::format("joint '{}' is not a hinge", jname));
    if (m.jnt_qposadr[j] != j || m.jnt_dofadr[j] != j) s.Fail("joint addresses are not in order");
    if (!m.jnt_limited[j]) s.Fail(fmt::format("joint '{}' must be limited (give it a range)", jname));
    s.limits_.q_min[j] = m.jnt_range[2 * j];
    s.limits_.q_max[j] = m.jnt_range[2 * j + 1];
    if (!(s.limits_.q_min[j] < s.limits_.q_max[j])) {
      s.Fail(fmt::format("joint '{}' has an empty range [{}, {}]", jname, s.limits_.q_min[j], s.limits_.q_max[j]));
    }
  }

  // Actuators: motor, gear 1, one per joint in order, symmetric ctrlrange = torque limit.
  s.limits_.torque.resize(n);
  for (int a = 0; a < n; ++a) {
    const std::string aname = ObjectName(m, mjOBJ_ACTUATOR, a);
    if (m.actuator_trntype[a] != mjTRN_JOINT || m.actuator_trnid[2 * a] != a) {
      s.Fail(fmt::format("actuator {} ('{}') must drive joint '{}' (one motor per joint, in joint order)",
                         a, aname, s.joint_names_[a]));
    }
    const mjtNum* gear = m.actuator_gear + 6 * a;
    const bool plain_motor = m.actuator_dyntype[a] == mjDYN_NONE && m.actuator_gaintype[a] == mjGAIN_FIXED &&
                             m.actuator_biastype[a] == mjBIAS_NONE && m.actuator_gainprm[a * mjNGAIN] == 1.0;
    if (!plain_motor || gear[0] != 1.0) {
      s.Fail(fmt::format("actuator '{}' must be a <motor> with gear 1 (ctrl = joint torque in N·m)", aname));
    }
    const double lo = m.actuator_ctrlrange[2 * a], hi = m.actuator_ctrlrange[2 * a + 1];
    if (!m.actuator_ctrllimited[a] || !(hi > 0.0) || lo != -hi) {
      s.Fail(fmt::format("actuator '{}' must be ctrllimited with a symmetric ctrlrange -L L (got [{}, {}])",
                         aname, lo, hi));
    }
    s.limits_.torque[a] = hi;
  }

  // Custom numerics: velocity and acceleration limits.
  auto read_limit = [&](const char* key) {
    const int id = mj_name2id(&m, mjOBJ_NUMERIC, key);
    if (id < 0) s.Fail(fmt::format("missing <custom><numeric name=\"{}\"> (one value per joint)", key));
    if (m.numeric_size[id] != n) {
      s.Fail(fmt::format("<numeric name=\"{}\"> has {} values, expected {} (one per joint)", key,
                         m.numeric_size[id], n));
    }
    Eigen::VectorXd v(n);
    for (int j = 0; j < n; ++j) {
      v[j] = m.numeric_data[m.numeric_adr[id] + j];
      if (!(v[j] > 0.0 && std::isfinite(v[j]))) {
        s.Fail(fmt::format("<numeric name=\"{}\"> value {} for joint '{}' must be positive and finite", key,
                           v[j], s.joint_names_[j]));
      }
    }
    return v;
  };
  s.limits_.velocity = read_limit(kVelocityLimit);
  s.limits_.acceleration = read_limit(kAccelerationLimit);

  // Robot geoms: those on bodies not welded to the world.
  s.geom_is_robot_.assign(m.ngeom, 0);
  s.geom_is_surface_.assign(m.ngeom, 0);
  for (int g = 0; g < m.ngeom; ++g) {
    if (m.body_weldid[m.geom_bodyid[g]] != 0) {
      s.geom_is_robot_[g] = 1;
      s.robot_geoms_.push_back(g);
    }
  }

  // Contact surfaces.
  const auto surfaces_text = CustomText(m, kContactSurfaces);
  if (!surfaces_text) {
    s.Fail(fmt::format("missing <custom><text name=\"{}\"> (space-separated geom names; may be blank)",
                       kContactSurfaces));
  }
  for (const std::string& gname : SplitWords(*surfaces_text)) {
    const int g = mj_name2id(&m, mjOBJ_GEOM, gname.c_str());
    if (g < 0) s.Fail(fmt::format("{} names geom '{}', which does not exist", kContactSurfaces, gname));
    if (s.geom_is_robot_[g]) s.Fail(fmt::format("contact surface '{}' is on a moving body", gname));
    if (s.geom_is_surface_[g]) s.Fail(fmt::format("contact surface '{}' is listed twice", gname));
    s.geom_is_surface_[g] = 1;
    s.surface_geoms_.push_back(g);
    m.geom_margin[g] += options.contact_detection_range;
    m.geom_gap[g] += options.contact_detection_range;
  }
  for (int r : s.robot_geoms_) {
    for (int g : s.surface_geoms_) {
      const bool collide = (m.geom_contype[r] & m.geom_conaffinity[g]) || (m.geom_contype[g] & m.geom_conaffinity[r]);
      if (collide) s.contact_pairs_.push_back({r, g});
    }
  }

  // Payload body.
  if (const auto payload = CustomText(m, kPayloadBody)) {
    const auto words = SplitWords(*payload);
    if (words.size() != 1) s.Fail(fmt::format("{} must name exactly one body", kPayloadBody));
    const int b = mj_name2id(&m, mjOBJ_BODY, words[0].c_str());
    if (b < 0) s.Fail(fmt::format("{} names body '{}', which does not exist", kPayloadBody, words[0]));
    if (m.body_jntnum[b] != 0 || m.body_weldid[b] == 0) {
      s.Fail(fmt::format("payload body '{}' must be welded to a robot link (no joint of its own)", words[0]));
    }
    s.payload_body_ = b;
  }

  // Keyframes.
  s.model_ = model;
  auto read_key = [&](const char* key) {
    const int k = mj_name2id(&m, mjOBJ_KEY, key);
    if (k < 0) s.Fail(fmt::format("missing <keyframe><key name=\"{}\">", key));
    State x{Eigen::Map<const Eigen::VectorXd>(m.key_qpos + k * m.nq, n),
            Eigen::Map<const Eigen::VectorXd>(m.key_qvel + k * m.nv, n)};
    s.ValidateState(x, fmt::format("keyframe '{}'", key));
    return x;
  };
  s.start_ = read_key("start");
  s.goal_ = read_key("goal");
  return s;
}

void Scenario::ValidateState(const State& x, const std::string& what, bool check_velocity) const {
  if (x.q.size() != dof_ || x.qd.size() != dof_) {
    Fail(fmt::format("{}: expected {} joint positions and velocities, got {} and {}", what, dof_, x.q.size(),
                     x.qd.size()));
  }
  if (!x.q.allFinite() || !x.qd.allFinite()) Fail(fmt::format("{} contains NaN or Inf: q={} qd={}", what,
                                                              Format(x.q), Format(x.qd)));
  for (int j = 0; j < dof_; ++j) {
    if (x.q[j] < limits_.q_min[j] || x.q[j] > limits_.q_max[j]) {
      Fail(fmt::format("{}: joint '{}' at {:.6g} rad is outside its limits [{:.6g}, {:.6g}]", what,
                       joint_names_[j], x.q[j], limits_.q_min[j], limits_.q_max[j]));
    }
    if (check_velocity && std::abs(x.qd[j]) > limits_.velocity[j]) {
      Fail(fmt::format("{}: joint '{}' velocity {:.6g} rad/s exceeds its limit {:.6g}", what, joint_names_[j],
                       x.qd[j], limits_.velocity[j]));
    }
  }
}

bool Scenario::is_robot_geom(int geom) const {
  return geom >= 0 && geom < static_cast<int>(geom_is_robot_.size()) && geom_is_robot_[geom];
}
bool Scenario::is_contact_surface(int geom) const {
  return geom >= 0 && geom < static_cast<int>(geom_is_surface_.size()) && geom_is_surface_[geom];
}

double Scenario::payload_mass() const { return payload_body_ ? model_->body_mass[*payload_body_] : 0.0; }

Scenario Scenario::WithPayloadMass(double kg) const {
  if (!payload_body_) Fail(fmt::format("has no payload body ({} not given)", kPayloadBody));
  if (!(kg >= 0.0 && std::isfinite(kg))) Fail(fmt::format("payload mass must be finite and >= 0, got {}", kg));
  const int b = *payload_body_;
  const double old_mass = model_->body_mass[b];
  if (!(old_mass > 0.0)) Fail("the payload body in the file must have a positive mass to be rescaled");
  return ScaledBodyMass(b, kg / old_mass);
}

Scenario Scenario::WithBodyMassScale(int body, double scale) const {
  if (body < 1 || body >= model_->nbody) Fail(fmt::format("no body {} to rescale (the model has {})", body, model_->nbody));
  if (!(scale > 0.0 && std::isfinite(scale))) Fail(fmt::format("mass scale must be finite and > 0, got {}", scale));
  return ScaledBodyMass(body, scale);
}

Scenario Scenario::ScaledBodyMass(int b, double scale) const {
  MjModelPtr copy = CopyModel(*model_);
  copy->body_mass[b] *= scale;
  for (int i = 0; i < 3; ++i) copy->body_inertia[3 * b + i] *= scale;
  MjDataPtr data = MakeData(*copy);
  mj_setConst(copy.get(), data.get());  // subtree masses and other derived constants
  Scenario s = *this;
  s.model_ = std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{});
  return s;
}

Scenario Scenario::WithFrictionScale(double scale) const {
  if (!(scale > 0.0 && std::isfinite(scale))) Fail(fmt::format("friction scale must be finite and > 0, got {}", scale));
  MjModelPtr copy = CopyModel(*model_);
  for (int i = 0; i < 3 * copy->ngeom; ++i) copy->geom_friction[i] *= scale;
  for (int i = 0; i < 5 * copy->npair; ++i) copy->pair_friction[i] *= scale;
  Scenario s = *this;
  s.model_ = std::shared_ptr<const mjModel>(copy.release(), MjModelDeleter{});
  return s;
}

Scenario Scenario::WithStartGoal(const std::optional<State>& start, const std::optional<State>& goal) const {
  Scenario s = *this;
  if (start) {
    ValidateState(*start, "start");
    s.start_ = *start;
  }
  if (goal) {
    ValidateState(*goal, "goal");
    s.goal_ = *goal;
  }
  return s;
}

ScenarioLookup FindScenarioFile(const std::string& name, const std::vector<std::filesystem::path>& directories) {
  namespace fs = std::filesystem;
  ScenarioLookup lookup;
  lookup.tried.push_back(fs::path(name));
  if (fs::path(name).is_relative()) {
    for (const fs::path& dir : directories) {
      if (dir.empty()) continue;
      lookup.tried.push_back(dir / name);
      lookup.tried.push_back(dir / (name + ".xml"));
    }
  }
  std::error_code ec;
  for (const fs::path& candidate : lookup.tried) {
    if (fs::is_regular_file(candidate, ec)) {
      // As found, not made absolute: plan.json records it (scenario_file), and a plan made in a
      // checkout names its scenario relative to it, as it was given.
      lookup.file = candidate.lexically_normal();
      break;
    }
  }
  return lookup;
}

std::filesystem::path DataDirectory() {
  namespace fs = std::filesystem;
  if (const char* dir = std::getenv("INSAT_DATA_DIR"); dir != nullptr && *dir != '\0') return fs::path(dir);
  std::error_code ec;
  // INSAT_INSTALL_DATA_RELATIVE: the data directory relative to the programs' (CMake's
  // GNUInstallDirs: "../share/insat"); INSAT_SOURCE_DIR: the tree this library was built from.
  const fs::path executable = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = (executable.parent_path() / INSAT_INSTALL_DATA_RELATIVE).lexically_normal();
    if (fs::is_directory(installed / "scenarios", ec)) return installed;
  }
  return fs::path(INSAT_SOURCE_DIR) / "configs";
}

std::filesystem::path DefaultScenarioDirectory() { return DataDirectory() / "scenarios"; }

std::string ScenarioLookup::Tried() const {
  std::string text;
  for (const auto& c : tried) text += (text.empty() ? "" : ", ") + c.string();
  return text;
}

}  // namespace insat

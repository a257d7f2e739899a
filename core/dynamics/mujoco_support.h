#pragma once
// Ownership and error handling around the MuJoCo C API.
//
// MuJoCo reports fatal errors through mju_user_error and expects the handler not to return;
// InstallMujocoErrorHandlers() routes them into a C++ MujocoError so that a broken model or an
// exhausted stack becomes a failed status, never a process exit. Warnings are recorded per thread
// (LastMujocoWarning) and counted in mjData::warning, which rollouts inspect.

#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include <mujoco/mujoco.h>

namespace insat {

/// A MuJoCo error (mju_error) turned into an exception.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Installs the process-wide mju_user_error / mju_user_warning handlers. Idempotent, thread-safe.
/// Every entry point of core/ that calls MuJoCo calls it, so users need not.
void InstallMujocoErrorHandlers();

/// The last MuJoCo warning raised on this thread ("" if none), and a way to clear it.
const std::string& LastMujocoWarning();
void ClearLastMujocoWarning();

struct MjModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjModelDeleter>;
using MjDataPtr = std::unique_ptr<mjData, MjDataDeleter>;

/// Deep copy of a model (mj_copyModel): a worker's own model copy.
MjModelPtr CopyModel(const mjModel& model);

/// Fresh data for `model`. Throws MujocoError on allocation failure.
MjDataPtr MakeData(const mjModel& model);

/// Parses and compiles an MJCF file. Throws MujocoError with MuJoCo's message on failure.
MjModelPtr LoadModelFromFile(const std::string& path);

/// Parses and compiles MJCF text held in memory. `virtual_name` names the in-memory file; relative
/// <include> paths inside the text are resolved against `include_directory` on disk.
MjModelPtr LoadModelFromString(std::string_view xml, std::string_view virtual_name,
                               const std::string& include_directory);

/// Name of a MuJoCo object, or "#id" when unnamed.
std::string ObjectName(const mjModel& model, mjtObj type, int id);

}  // namespace insat

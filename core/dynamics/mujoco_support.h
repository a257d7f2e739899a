#pragma once
// Ownership and error handling around the MuJoCo C API.
//
// MuJoCo reports fatal errors through mju_user_error and expects the handler not to return;
// InstallMujocoErrorHandlers() routes them into a C++ MujocoError so that a broken model or an
// exhausted stack becomes a failed status, never a process exit. Warnings are recorded per thread
// (LastMujocoWarning) and counted in mjData::warning, which rollouts inspect.

#include <cstddef>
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

/// Installs the process-wide mju_user_error / mju_user_warning handlers and MuJoCo's allocator
/// (mju_user_malloc / mju_user_free: aligned_alloc and free, charging ChargeMujocoAllocation).
/// Idempotent, thread-safe. Every entry point of core/ that calls MuJoCo calls it, so users need not.
void InstallMujocoErrorHandlers();

/// What one MJCF compile (LoadModelFromFile, LoadModelFromString) may allocate through MuJoCo: the
/// model, the data its compiler makes, textures, height fields, meshes. The paper's scenarios take
/// 16 MB; a task's inline scenario with a 1 111 111 × 256 texture asked for 1.7 GB and 14 s of
/// insat-server's LCM thread before it was refused (fuzz_scenario_xml found it).
inline constexpr std::size_t kModelCompileBudget = std::size_t{256} << 20;

/// Charges `bytes` to the compile running on this thread, if any: false when that exceeds
/// kModelCompileBudget (the allocation must then fail; MuJoCo raises "could not allocate memory" and
/// the load throws a MujocoError that names the budget). An allocator that replaces MuJoCo's after
/// InstallMujocoErrorHandlers must call it, and TrackMujocoBlock.
bool ChargeMujocoAllocation(std::size_t bytes);

/// What the last MJCF compile on this thread (LoadModelFromFile, LoadModelFromString) allocated through
/// MuJoCo in all, in bytes, freed or not: the figure kModelCompileBudget bounds (insat-inspect prints it).
std::size_t LastModelCompileBytes();

/// Records a block MuJoCo got (`allocated`) or gave back, for the compile running on this thread, if
/// any: what a compile stopped by the budget leaves is freed (mju_free) before its error is thrown.
void TrackMujocoBlock(void* block, bool allocated);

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

#include "core/dynamics/mujoco_support.h"

#include <array>
#include <cstdlib>
#include <filesystem>
#include <algorithm>
#include <cctype>
#include <mutex>
#include <unordered_set>
#include <utility>
#include <vector>

#include <fmt/format.h>

namespace insat {
namespace {

thread_local std::string last_warning;

// mju_error must not return: throwing unwinds through MuJoCo's C frames, which carry unwind
// tables on x86_64 Debian builds (tests/dynamics/mujoco_support_test.cc checks this on a real error).
void ThrowOnMujocoError(const char* message) { throw MujocoError(fmt::format("MuJoCo error: {}", message)); }

void RecordMujocoWarning(const char* message) { last_warning = message; }

// The compile running on this thread (CompileBudget), if any: bytes left, the allocation refused, and
// the blocks it allocated that are not freed yet.
struct CompileAccount {
  std::size_t left = 0;
  std::size_t refused = 0;
  std::unordered_set<void*> live;
};
thread_local CompileAccount* compile_account = nullptr;
thread_local std::size_t last_compile_bytes = 0;

void* AllocateForMujoco(std::size_t bytes) {
  if (!ChargeMujocoAllocation(bytes)) return nullptr;
  void* p = std::aligned_alloc(64, (bytes + 63) / 64 * 64);  // MuJoCo's own alignment is 8
  TrackMujocoBlock(p, true);
  return p;
}
void FreeForMujoco(void* p) {
  TrackMujocoBlock(p, false);
  std::free(p);
}

// While alive, MuJoCo's allocations on this thread are charged to one compile's kModelCompileBudget.
class CompileBudget {
 public:
  CompileBudget() : outer_(compile_account) {
    account_.left = kModelCompileBudget;
    compile_account = &account_;
  }
  ~CompileBudget() {
    compile_account = outer_;
    last_compile_bytes = kModelCompileBudget - account_.left;
  }
  CompileBudget(const CompileBudget&) = delete;
  CompileBudget& operator=(const CompileBudget&) = delete;
  // The load error to throw instead of `error`, when the budget refused an allocation.
  std::string Explain(const std::string& error) const {
    if (account_.refused == 0) return error;
    return fmt::format("the model asks for more memory than a scenario may have ({} MiB in one allocation; at most "
                       "{} MiB in all: a texture, height field or mesh this large?)",
                       (account_.refused + (1u << 19)) >> 20, kModelCompileBudget >> 20);
  }
  // After a compile the budget stopped: MuJoCo 2.2.2's compiler does not free what it had allocated
  // when an allocation fails (2 blocks, 6.6 kB, when a texture was refused: fuzz_scenario_xml), and
  // nothing of a failed compile is kept, so every block it left is freed here.
  void FreeLeftovers() {
    if (account_.refused == 0) return;
    const std::vector<void*> left(account_.live.begin(), account_.live.end());
    account_.live.clear();
    for (void* p : left) mju_free(p);
  }

 private:
  CompileAccount account_;
  CompileAccount* outer_;
};

std::string LoadError(const char* what, const std::string& where, const char* message) {
  std::string msg = message;
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  return fmt::format("{} '{}': {}", what, where, msg.empty() ? "unknown MuJoCo load error" : msg);
}

// mj_loadXML of `path` (through `vfs`, if given) within one compile's kModelCompileBudget: a failed
// load throws a MujocoError "<what> '<where>': <reason>", the budget named when it stopped the compile,
// and what MuJoCo left of it freed.
MjModelPtr CompileWithinBudget(const char* what, const std::string& where, const std::string& path, const mjVFS* vfs) {
  std::array<char, 1024> error{};
  CompileBudget budget;
  mjModel* model = nullptr;
  try {
    model = mj_loadXML(path.c_str(), vfs, error.data(), static_cast<int>(error.size()));
  } catch (const MujocoError& e) {
    budget.FreeLeftovers();
    throw MujocoError(LoadError(what, where, budget.Explain(e.what()).c_str()));
  }
  if (model == nullptr) {
    budget.FreeLeftovers();
    throw MujocoError(LoadError(what, where, budget.Explain(error.data()).c_str()));
  }
  return MjModelPtr(model);
}

// An attribute value as XML reads it: character references and the five predefined entities decoded
// (a reference this does not know stays as written).
std::string DecodeXmlAttribute(std::string_view raw) {
  std::string out;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const std::size_t end = raw[i] == '&' ? raw.find(';', i) : std::string_view::npos;
    if (end == std::string_view::npos || end - i > 12) {
      out += raw[i];
      continue;
    }
    const std::string_view name = raw.substr(i + 1, end - i - 1);
    static const std::array<std::pair<std::string_view, char>, 5> kEntities{
        {{"amp", '&'}, {"lt", '<'}, {"gt", '>'}, {"quot", '"'}, {"apos", '\''}}};
    char decoded = 0;
    for (const auto& [entity, c] : kEntities) {
      if (name == entity) decoded = c;
    }
    if (name.size() >= 2 && name[0] == '#') {
      const bool hex = name[1] == 'x' || name[1] == 'X';
      unsigned long code = 0;
      bool digits = name.size() > (hex ? 2u : 1u);
      for (char c : name.substr(hex ? 2 : 1)) {
        const int d = std::isdigit(static_cast<unsigned char>(c)) ? c - '0'
                      : hex && std::isxdigit(static_cast<unsigned char>(c)) ? std::tolower(c) - 'a' + 10
                                                                             : -1;
        if (d < 0) digits = false;
        code = std::min<unsigned long>(code * (hex ? 16 : 10) + (d < 0 ? 0 : d), 0x110000);
      }
      if (digits) decoded = code > 0 && code < 0x80 ? static_cast<char>(code) : '?';
    }
    if (decoded == 0) {
      out += raw[i];
      continue;
    }
    out += decoded;
    i = end;
  }
  return out;
}

// MuJoCo 2.2.2 leaks 8.6 kB when MJCF text loaded through a VFS includes a file whose name ends in
// '/' or is empty (fuzz_scenario_xml; the same file on disk does not leak): such an include names a
// directory, and the load fails either way, so it is refused before MuJoCo reads the text. A plain
// scan (no std::regex: its recursion per character overflows the stack on long inputs).
void RefuseIncludesOfDirectories(std::string_view xml) {
  for (std::size_t at = xml.find("<include"); at != std::string_view::npos; at = xml.find("<include", at + 1)) {
    const std::size_t after = at + 8;
    if (after < xml.size() && !std::isspace(static_cast<unsigned char>(xml[after])) && xml[after] != '/' &&
        xml[after] != '>') {
      continue;  // another element, e.g. <includes>
    }
    const std::size_t close = xml.find('>', after);
    const std::string_view tag = xml.substr(after, close == std::string_view::npos ? std::string_view::npos : close - after);
    for (std::size_t f = tag.find("file"); f != std::string_view::npos; f = tag.find("file", f + 1)) {
      if (f > 0 && !std::isspace(static_cast<unsigned char>(tag[f - 1]))) continue;
      std::size_t i = f + 4;
      while (i < tag.size() && std::isspace(static_cast<unsigned char>(tag[i]))) ++i;
      if (i >= tag.size() || tag[i] != '=') continue;
      ++i;
      while (i < tag.size() && std::isspace(static_cast<unsigned char>(tag[i]))) ++i;
      if (i >= tag.size() || (tag[i] != '"' && tag[i] != '\'')) continue;
      const std::size_t end = tag.find(tag[i], i + 1);
      if (end == std::string_view::npos) break;
      const std::string name = DecodeXmlAttribute(tag.substr(i + 1, end - i - 1));
      if (name.empty() || name.back() == '/' || name.back() == '\\') {
        throw MujocoError(fmt::format("<include file=\"{}\"> names a directory, not a file", name));
      }
      break;
    }
  }
}

}  // namespace

void InstallMujocoErrorHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = &ThrowOnMujocoError;
    mju_user_warning = &RecordMujocoWarning;
    mju_user_malloc = &AllocateForMujoco;  // blocks from MuJoCo's default allocator free with free() too
    mju_user_free = &FreeForMujoco;
  });
}

void TrackMujocoBlock(void* block, bool allocated) {
  CompileAccount* account = compile_account;
  if (account == nullptr || block == nullptr) return;
  if (allocated) {
    account->live.insert(block);
  } else {
    account->live.erase(block);
  }
}

bool ChargeMujocoAllocation(std::size_t bytes) {
  CompileAccount* account = compile_account;
  if (account == nullptr) return true;
  if (bytes > account->left) {
    account->refused = bytes;
    return false;
  }
  account->left -= bytes;
  return true;
}

std::size_t LastModelCompileBytes() { return last_compile_bytes; }

const std::string& LastMujocoWarning() { return last_warning; }
void ClearLastMujocoWarning() { last_warning.clear(); }

MjModelPtr CopyModel(const mjModel& model) {
  InstallMujocoErrorHandlers();
  MjModelPtr copy(mj_copyModel(nullptr, &model));
  if (!copy) throw MujocoError("mj_copyModel failed (out of memory?)");
  return copy;
}

MjDataPtr MakeData(const mjModel& model) {
  InstallMujocoErrorHandlers();
  MjDataPtr data(mj_makeData(&model));
  if (!data) throw MujocoError("mj_makeData failed (out of memory?)");
  return data;
}

MjModelPtr LoadModelFromFile(const std::string& path) {
  InstallMujocoErrorHandlers();
  return CompileWithinBudget("cannot load MJCF file", path, path, nullptr);
}

MjModelPtr LoadModelFromString(std::string_view xml, std::string_view virtual_name,
                               const std::string& include_directory) {
  InstallMujocoErrorHandlers();
  // MuJoCo 2.2's VFS looks files up by base name; relative includes are found on disk through
  // the model directory, which mj_loadXML takes from the (virtual) file's path.
  namespace fs = std::filesystem;
  const std::string path = (fs::path(include_directory) / fs::path(virtual_name).filename()).string();
  // An mjVFS is ~2 MB (2000 file names of 1000 bytes): each thread keeps one and reuses it. A fresh
  // one cost its zeroing and page faults on every load (every task's inline scenario), ~60 % of the
  // time of a small scenario's load under ASan (perf of tests/fuzz/fuzz_scenario_xml).
  thread_local const std::unique_ptr<mjVFS> reused_vfs(new mjVFS);
  mjVFS* const vfs = reused_vfs.get();
  mj_defaultVFS(vfs);
  struct FreeFiles {  // the in-memory file, also when MuJoCo's error handler throws out of mj_loadXML
    mjVFS* vfs;
    ~FreeFiles() { mj_deleteVFS(vfs); }
  } free_files{vfs};
  const std::string name = fs::path(virtual_name).filename().string();
  if (mj_makeEmptyFileVFS(vfs, name.c_str(), static_cast<int>(xml.size()) + 1) != 0) {
    throw MujocoError(fmt::format("cannot create in-memory MJCF '{}'", name));
  }
  const int index = mj_findFileVFS(vfs, name.c_str());
  auto* buffer = static_cast<char*>(vfs->filedata[index]);
  std::copy(xml.begin(), xml.end(), buffer);
  buffer[xml.size()] = '\0';
  vfs->filesize[index] = static_cast<int>(xml.size());
  try {
    RefuseIncludesOfDirectories(xml);
  } catch (const MujocoError& e) {
    throw MujocoError(LoadError("cannot load MJCF text", std::string(virtual_name), e.what()));
  }
  return CompileWithinBudget("cannot load MJCF text", std::string(virtual_name), path, vfs);
}

std::string ObjectName(const mjModel& model, mjtObj type, int id) {
  const char* name = mj_id2name(&model, type, id);
  return (name && *name) ? std::string(name) : fmt::format("#{}", id);
}

}  // namespace insat

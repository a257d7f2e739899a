#pragma once
// The durable journal of insat-server (issue 19 §3): every task it has taken and every final plan it
// has sent, in one SQLite file (WAL mode, synchronous=FULL: an acknowledged task survives SIGKILL and
// power loss). On restart the service answers from it: a task that was queued or running is planned
// again, a finished one keeps its plan, and a client's resubmission of either is a duplicate as before
// (never planned twice). docs/messages.md "Journal".
//
// The rows hold the LCM encodings of task_t and plan_t (the messages themselves, so the journal
// follows the message definitions). A file that is not a journal of this format — not SQLite,
// corrupt, another program's database, another format version — is refused with a clear message,
// never silently dropped or overwritten; so is a journal another process holds open (one server per
// journal: the connection keeps an exclusive lock).
//
// Thread-safe: every call takes the journal's own lock (the service calls it from the LCM and the
// planning threads).

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "insat/plan_t.hpp"
#include "insat/task_t.hpp"

struct sqlite3;

namespace insat::service {

class TaskJournal {
 public:
  /// The journal's format (PRAGMA user_version); a file with another one is refused.
  static constexpr int kFormatVersion = 1;
  /// PRAGMA application_id of an insat-server journal ("INSJ").
  static constexpr std::int32_t kApplicationId = 0x494E534A;

  /// Opens the journal at `path`, creating it (and its folder) when it does not exist. Throws
  /// std::runtime_error naming the file and what is wrong with it.
  explicit TaskJournal(const std::filesystem::path& path);
  ~TaskJournal();
  TaskJournal(const TaskJournal&) = delete;
  TaskJournal& operator=(const TaskJournal&) = delete;

  /// One journaled task, in the order the service took it.
  struct Entry {
    std::string task_id;
    bool taken = false;             ///< queued for planning (false: answered at once as invalid)
    insat::task_t task;             ///< as received
    std::optional<insat::plan_t> plan;  ///< its final plan, once finished
  };
  /// Every task in the journal, oldest first. Throws std::runtime_error if a row does not decode.
  std::vector<Entry> Load() const;

  /// A task taken (`taken`: for planning; false: it is answered at once and Finished follows).
  void Accepted(const insat::task_t& task, bool taken);
  /// The task's final plan.
  void Finished(const std::string& task_id, const insat::plan_t& plan);
  /// The task no longer kept (ServiceOptions::keep_plans).
  void Forget(const std::string& task_id);

  const std::filesystem::path& path() const { return path_; }

 private:
  void Execute(const char* sql) const;
  [[noreturn]] void Fail(const std::string& what) const;

  std::filesystem::path path_;
  sqlite3* db_ = nullptr;
  mutable std::mutex mutex_;
};

/// The journal's default file: $XDG_STATE_HOME/insat/server-journal.sqlite, or
/// $HOME/.local/state/insat/server-journal.sqlite; empty when neither variable is set.
std::filesystem::path DefaultJournalPath();

}  // namespace insat::service

#include "server/task_journal.h"

#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>
#include <sqlite3.h>

namespace insat::service {
namespace {

// A prepared statement, finalized when it goes out of scope.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) stmt_ = nullptr;
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  sqlite3_stmt* get() const { return stmt_; }
  explicit operator bool() const { return stmt_ != nullptr; }

 private:
  sqlite3_stmt* stmt_ = nullptr;
};

template <class Message>
std::vector<std::uint8_t> Encode(const Message& message) {
  std::vector<std::uint8_t> bytes(static_cast<size_t>(message.getEncodedSize()));
  if (message.encode(bytes.data(), 0, static_cast<int>(bytes.size())) < 0) {
    throw std::runtime_error("a message does not encode (a string or array of the wrong size)");
  }
  return bytes;
}

template <class Message>
bool Decode(sqlite3_stmt* row, int column, Message& message) {
  const void* data = sqlite3_column_blob(row, column);
  const int size = sqlite3_column_bytes(row, column);
  if (data == nullptr) return false;
  try {  // LCM's decode throws on some corrupt lengths (server/lcm_subscribe.h, DecodeMessage)
    return message.decode(data, 0, size) == size;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

std::filesystem::path DefaultJournalPath() {
  if (const char* state = std::getenv("XDG_STATE_HOME"); state != nullptr && *state != '\0') {
    return std::filesystem::path(state) / "insat" / "server-journal.sqlite";
  }
  if (const char* home = std::getenv("HOME"); home != nullptr && *home != '\0') {
    return std::filesystem::path(home) / ".local" / "state" / "insat" / "server-journal.sqlite";
  }
  return {};
}

void TaskJournal::Fail(const std::string& what) const {
  throw std::runtime_error(fmt::format("journal {}: {}", path_.string(), what));
}

void TaskJournal::Execute(const char* sql) const {
  char* error = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string message = error != nullptr ? error : sqlite3_errmsg(db_);
    sqlite3_free(error);
    Fail(message);
  }
}

TaskJournal::TaskJournal(const std::filesystem::path& path) : path_(path) {
  if (path_.empty()) throw std::runtime_error("journal: no file given");
  std::error_code ec;
  if (path_.has_parent_path()) std::filesystem::create_directories(path_.parent_path(), ec);
  if (ec) Fail(fmt::format("cannot create its folder: {}", ec.message()));
  if (sqlite3_open_v2(path_.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr) !=
      SQLITE_OK) {
    const std::string message = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    Fail(fmt::format("cannot open: {}", message));
  }
  try {
    sqlite3_busy_timeout(db_, 2000);
    // One server per journal: the connection keeps its lock until it closes, so a second server
    // (or anything else) opening the file gets SQLITE_BUSY instead of mixing its tasks in.
    Execute("PRAGMA locking_mode = EXCLUSIVE");
    if (sqlite3_exec(db_, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) != SQLITE_OK) {
      if (sqlite3_errcode(db_) == SQLITE_BUSY) {
        Fail("in use by another process (another insat-server?): give each server its own --journal");
      }
      Fail(fmt::format("not a readable SQLite database ({})", sqlite3_errmsg(db_)));
    }
    Execute("COMMIT");
    auto integer = [&](const char* sql) {
      Statement s(db_, sql);
      if (!s || sqlite3_step(s.get()) != SQLITE_ROW) Fail(fmt::format("not a readable SQLite database ({})", sqlite3_errmsg(db_)));
      return sqlite3_column_int64(s.get(), 0);
    };
    const std::int64_t objects = integer("SELECT count(*) FROM sqlite_master");
    if (objects == 0) {  // a new file
      Execute(fmt::format("PRAGMA application_id = {}; PRAGMA user_version = {};", kApplicationId, kFormatVersion).c_str());
      Execute(
          "CREATE TABLE tasks ("
          " sequence INTEGER PRIMARY KEY AUTOINCREMENT,"
          " task_id TEXT NOT NULL UNIQUE,"
          " taken INTEGER NOT NULL,"
          " task BLOB NOT NULL,"
          " plan BLOB)");
    } else {
      const std::int64_t application = integer("PRAGMA application_id");
      if (application != kApplicationId) {
        Fail(fmt::format("a SQLite database of another program (application_id {:#x}, not insat-server's {:#x}); "
                         "refusing to use it: give another file with --journal",
                         application, kApplicationId));
      }
      const std::int64_t version = integer("PRAGMA user_version");
      if (version != kFormatVersion) {
        Fail(fmt::format("journal format version {}, but this insat-server reads version {}; move the file away "
                         "(its tasks are not replayed) or run the insat-server that wrote it",
                         version, kFormatVersion));
      }
      Statement check(db_, "PRAGMA quick_check");
      if (!check || sqlite3_step(check.get()) != SQLITE_ROW) Fail(fmt::format("integrity check failed: {}", sqlite3_errmsg(db_)));
      const auto* verdict = reinterpret_cast<const char*>(sqlite3_column_text(check.get(), 0));
      if (verdict == nullptr || std::string(verdict) != "ok") {
        Fail(fmt::format("corrupt ({}); move the file away to start with an empty journal", verdict ? verdict : "?"));
      }
    }
    Statement mode(db_, "PRAGMA journal_mode = WAL");
    if (!mode || sqlite3_step(mode.get()) != SQLITE_ROW) Fail(fmt::format("cannot use WAL mode: {}", sqlite3_errmsg(db_)));
    Execute("PRAGMA synchronous = FULL");  // every commit on disk before the ack goes out
    Load();  // every row decodes
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

TaskJournal::~TaskJournal() { sqlite3_close(db_); }

std::vector<TaskJournal::Entry> TaskJournal::Load() const {
  std::lock_guard lock(mutex_);
  Statement s(db_, "SELECT task_id, taken, task, plan FROM tasks ORDER BY sequence");
  if (!s) Fail(fmt::format("cannot read its tasks: {}", sqlite3_errmsg(db_)));
  std::vector<Entry> entries;
  int rc = SQLITE_ROW;
  while ((rc = sqlite3_step(s.get())) == SQLITE_ROW) {
    Entry e;
    const auto* id = reinterpret_cast<const char*>(sqlite3_column_text(s.get(), 0));
    e.task_id = id != nullptr ? id : "";
    e.taken = sqlite3_column_int(s.get(), 1) != 0;
    if (!Decode(s.get(), 2, e.task) || e.task.task_id != e.task_id) {
      Fail(fmt::format("the task '{}' does not decode as an insat.task_t (written by another message version?)", e.task_id));
    }
    if (sqlite3_column_type(s.get(), 3) != SQLITE_NULL) {
      insat::plan_t plan;
      if (!Decode(s.get(), 3, plan)) Fail(fmt::format("the plan of task '{}' does not decode as an insat.plan_t", e.task_id));
      e.plan = std::move(plan);
    }
    entries.push_back(std::move(e));
  }
  if (rc != SQLITE_DONE) Fail(fmt::format("cannot read its tasks: {}", sqlite3_errmsg(db_)));
  return entries;
}

void TaskJournal::Accepted(const insat::task_t& task, bool taken) {
  const std::vector<std::uint8_t> bytes = Encode(task);
  std::lock_guard lock(mutex_);
  Statement s(db_, "INSERT OR REPLACE INTO tasks (task_id, taken, task, plan) VALUES (?1, ?2, ?3, NULL)");
  if (!s || sqlite3_bind_text(s.get(), 1, task.task_id.c_str(), -1, SQLITE_TRANSIENT) != SQLITE_OK ||
      sqlite3_bind_int(s.get(), 2, taken ? 1 : 0) != SQLITE_OK ||
      sqlite3_bind_blob(s.get(), 3, bytes.data(), static_cast<int>(bytes.size()), SQLITE_TRANSIENT) != SQLITE_OK ||
      sqlite3_step(s.get()) != SQLITE_DONE) {
    Fail(fmt::format("cannot record task '{}': {}", task.task_id, sqlite3_errmsg(db_)));
  }
}

void TaskJournal::Finished(const std::string& task_id, const insat::plan_t& plan) {
  const std::vector<std::uint8_t> bytes = Encode(plan);
  std::lock_guard lock(mutex_);
  Statement s(db_, "UPDATE tasks SET plan = ?2 WHERE task_id = ?1");
  if (!s || sqlite3_bind_text(s.get(), 1, task_id.c_str(), -1, SQLITE_TRANSIENT) != SQLITE_OK ||
      sqlite3_bind_blob(s.get(), 2, bytes.data(), static_cast<int>(bytes.size()), SQLITE_TRANSIENT) != SQLITE_OK ||
      sqlite3_step(s.get()) != SQLITE_DONE) {
    Fail(fmt::format("cannot record the plan of task '{}': {}", task_id, sqlite3_errmsg(db_)));
  }
}

void TaskJournal::Forget(const std::string& task_id) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "DELETE FROM tasks WHERE task_id = ?1");
  if (!s || sqlite3_bind_text(s.get(), 1, task_id.c_str(), -1, SQLITE_TRANSIENT) != SQLITE_OK ||
      sqlite3_step(s.get()) != SQLITE_DONE) {
    Fail(fmt::format("cannot forget task '{}': {}", task_id, sqlite3_errmsg(db_)));
  }
}

}  // namespace insat::service

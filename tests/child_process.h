#pragma once
// A child process for integration tests: started with posix_spawn, stdout+stderr to a log file,
// stopped (SIGTERM, then SIGKILL) when the object goes out of scope, so no test leaves a process
// behind even when an assertion fails.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace insat::test {

class ChildProcess {
 public:
  ChildProcess(const std::string& program, const std::vector<std::string>& args, const std::string& log_file)
      : log_file_(log_file) {
    std::vector<std::string> argv_storage{program};
    argv_storage.insert(argv_storage.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_storage) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    const int rc = posix_spawn(&pid_, program.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("cannot start " + program);
  }
  ~ChildProcess() {
    if (!exit_status_) {
      Signal(SIGTERM);
      if (!WaitExit(3.0)) {
        Signal(SIGKILL);
        WaitExit(3.0);
      }
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  void Signal(int sig) const {
    if (!exit_status_) kill(pid_, sig);
  }
  /// True once the process has exited (within `seconds`); exit_code() then holds its status.
  bool WaitExit(double seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (!exit_status_) {
      int status = 0;
      const pid_t r = waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exit_status_ = status;
        break;
      }
      if (std::chrono::steady_clock::now() >= deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  bool running() { return !WaitExit(0.0); }
  /// Exit code (128 + signal for a signalled process); only after WaitExit returned true.
  int exit_code() const {
    if (!exit_status_) return -1;
    if (WIFEXITED(*exit_status_)) return WEXITSTATUS(*exit_status_);
    if (WIFSIGNALED(*exit_status_)) return 128 + WTERMSIG(*exit_status_);
    return -1;
  }
  std::string log() const {
    std::ifstream f(log_file_);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  std::string log_file_;
  std::optional<int> exit_status_;
};

/// Runs a program to completion (with a timeout) and returns its exit code (-1 on timeout).
inline int RunProgram(const std::string& program, const std::vector<std::string>& args, const std::string& log_file,
                      double timeout_seconds) {
  ChildProcess p(program, args, log_file);
  if (!p.WaitExit(timeout_seconds)) return -1;
  return p.exit_code();
}

}  // namespace insat::test

// A child process started by earmag (the demo's host, the tests' hosts).
//
// Only ever signals and reaps the process it started, by its PID. The
// destructor terminates a child that is still running (SIGTERM, then SIGKILL
// after a grace period) so a failing test never leaves a host behind.
#pragma once

#include "util/result.h"

#include <sys/types.h>

#include <string>
#include <vector>

namespace earmag {

class Subprocess {
 public:
  struct Options {
    std::vector<std::string> argv;  // argv[0] is the program path
    std::string stdout_file;        // empty: inherit
    std::string stderr_file;        // empty: inherit
  };
  static Result<Subprocess> start(const Options& options);

  Subprocess(Subprocess&& other) noexcept;
  Subprocess& operator=(Subprocess&& other) noexcept;
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;
  ~Subprocess();

  pid_t pid() const { return pid_; }
  bool running();
  // Sends a signal to the child (only while it has not been reaped).
  void signal(int sig);
  // Waits up to timeout_s; returns the exit code, 128+signal if killed, or -1 on timeout.
  int wait(double timeout_s);
  // SIGTERM, wait grace_s, then SIGKILL; returns as wait().
  int terminate(double grace_s = 5.0);

 private:
  explicit Subprocess(pid_t pid) : pid_(pid) {}
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = -1;
};

// The full path of `program`: itself when it names a path (it must be
// executable), else the first executable of that name in $PATH's directories
// (/usr/local/bin:/usr/bin:/bin when PATH is unset); an error saying which.
// Subprocess::start takes a path, not a name.
Result<std::string> find_on_path(const std::string& program);

// The path of the running executable (/proc/self/exe).
std::string self_executable();

}  // namespace earmag

// Running external tools (node, npm) from tests: is it installed, quote an
// argument for /bin/sh, run a command line and keep its exit code and stdout.
// The npm interop tests use these to skip only when the tool is absent and to
// report exactly what a failing command printed.
#pragma once

#include "util/subprocess.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

namespace earmag::test {

// True when an executable `program` is in one of $PATH's directories.
inline bool on_path(const std::string& program) { return static_cast<bool>(find_on_path(program)); }

// s as one /bin/sh word.
inline std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

struct CommandResult {
  int exit_code = -1;  // 128 + signal when killed
  std::string output;  // stdout (stderr too when the command redirects it)
};

// Runs command with /bin/sh.
inline CommandResult run_command(const std::string& command) {
  CommandResult r;
  std::FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) {
    r.output = "popen failed for: " + command;
    return r;
  }
  char buf[65536];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) r.output.append(buf, n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

}  // namespace earmag::test

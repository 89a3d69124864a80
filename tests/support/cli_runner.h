// Runs the earmag binary as a separate process and captures what it printed.
#pragma once

#include "support/test_env.h"
#include "util/subprocess.h"

#include <string>
#include <vector>

namespace earmag::test {

struct CliResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline CliResult run_cli(const std::vector<std::string>& args, double timeout_s = 60) {
  TempDir dir;
  std::vector<std::string> argv = {earmag_binary()};
  argv.insert(argv.end(), args.begin(), args.end());
  CliResult r;
  auto p = Subprocess::start({argv, dir.path() + "/out", dir.path() + "/err"});
  if (!p) {
    r.err = p.error().message;
    return r;
  }
  r.exit_code = p->wait(timeout_s);
  if (r.exit_code == -1) r.exit_code = p->terminate();
  r.out = read_file(dir.path() + "/out");
  r.err = read_file(dir.path() + "/err");
  return r;
}

inline size_t line_count(const std::string& s) {
  size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

}  // namespace earmag::test

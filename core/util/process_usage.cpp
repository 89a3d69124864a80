#include "util/process_usage.h"

#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>

namespace earmag {

Result<ProcessUsage> process_usage(pid_t pid) {
  const std::string dir = "/proc/" + std::to_string(pid);
  std::ifstream stat(dir + "/stat");
  std::string line;
  if (!stat || !std::getline(stat, line)) return make_error("cannot read " + dir + "/stat");
  // The command name (field 2) is in parentheses and may hold spaces: fields
  // are counted from the last ')'. utime and stime are fields 14 and 15.
  const auto close = line.rfind(')');
  if (close == std::string::npos) return make_error("unexpected " + dir + "/stat: " + line);
  std::istringstream fields(line.substr(close + 2));
  std::string f;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> f; ++i) {
    if (i == 14) utime = std::stoull(f);
    if (i == 15) stime = std::stoull(f);
  }
  ProcessUsage u;
  u.cpu_s = static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
  std::ifstream status(dir + "/status");
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) u.rss_kb = std::stoll(line.substr(6));
    if (line.rfind("VmHWM:", 0) == 0) u.peak_rss_kb = std::stoll(line.substr(6));
  }
  return u;
}

}  // namespace earmag

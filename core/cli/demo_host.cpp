#include "cli/demo_host.h"

#include "cli/exit_codes.h"
#include "cli/signals.h"

#include <chrono>
#include <iostream>
#include <thread>

namespace earmag::cli {

std::optional<Subprocess> start_demo_host(const std::string& config, const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {self_executable(), "--log-level", "warn", "run", "--config", config};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto host = Subprocess::start({argv, "", ""});
  if (!host) {
    std::cerr << "earmag demo: " << host.error().message << "\n";
    return std::nullopt;
  }
  return std::move(*host);
}

int wait_for_demo_host(Subprocess& host, const std::function<bool()>& matched, int timeout_s,
                       const std::string& what) {
  using Clock = std::chrono::steady_clock;
  const auto wait_start = Clock::now();
  while (!matched()) {
    if (!host.running()) {
      std::cerr << "earmag demo: the host exited early (code " << host.wait(0) << ")\n";
      return kExitFailure;
    }
    if (Clock::now() - wait_start > std::chrono::seconds(timeout_s)) {
      std::cerr << "earmag demo: " << what << " did not appear on DDS within " << timeout_s << " s\n";
      return kExitDds;
    }
    if (poll_stop() != 0) return kExitInterrupted;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return kExitOk;
}

}  // namespace earmag::cli

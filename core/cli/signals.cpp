#include "cli/signals.h"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <ctime>
#include <string>
#include <thread>

#include "cli/exit_codes.h"

namespace earmag::cli {
namespace {

sigset_t stop_set() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

}  // namespace

void block_stop_signals() {
  const sigset_t set = stop_set();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

void unblock_stop_signals() {
  const sigset_t set = stop_set();
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
}

int wait_for_stop(double timeout_s) {
  const sigset_t set = stop_set();
  if (timeout_s < 0) timeout_s = 0;
  timespec ts;
  ts.tv_sec = static_cast<time_t>(std::floor(timeout_s));
  ts.tv_nsec = static_cast<long>((timeout_s - std::floor(timeout_s)) * 1e9);
  for (;;) {
    const int sig = sigtimedwait(&set, nullptr, &ts);
    if (sig > 0) return sig;
    if (errno == EINTR) continue;  // another signal; the remaining time is approximate
    return 0;
  }
}

int poll_stop() { return wait_for_stop(0); }

void exit_promptly_on_stop(const char* command) {
  const std::string message = std::string("earmag ") + command + ": interrupted\n";
  std::thread([message] {
    const sigset_t set = stop_set();
    int sig = 0;
    while (sigwait(&set, &sig) != 0) {
    }
    // Only async-signal-safe calls from here: the other threads are mid-work.
    const ssize_t ignored = ::write(2, message.data(), message.size());
    (void)ignored;
    ::_exit(kExitInterrupted);
  }).detach();
}

}  // namespace earmag::cli

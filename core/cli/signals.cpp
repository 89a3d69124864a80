#include "cli/signals.h"

#include <signal.h>

#include <cerrno>
#include <cmath>
#include <ctime>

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

}  // namespace earmag::cli

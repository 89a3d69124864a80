// `earmag run --config FILE`: run a host until SIGINT/SIGTERM (or --duration).
#include "cli/commands.h"
#include "cli/exit_codes.h"
#include "config/host_config.h"
#include "host/host.h"

#include <spdlog/spdlog.h>

#include <pthread.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <thread>
#include <iostream>

namespace earmag::cli {
namespace {

struct RunOptions {
  std::string config;
  double duration_s = 0;
  std::string host_id;
  int domain_id = -1;
  std::string profile_file;  // overrides host.profile_file
  std::string security_dir;  // overrides host.security
  uint32_t capacity_devices = 0;  // 0: the config's host.capacity
  uint32_t capacity_users = 0;
};

// Takes SIGINT/SIGTERM on its own thread for the whole run, so a signal that
// arrives while the host is still starting (a slow configure, a DDS stall)
// is not lost; a second signal, or a shutdown that hangs, ends the process.
class StopSignals {
 public:
  StopSignals() {
    // Blocked here, before the thread exists: it inherits the mask, so the
    // SIGUSR1 of a destructor that runs at once (a start that fails within
    // milliseconds) cannot reach it unblocked and end the process; and the
    // threads started after (Fast DDS's) leave the signals to sigwait.
    pthread_sigmask(SIG_BLOCK, &stop_set(), nullptr);
    thread_ = std::thread([this] { loop(); });
  }
  ~StopSignals() {
    {
      std::lock_guard<std::mutex> lock(m_);
      done_ = true;
    }
    cv_.notify_all();
    // Wake the sigwait with a signal meant only for this thread.
    pthread_kill(thread_.native_handle(), SIGUSR1);
    thread_.join();
  }
  // Waits up to timeout_s for a stop request; returns the signal or 0.
  int wait(double timeout_s) {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [this] { return signal_ != 0; });
    return signal_;
  }
  int received() {
    std::lock_guard<std::mutex> lock(m_);
    return signal_;
  }

 private:
  static const sigset_t& stop_set() {
    static const sigset_t set = [] {
      sigset_t s;
      sigemptyset(&s);
      sigaddset(&s, SIGINT);
      sigaddset(&s, SIGTERM);
      sigaddset(&s, SIGUSR1);
      return s;
    }();
    return set;
  }

  void loop() {
    for (;;) {
      int sig = 0;
      if (sigwait(&stop_set(), &sig) != 0) continue;
      std::unique_lock<std::mutex> lock(m_);
      if (done_) return;
      if (sig == SIGUSR1) continue;
      if (signal_ != 0) {
        std::fprintf(stderr, "earmag run: second stop signal, exiting without cleanup\n");
        std::_Exit(kExitInterrupted);
      }
      signal_ = sig;
      cv_.notify_all();
      // Shutdown is bounded: a plugin stuck in on_deactivate must not keep a
      // service manager waiting forever.
      if (!cv_.wait_for(lock, std::chrono::seconds(30), [this] { return done_; })) {
        std::fprintf(stderr, "earmag run: shutdown did not finish within 30 s, exiting\n");
        std::_Exit(kExitFailure);
      }
      return;
    }
  }

  std::mutex m_;
  std::condition_variable cv_;
  int signal_ = 0;
  bool done_ = false;
  std::thread thread_;
};

int run(const RunOptions& o) {
  auto cfg = config::load_host_config(o.config);
  if (!cfg) {
    std::cerr << "earmag run: " << cfg.error().message << "\n";
    return kExitConfig;
  }
  if (!o.host_id.empty()) {
    if (o.host_id.size() > 64 || o.host_id.find_first_of(" \t/") != std::string::npos) {
      std::cerr << "earmag run: --host-id must be 1..64 characters without spaces or '/'\n";
      return kExitUsage;
    }
    cfg->host_id = o.host_id;
  }
  if (o.domain_id >= 0) cfg->domain_id = static_cast<uint32_t>(o.domain_id);
  if (!o.profile_file.empty()) cfg->profile_file = std::filesystem::absolute(o.profile_file).string();
  if (!o.security_dir.empty()) cfg->security_dir = std::filesystem::absolute(o.security_dir).string();
  if (o.capacity_devices > 0) {
    cfg->capacity.devices = o.capacity_devices;
    cfg->capacity.users = std::max<uint32_t>(1, (o.capacity_devices + 1) / 2);
  }
  if (o.capacity_users > 0) cfg->capacity.users = o.capacity_users;
  auto failure = host::StartFailure::kNone;
  auto host = host::Host::prepare(*cfg, &failure);
  if (!host) {
    std::cerr << "earmag run: " << host.error().message << "\n";
    return failure == host::StartFailure::kConfig ? kExitConfig : kExitPlugin;
  }
  StopSignals signals;
  if (Status s = (*host)->start(); !s) {
    std::cerr << "earmag run: " << s.message() << "\n";
    return (*host)->failure() == host::StartFailure::kDds ? kExitDds : kExitPlugin;
  }
  spdlog::info("host '{}' running {} plugin(s) from {}; stop with Ctrl-C", cfg->host_id,
               cfg->plugins.size(), cfg->file);
  const auto start = std::chrono::steady_clock::now();
  int sig = signals.received();
  while (sig == 0) {
    double wait = cfg->diagnostics_period_s;
    if (o.duration_s > 0) {
      const double left =
          o.duration_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (left <= 0) break;
      wait = std::min(wait, left);
    }
    sig = signals.wait(wait);
    (*host)->check_watchdog();
    (*host)->publish_diagnostics();
  }
  spdlog::info("host '{}' stopping ({})", cfg->host_id,
               sig != 0 ? (sig == SIGINT ? "SIGINT" : "SIGTERM") : "duration reached");
  (*host)->stop();
  spdlog::info("host '{}' stopped cleanly", cfg->host_id);
  return kExitOk;
}

}  // namespace

void add_run_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<RunOptions>();
  CLI::App* cmd = app.add_subcommand("run", "Run a host: load the configured plugins and serve DDS");
  cmd->add_option("-c,--config", opts->config, "host configuration (YAML)")->required();
  cmd->add_option("--duration", opts->duration_s, "stop after this many seconds (0: until SIGINT/SIGTERM)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--host-id", opts->host_id, "override host.id from the config");
  cmd->add_option("--domain", opts->domain_id, "override host.domain_id from the config")
      ->check(CLI::Range(0, 232));
  cmd->add_option("--profile", opts->profile_file, "override host.profile_file (a Fast DDS XML profile file)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--security", opts->security_dir,
                  "override host.security: the DDS Security identity directory (earmag security add ... --role gateway)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--capacity-devices", opts->capacity_devices,
                  "override host.capacity.devices (users follow at half unless given)")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--capacity-users", opts->capacity_users, "override host.capacity.users")
      ->check(CLI::Range(1, 100000));
  cmd->callback([opts, exit_code] { *exit_code = run(*opts); });
}

}  // namespace earmag::cli

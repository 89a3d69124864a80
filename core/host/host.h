// The earmag host: one process, one DDS participant, many stage plugins.
//
// Host::prepare does everything that can fail because of the configuration —
// loading every plugin library and checking its parameters — before any DDS
// entity exists, so a bad config fails fast with file:line. Host::start then
// creates the participant from the configured profile, configures and
// activates each plugin in config order. While running, the host publishes
// each instance's diagnostics every period. Host::stop shuts down in the one
// safe order: deactivate and clean up every plugin, close every endpoint,
// delete the participant, destroy the plugin objects, and only then unload
// the libraries (Fast DDS crashes if code it calls is unloaded first).
//
// Host::start_with runs the same plugins on a runtime the caller owns instead
// of DDS: lockstep replay (core/replay) hands in an in-process transport, a
// manual clock and sample-time timers, and gets inline execution, so the
// plugins a gateway runs are the plugins a replay runs.
#pragma once

#include "config/host_config.h"
#include "dds/dds_context.h"
#include "dds/typed_endpoints.h"
#include "host/clock.h"
#include "host/dds_transport.h"
#include "host/plugin_instance.h"
#include "host/plugin_library.h"
#include "host/timer_service.h"
#include "util/result.h"

#include <map>
#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace earmag::host {

// Why a host could not start; the CLI maps these to exit codes.
enum class StartFailure { kNone, kConfig, kPlugin, kDds };

// What a host runs on when it does not create its own DDS participant. Not
// owned; everything must outlive the host's stop().
struct HostRuntime {
  Transport* transport = nullptr;
  const Clock* clock = nullptr;
  TimerService* timers = nullptr;
  bool inline_execution = false;  // see HostServices
};

class Host {
 public:
  // failure (optional) says whether the config (kConfig: parameters, remaps)
  // or a plugin library (kPlugin) was at fault.
  static Result<std::unique_ptr<Host>> prepare(const config::HostConfig& config,
                                               StartFailure* failure = nullptr);
  ~Host();
  Host(const Host&) = delete;
  Host& operator=(const Host&) = delete;

  // Creates the participant and brings every plugin to ACTIVE. On failure the
  // host is stopped and failure() says which kind.
  Status start();
  // Brings every plugin to ACTIVE on the given runtime (no DDS).
  Status start_with(const HostRuntime& runtime);
  StartFailure failure() const { return failure_; }
  // Every plugin's Diagnostics and, live, every input topic's IngressDiagnostics.
  void publish_diagnostics();
  // The watchdog (host.watchdog_s): isolates instances whose callback has not
  // returned for that long. `earmag run` calls it every diagnostics period.
  void check_watchdog();
  // Logs what was lost so far (DDS, capacity, packet gaps, plugin queues), or that nothing was.
  void report_loss() const;
  void stop();

  const config::HostConfig& config() const { return config_; }
  const std::vector<std::unique_ptr<PluginInstance>>& instances() const { return instances_; }

 private:
  struct Prepared {
    std::shared_ptr<PluginLibrary> library;
    std::vector<std::pair<std::string, std::string>> params;
  };
  explicit Host(config::HostConfig config) : config_(std::move(config)) {}
  Status start_plugins(const HostRuntime& runtime);
  void publish_ingress_diagnostics();

  config::HostConfig config_;
  std::vector<Prepared> prepared_;  // parallel to config_.plugins
  SystemClock system_clock_;
  const Clock* clock_ = &system_clock_;
  int64_t started_ns_ = 0;
  StartFailure failure_ = StartFailure::kNone;
  // Declaration order is destruction order in reverse: instances and the
  // diagnostics writer go before the transport and the context.
  std::unique_ptr<dds::DdsContext> dds_;
  std::unique_ptr<DdsTransport> dds_transport_;
  std::unique_ptr<TimerService> live_timers_;
  std::unique_ptr<Executor> executor_;  // live: the strands' workers (host.workers)
  // host.authority by DDS topic (HostServices::authority), resolved once by prepare().
  std::map<std::string, std::string> authority_;
  TimerService* timers_ = nullptr;
  std::unique_ptr<TransportWriter> diagnostics_;
  std::unique_ptr<TransportWriter> ingress_diagnostics_;
  std::vector<std::unique_ptr<PluginInstance>> instances_;
  bool stopped_ = false;
};

}  // namespace earmag::host

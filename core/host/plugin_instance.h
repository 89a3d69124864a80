// One configured plugin instance inside a host: its lifecycle, its strand, its
// endpoints and its counters.
//
// The instance is the host's side of the C ABI. It implements earmag_host_api
// for the plugin, runs every call into the plugin on the instance's strand,
// suppresses outputs until the plugin is active, and isolates a plugin whose
// callback fails: the instance goes to PLUGIN_ERROR, stops receiving, and the
// failure is counted and kept for diagnostics while the rest of the host runs.
//
// Lifecycle (like ROS 2 managed nodes):
//   UNCONFIGURED --configure--> INACTIVE --activate--> ACTIVE
//   ACTIVE --deactivate--> INACTIVE --cleanup--> UNCONFIGURED; any failure -> ERROR
// shutdown() takes the instance from any state to FINALIZED: deactivate and
// cleanup as needed, then every endpoint is closed. destroy_plugin() then
// releases the plugin's object; only after that may the library be unloaded.
#pragma once

#include "dds/topic_names.h"
#include "earmag/messages.hpp"
#include "earmag/plugin_abi.h"
#include "host/clock.h"
#include "host/executor.h"
#include "host/plugin_library.h"
#include "host/strand.h"
#include "host/timer_service.h"
#include "host/transport.h"
#include "util/result.h"

#include <atomic>
#include <cstdint>
#include <map>
#include <set>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace earmag::host {

// What the host shares with its instances; outlives them.
struct HostServices {
  Transport* transport = nullptr;
  const Clock* clock = nullptr;
  TimerService* timers = nullptr;  // may be null where timers are driven otherwise
  Executor* executor = nullptr;    // strands run here; null: a thread per instance
  dds::TopicNames topics;
  uint32_t queue_capacity = 4096;
  // Lockstep replay: every call into the plugin runs on the delivering thread,
  // at once (inline strands), instead of on the instance's own thread.
  bool inline_execution = false;
  // The config's host-wide settings ("site.latitude_deg" -> text), every one
  // declared, for earmag_host_api.host_setting; null: none.
  const std::map<std::string, std::string>* host_settings = nullptr;
  // host.authority, resolved: DDS topic -> the one writer tag (plugin instance)
  // whose samples this host's plugins may read on it; others are refused and
  // counted by source ("host:unauthorized:<writer>"). Null or absent: any writer.
  const std::map<std::string, std::string>* authority = nullptr;
};

struct InstanceSnapshot {
  msg::PluginState state = msg::PLUGIN_UNCONFIGURED;
  uint64_t received = 0;
  uint64_t published = 0;
  uint64_t suppressed = 0;
  uint64_t dropped = 0;
  uint64_t errors = 0;
  std::map<std::string, uint64_t> rejected;  // plugin reasons, and "host:*" drop reasons
  std::string last_error;
};

class PluginInstance {
 public:
  PluginInstance(std::string name, std::shared_ptr<PluginLibrary> library, HostServices services,
                 std::map<std::string, std::string> remaps);
  ~PluginInstance();
  PluginInstance(const PluginInstance&) = delete;
  PluginInstance& operator=(const PluginInstance&) = delete;

  // Creates the plugin object and configures it with resolved parameters.
  Status configure(const std::vector<std::pair<std::string, std::string>>& params);
  Status activate();
  Status deactivate();
  Status cleanup();
  // From any state: deactivate/cleanup as needed, stop the strand, close endpoints.
  void shutdown();
  // Destroys the plugin object. Call after shutdown(), before unloading the library.
  // Not for a hung instance (hung()): its owner must leak it, and its library.
  void destroy_plugin();

  // The watchdog (host.watchdog_s): when a plugin call has been running for
  // more than limit_ns (steady clock), the instance is hung: ERROR with the
  // callback named, its timers and queue dropped, and its thread given up
  // (the executor starts another worker), so the host and the other plugins
  // go on. A hung instance is never called again, nor destroyed: the call may
  // still be running. Returns true when this check found it hung.
  bool watchdog(int64_t now_steady_ns, int64_t limit_ns);
  bool hung() const { return hung_.load(); }

  msg::PluginState state() const { return static_cast<msg::PluginState>(state_.load()); }
  InstanceSnapshot snapshot() const;
  const std::string& name() const { return name_; }
  const PluginLibrary& library() const { return *library_; }
  // The DDS topics this instance reads and writes (resolved names).
  std::vector<std::string> input_topics() const;
  std::vector<std::string> output_topics() const;

  // Queue one sample for reader as if it came from the transport (used by
  // tests; samples arrive through the transport, shared between the readers).
  void deliver(earmag_handle reader, const std::vector<uint8_t>& cdr, int64_t source_time_ns);
  void deliver(earmag_handle reader, Payload cdr, int64_t source_time_ns);

 private:
  struct ReaderSlot {
    std::string topic;
    std::unique_ptr<TransportReader> reader;
  };
  struct WriterSlot {
    std::string topic;
    std::unique_ptr<TransportWriter> writer;
  };

  // Calls into the plugin, turning an escaping exception into EARMAG_FAILED
  // with its message pending. Clears the pending error first.
  template <typename Fn>
  int call_plugin(const char* what, Fn&& fn);
  // One lifecycle call (on the strand); on failure returns the plugin's message.
  Status lifecycle(const char* what, int (*call)(void*));
  void close_endpoints();
  void release_plugin();
  void on_callback_failure(const char* what);
  // A sample on a topic with an authority, from another writer (host.authority).
  void refuse_unauthorized(const std::string& topic, const std::string& writer, const std::string& authority);
  void count(const std::string& reason);
  std::string take_pending_error();
  const earmag_port_decl* find_port(bool output, const char* topic, const char* type,
                                    std::string* error) const;

  // earmag_host_api
  static int api_open_reader(void* ctx, const char* topic, const char* type, earmag_handle* out);
  static int api_open_writer(void* ctx, const char* topic, const char* type, earmag_handle* out);
  static int api_write(void* ctx, earmag_handle writer, const uint8_t* cdr, size_t size);
  static int64_t api_now_ns(void* ctx);
  static int api_add_timer(void* ctx, int64_t period_ns, earmag_handle* out);
  static void api_count_reject(void* ctx, const char* reason);
  static void api_log(void* ctx, int level, const char* message);
  static void api_set_error(void* ctx, const char* message);
  static const char* api_instance_name(void* ctx);
  static const char* api_host_setting(void* ctx, const char* name);

  const std::string name_;
  std::shared_ptr<PluginLibrary> library_;
  const earmag_plugin_v1& table_;
  HostServices services_;
  dds::TopicNames topics_;
  earmag_host_api api_{};
  void* plugin_ = nullptr;
  Strand strand_;

  std::atomic<int> state_{msg::PLUGIN_UNCONFIGURED};
  // The plugin call in progress, for the watchdog: since when (steady ns, 0
  // when none) and which callback.
  std::atomic<int64_t> call_since_ns_{0};
  std::atomic<const char*> call_what_{nullptr};
  std::atomic<bool> hung_{false};
  std::atomic<uint64_t> received_{0}, published_{0}, suppressed_{0}, dropped_{0}, errors_{0};

  mutable std::mutex mutex_;  // guards the members below
  std::map<std::string, uint64_t> rejected_;
  std::string last_error_;
  std::string pending_error_;
  std::map<earmag_handle, ReaderSlot> readers_;
  std::map<earmag_handle, WriterSlot> writers_;
  earmag_handle next_handle_ = 1;
  std::set<std::string> unauthorized_logged_;  // writers already named in the log (bounded)
};

}  // namespace earmag::host

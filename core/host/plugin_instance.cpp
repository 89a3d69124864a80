#include "host/plugin_instance.h"

#include <spdlog/spdlog.h>

#include <cstring>

namespace earmag::host {
namespace {

// Diagnostics carry at most this many reasons; the rest are summed into one.
constexpr size_t kMaxReasons = 31;
constexpr size_t kMaxReasonLength = 47;
constexpr size_t kMaxErrorLength = 1024;

const char* state_name(int s) {
  switch (s) {
    case msg::PLUGIN_UNCONFIGURED: return "unconfigured";
    case msg::PLUGIN_INACTIVE: return "inactive";
    case msg::PLUGIN_ACTIVE: return "active";
    case msg::PLUGIN_ERROR: return "error";
    case msg::PLUGIN_FINALIZED: return "finalized";
    default: return "unknown";
  }
}

}  // namespace

PluginInstance::PluginInstance(std::string name, std::shared_ptr<PluginLibrary> library,
                               HostServices services, std::map<std::string, std::string> remaps)
    : name_(std::move(name)),
      library_(std::move(library)),
      table_(library_->table()),
      services_(std::move(services)),
      topics_(services_.topics.with_remaps(remaps)),
      strand_(services_.queue_capacity,
              services_.inline_execution ? Strand::Mode::kInline
              : services_.executor       ? Strand::Mode::kPooled
                                         : Strand::Mode::kThreaded,
              services_.executor) {
  api_.abi_version = EARMAG_PLUGIN_ABI_VERSION;
  api_.struct_size = sizeof(earmag_host_api);
  api_.ctx = this;
  api_.open_reader = &api_open_reader;
  api_.open_writer = &api_open_writer;
  api_.write = &api_write;
  api_.now_ns = &api_now_ns;
  api_.add_timer = &api_add_timer;
  api_.count_reject = &api_count_reject;
  api_.log = &api_log;
  api_.set_error = &api_set_error;
  api_.instance_name = &api_instance_name;
  api_.host_setting = &api_host_setting;
}

PluginInstance::~PluginInstance() {
  shutdown();
  destroy_plugin();
}

std::string PluginInstance::take_pending_error() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string e = std::move(pending_error_);
  pending_error_.clear();
  return e;
}

void PluginInstance::count(const std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string r = reason.substr(0, kMaxReasonLength);
  if (rejected_.count(r) == 0 && rejected_.size() >= kMaxReasons) r = "other";
  ++rejected_[r];
}

template <typename Fn>
int PluginInstance::call_plugin(const char* what, Fn&& fn) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_error_.clear();  // this call's detail only, never an earlier one's
  }
  struct InCall {  // what the watchdog sees, for exactly the call's duration
    PluginInstance* self;
    InCall(PluginInstance* s, const char* w) : self(s) {
      self->call_what_.store(w);
      self->call_since_ns_.store(monotonic_ns());
    }
    ~InCall() { self->call_since_ns_.store(0); }
  } in_call(this, what);
  // The SDK catches its own exceptions; a plugin written against the C ABI in
  // C++ might not, and nothing may unwind through the host's threads.
  try {
    return fn();
  } catch (const std::exception& e) {
    api_set_error(this, (std::string(what) + ": " + e.what()).c_str());
  } catch (...) {
    api_set_error(this, (std::string(what) + ": unknown exception").c_str());
  }
  return EARMAG_FAILED;
}

void PluginInstance::close_endpoints() {
  if (services_.timers != nullptr) services_.timers->remove_owner(this);
  std::map<earmag_handle, ReaderSlot> readers;
  std::map<earmag_handle, WriterSlot> writers;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    readers.swap(readers_);
    writers.swap(writers_);
  }
  // Destroyed outside the lock: a reader's destructor waits for its callback.
  readers.clear();
  writers.clear();
}

void PluginInstance::release_plugin() {
  if (plugin_ == nullptr) return;
  void* p = plugin_;
  plugin_ = nullptr;
  call_plugin("destroy", [&] {
    table_.destroy(p);
    return EARMAG_OK;
  });
}

Status PluginInstance::configure(const std::vector<std::pair<std::string, std::string>>& params) {
  if (state() != msg::PLUGIN_UNCONFIGURED)
    return make_error("plugin '" + name_ + "': configure in state " + state_name(state_));
  Status result;
  strand_.run_sync([&] {
    if (plugin_ == nullptr) {
      call_plugin("create", [&] {
        plugin_ = table_.create(&api_);
        return plugin_ != nullptr ? EARMAG_OK : EARMAG_FAILED;
      });
      if (plugin_ == nullptr) {
        const std::string why = take_pending_error();
        result = make_error("plugin '" + name_ + "' (" + table_.name + "): create failed" +
                            (why.empty() ? "" : ": " + why));
        return;
      }
    }
    std::vector<earmag_param> raw;
    raw.reserve(params.size());
    for (const auto& [k, v] : params) raw.push_back(earmag_param{k.c_str(), v.c_str()});
    const int rc = call_plugin("configure", [&] {
      return table_.configure(plugin_, raw.data(), static_cast<uint32_t>(raw.size()));
    });
    if (rc != EARMAG_OK) {
      const std::string why = take_pending_error();
      result = make_error("plugin '" + name_ + "' (" + table_.name + "): configure failed" +
                          (why.empty() ? "" : ": " + why));
      // Nothing of a refused configuration survives: endpoints, timers, object.
      close_endpoints();
      release_plugin();
      return;
    }
    state_ = msg::PLUGIN_INACTIVE;
  });
  if (!result) {
    std::lock_guard<std::mutex> lock(mutex_);
    last_error_ = result.message();
  }
  return result;
}

Status PluginInstance::lifecycle(const char* what, int (*call)(void*)) {
  const int rc = call_plugin(what, [&] { return call(plugin_); });
  if (rc == EARMAG_OK) return Status::Ok();
  const std::string why = take_pending_error();
  return make_error("plugin '" + name_ + "' (" + table_.name + "): " + what + " failed" +
                    (why.empty() ? "" : ": " + why));
}

Status PluginInstance::activate() {
  if (state() != msg::PLUGIN_INACTIVE)
    return make_error("plugin '" + name_ + "': activate in state " + state_name(state_));
  Status s;
  strand_.run_sync([&] {
    // Active before on_activate, so what the plugin publishes there (a restored
    // calibration, say) goes out; on the strand, so no sample overtakes it.
    state_ = msg::PLUGIN_ACTIVE;
    s = lifecycle("activate", table_.activate);
  });
  if (!s) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_error_ = s.message();
    }
    ++errors_;
    state_ = msg::PLUGIN_ERROR;
    return s;
  }
  // Only now let samples in: those published while this plugin was configured
  // but not yet active (durable calibrations, above all) arrive on enable.
  std::vector<TransportReader*> readers;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto& [id, slot] : readers_) readers.push_back(slot.reader.get());
  }
  for (TransportReader* r : readers)
    if (Status e = r->enable(); !e) return e;
  return Status::Ok();
}

Status PluginInstance::deactivate() {
  if (state() != msg::PLUGIN_ACTIVE)
    return make_error("plugin '" + name_ + "': deactivate in state " + state_name(state_));
  Status s;
  strand_.run_sync([&] {
    state_ = msg::PLUGIN_INACTIVE;  // outputs suppressed, timers idle, inputs dropped from here on
    s = lifecycle("deactivate", table_.deactivate);
  });
  return s;
}

Status PluginInstance::cleanup() {
  if (state() != msg::PLUGIN_INACTIVE)
    return make_error("plugin '" + name_ + "': cleanup in state " + state_name(state_));
  Status s;
  strand_.run_sync([&] { s = lifecycle("cleanup", table_.cleanup); });
  // Back to a fresh start: a later configure opens its endpoints anew and
  // finds a new plugin object, not the old one's subscriptions.
  close_endpoints();
  strand_.run_sync([&] { release_plugin(); });
  state_ = msg::PLUGIN_UNCONFIGURED;
  return s;
}

void PluginInstance::shutdown() {
  if (state() == msg::PLUGIN_FINALIZED) return;
  if (hung()) {
    // No lifecycle call can reach it: its strand is inside the hung call.
    state_ = msg::PLUGIN_FINALIZED;
    close_endpoints();
    return;
  }
  if (state() == msg::PLUGIN_ACTIVE) {
    if (Status s = deactivate(); !s) spdlog::warn("{}", s.message());
  }
  if (state() == msg::PLUGIN_INACTIVE) {
    if (Status s = cleanup(); !s) spdlog::warn("{}", s.message());
  }
  state_ = msg::PLUGIN_FINALIZED;
  const size_t discarded = strand_.stop();
  if (discarded > 0) {
    dropped_ += discarded;
    std::lock_guard<std::mutex> lock(mutex_);
    rejected_["host:shutdown"] += discarded;
  }
  // Endpoints go before the plugin object and long before the library.
  close_endpoints();
}

bool PluginInstance::watchdog(int64_t now_steady_ns, int64_t limit_ns) {
  const int64_t since = call_since_ns_.load();
  if (limit_ns <= 0 || since == 0 || now_steady_ns - since <= limit_ns || hung_.load()) return false;
  const char* what = call_what_.load();
  const std::string why = fmt::format("{} has not returned for {:.1f} s (host.watchdog_s {:.1f}): hung, isolated",
                                      what != nullptr ? what : "a callback", (now_steady_ns - since) * 1e-9,
                                      limit_ns * 1e-9);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last_error_ = why;
  }
  ++errors_;
  hung_ = true;
  if (services_.timers != nullptr) services_.timers->remove_owner(this);
  const std::thread::id stuck = strand_.running_thread();
  if (const size_t discarded = strand_.abandon(); discarded > 0) {
    dropped_ += discarded;
    std::lock_guard<std::mutex> lock(mutex_);
    rejected_["host:in_error"] += discarded;
  }
  if (services_.executor != nullptr) services_.executor->replace_worker(stuck);
  spdlog::error("plugin '{}' ({}): {}; the host and the other plugins go on", name_, table_.name, why);
  state_ = msg::PLUGIN_ERROR;
  return true;
}

void PluginInstance::destroy_plugin() {
  if (hung()) return;  // the hung call may still use the plugin object
  if (state() != msg::PLUGIN_FINALIZED) shutdown();
  release_plugin();  // the strand is stopped: this thread is the only one left
}

InstanceSnapshot PluginInstance::snapshot() const {
  InstanceSnapshot s;
  s.state = state();
  s.received = received_;
  s.published = published_;
  s.suppressed = suppressed_;
  s.dropped = dropped_;
  s.errors = errors_;
  std::lock_guard<std::mutex> lock(mutex_);
  s.rejected = rejected_;
  uint64_t lost = 0;
  for (const auto& [id, slot] : readers_) lost += slot.reader ? slot.reader->lost() : 0;
  if (lost > 0) s.rejected["host:dds_lost"] = lost;
  s.last_error = last_error_;
  return s;
}

std::vector<std::string> PluginInstance::input_topics() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out;
  for (const auto& [id, slot] : readers_) out.push_back(slot.topic);
  return out;
}

std::vector<std::string> PluginInstance::output_topics() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out;
  for (const auto& [id, slot] : writers_) out.push_back(slot.topic);
  return out;
}

void PluginInstance::on_callback_failure(const char* what) {
  std::string why = take_pending_error();
  if (why.empty()) why = std::string(what) + " failed without a message";
  // The record first, the state last: whoever sees ERROR also sees why.
  {
    std::lock_guard<std::mutex> lock(mutex_);
    last_error_ = why;
  }
  ++errors_;
  if (services_.timers != nullptr) services_.timers->remove_owner(this);
  spdlog::error("plugin '{}' ({}) isolated after a failing callback: {}", name_, table_.name, why);
  state_ = msg::PLUGIN_ERROR;
}

void PluginInstance::refuse_unauthorized(const std::string& topic, const std::string& writer,
                                        const std::string& authority) {
  count("host:unauthorized:" + writer);
  constexpr size_t kLoggedWriters = 64;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (unauthorized_logged_.size() >= kLoggedWriters || !unauthorized_logged_.insert(writer).second) return;
  }
  spdlog::warn("plugin '{}': refused a sample on {} from writer '{}': host.authority accepts '{}' only",
               name_, topic, writer, authority);
}

void PluginInstance::deliver(earmag_handle reader, const std::vector<uint8_t>& cdr, int64_t source_time_ns) {
  deliver(reader, std::make_shared<const std::vector<uint8_t>>(cdr), source_time_ns);
}

void PluginInstance::deliver(earmag_handle reader, Payload cdr, int64_t source_time_ns) {
  const int s = state_.load();
  if (s != msg::PLUGIN_ACTIVE) {
    ++dropped_;
    count(s == msg::PLUGIN_ERROR ? "host:in_error" : "host:inactive");
    return;
  }
  const int64_t received_at = services_.clock->now_ns();
  const bool queued = strand_.post([this, reader, bytes = std::move(cdr), source_time_ns, received_at] {
    if (state_.load() != msg::PLUGIN_ACTIVE) {
      ++dropped_;
      count(state_.load() == msg::PLUGIN_ERROR ? "host:in_error" : "host:inactive");
      return;
    }
    ++received_;
    const earmag_sample_info info{source_time_ns, received_at};
    if (call_plugin("on_data", [&] {
          return table_.on_data(plugin_, reader, bytes->data(), bytes->size(), &info);
        }) != EARMAG_OK)
      on_callback_failure("on_data");
  });
  if (!queued) {
    ++dropped_;
    count("host:queue_full");
  }
}

const earmag_port_decl* PluginInstance::find_port(bool output, const char* topic, const char* type,
                                                  std::string* error) const {
  const earmag_port_decl* ports = output ? table_.outputs : table_.inputs;
  const uint32_t n = output ? table_.output_count : table_.input_count;
  std::string declared;
  for (uint32_t i = 0; i < n; ++i) {
    if (std::strcmp(ports[i].topic, topic) == 0) {
      if (std::strcmp(ports[i].type_name, type) == 0) return &ports[i];
      *error = std::string("declared ") + (output ? "output '" : "input '") + topic +
               "' carries " + ports[i].type_name + ", not " + type;
      return nullptr;
    }
    declared += (declared.empty() ? "" : ", ") + std::string(ports[i].topic);
  }
  *error = std::string("'") + topic + "' is not a declared " + (output ? "output" : "input") +
           " of " + table_.name + " (declared: " + (declared.empty() ? "none" : declared) + ")";
  return nullptr;
}

// ---- earmag_host_api ---------------------------------------------------------
// These run inside plugin calls, on the instance's strand. Nothing may throw
// across the C boundary, hence the catch-alls.

int PluginInstance::api_open_reader(void* ctx, const char* topic, const char* type,
                                    earmag_handle* out) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    if (topic == nullptr || type == nullptr || out == nullptr) {
      api_set_error(ctx, "open_reader: null argument");
      return EARMAG_FAILED;
    }
    std::string error;
    if (self->find_port(false, topic, type, &error) == nullptr) {
      api_set_error(ctx, error.c_str());
      return EARMAG_FAILED;
    }
    const std::string resolved = self->topics_.resolve(topic);
    earmag_handle id = 0;
    {
      std::lock_guard<std::mutex> lock(self->mutex_);
      id = self->next_handle_++;
    }
    std::string authority;
    if (self->services_.authority != nullptr)
      if (auto a = self->services_.authority->find(resolved); a != self->services_.authority->end())
        authority = a->second;
    auto reader = self->services_.transport->open_reader(
        resolved, type,
        [self, id, resolved, authority](const Payload& cdr, int64_t t, const std::string& writer) {
          if (!authority.empty() && writer != authority) {
            self->refuse_unauthorized(resolved, writer, authority);
            return;
          }
          self->deliver(id, cdr, t);
        });
    if (!reader) {
      api_set_error(ctx, reader.error().message.c_str());
      return EARMAG_FAILED;
    }
    std::lock_guard<std::mutex> lock(self->mutex_);
    self->readers_[id] = ReaderSlot{resolved, std::move(*reader)};
    *out = id;
    return EARMAG_OK;
  } catch (const std::exception& e) {
    api_set_error(ctx, e.what());
    return EARMAG_FAILED;
  }
}

int PluginInstance::api_open_writer(void* ctx, const char* topic, const char* type,
                                    earmag_handle* out) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    if (topic == nullptr || type == nullptr || out == nullptr) {
      api_set_error(ctx, "open_writer: null argument");
      return EARMAG_FAILED;
    }
    std::string error;
    if (self->find_port(true, topic, type, &error) == nullptr) {
      api_set_error(ctx, error.c_str());
      return EARMAG_FAILED;
    }
    const std::string resolved = self->topics_.resolve(topic);
    auto writer = self->services_.transport->open_writer(resolved, type, self->name_);
    if (!writer) {
      api_set_error(ctx, writer.error().message.c_str());
      return EARMAG_FAILED;
    }
    std::lock_guard<std::mutex> lock(self->mutex_);
    const earmag_handle id = self->next_handle_++;
    self->writers_[id] = WriterSlot{resolved, std::move(*writer)};
    *out = id;
    return EARMAG_OK;
  } catch (const std::exception& e) {
    api_set_error(ctx, e.what());
    return EARMAG_FAILED;
  }
}

int PluginInstance::api_write(void* ctx, earmag_handle writer, const uint8_t* cdr, size_t size) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    TransportWriter* w = nullptr;
    {
      std::lock_guard<std::mutex> lock(self->mutex_);
      auto it = self->writers_.find(writer);
      if (it != self->writers_.end()) w = it->second.writer.get();
    }
    if (w == nullptr) {
      api_set_error(ctx, ("write on unknown writer handle " + std::to_string(writer)).c_str());
      return EARMAG_FAILED;
    }
    if (self->state() != msg::PLUGIN_ACTIVE) {
      ++self->suppressed_;
      return EARMAG_OK;
    }
    if (cdr == nullptr || size < 4) {
      api_set_error(ctx, "write: empty or truncated CDR buffer");
      return EARMAG_FAILED;
    }
    if (Status s = w->write(cdr, size); !s) {
      self->count("host:write_failed");
      api_set_error(ctx, s.message().c_str());
      return EARMAG_FAILED;
    }
    ++self->published_;
    return EARMAG_OK;
  } catch (const std::exception& e) {
    api_set_error(ctx, e.what());
    return EARMAG_FAILED;
  }
}

int64_t PluginInstance::api_now_ns(void* ctx) {
  return static_cast<PluginInstance*>(ctx)->services_.clock->now_ns();
}

int PluginInstance::api_add_timer(void* ctx, int64_t period_ns, earmag_handle* out) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    if (out == nullptr || period_ns < TimerService::kMinPeriodNs || period_ns > TimerService::kMaxPeriodNs) {
      api_set_error(ctx, ("add_timer: period " + std::to_string(period_ns) +
                          " ns is outside [1 ms, 1 day]").c_str());
      return EARMAG_FAILED;
    }
    if (self->services_.timers == nullptr) {
      api_set_error(ctx, "add_timer: this host has no timer service");
      return EARMAG_FAILED;
    }
    earmag_handle id = 0;
    {
      std::lock_guard<std::mutex> lock(self->mutex_);
      id = self->next_handle_++;
    }
    self->services_.timers->add(self, period_ns, [self, id](int64_t now) {
      if (self->state_.load() != msg::PLUGIN_ACTIVE) return;
      const bool queued = self->strand_.post([self, id, now] {
        if (self->state_.load() != msg::PLUGIN_ACTIVE) return;
        if (self->call_plugin("on_timer", [&] { return self->table_.on_timer(self->plugin_, id, now); }) !=
            EARMAG_OK)
          self->on_callback_failure("on_timer");
      });
      if (!queued) self->count("host:timer_queue_full");
    });
    *out = id;
    return EARMAG_OK;
  } catch (const std::exception& e) {
    api_set_error(ctx, e.what());
    return EARMAG_FAILED;
  }
}

void PluginInstance::api_count_reject(void* ctx, const char* reason) {
  try {
    std::string r = reason != nullptr && reason[0] != '\0' ? reason : "unspecified";
    if (r.rfind("host:", 0) == 0) r = "plugin:" + r;  // "host:" names the host's own drops
    static_cast<PluginInstance*>(ctx)->count(r);
  } catch (...) {
    // Counting must never take the plugin down.
  }
}

void PluginInstance::api_log(void* ctx, int level, const char* message) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    const char* m = message != nullptr ? message : "";
    switch (level) {
      case EARMAG_LOG_DEBUG: spdlog::debug("[{}] {}", self->name_, m); break;
      case EARMAG_LOG_INFO: spdlog::info("[{}] {}", self->name_, m); break;
      case EARMAG_LOG_WARN: spdlog::warn("[{}] {}", self->name_, m); break;
      default: spdlog::error("[{}] {}", self->name_, m); break;
    }
  } catch (...) {
  }
}

void PluginInstance::api_set_error(void* ctx, const char* message) {
  auto* self = static_cast<PluginInstance*>(ctx);
  try {
    std::lock_guard<std::mutex> lock(self->mutex_);
    // Several layers may add detail to one failure (the host's reason, then the
    // SDK's "configure: ..."); keep them all, innermost last.
    const std::string m = message != nullptr ? message : "";
    self->pending_error_ = self->pending_error_.empty() ? m : m + ": " + self->pending_error_;
    if (self->pending_error_.size() > kMaxErrorLength) self->pending_error_.resize(kMaxErrorLength);
  } catch (...) {
  }
}

const char* PluginInstance::api_instance_name(void* ctx) {
  return static_cast<PluginInstance*>(ctx)->name_.c_str();
}

const char* PluginInstance::api_host_setting(void* ctx, const char* name) {
  const auto* settings = static_cast<PluginInstance*>(ctx)->services_.host_settings;
  if (settings == nullptr || name == nullptr) return nullptr;
  auto it = settings->find(name);
  return it == settings->end() ? nullptr : it->second.c_str();
}

}  // namespace earmag::host

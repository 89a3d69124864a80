// A stage plugin under test, in process and deterministic: the host's side of
// the plugin ABI without DDS or threads.
//
// Why: a stage is tested best through the same table the host drives (so the
// parameter declarations, the port declarations, the CDR boundary and the
// lifecycle are what is tested), but without a host process, a DDS domain or
// a wall clock. The harness is that host: a manual clock (time moves only
// when the test moves it, and timers fire as it passes them), an in-process
// transport (deliver() hands CDR bytes to the plugin's reader; publications
// are captured per topic and decoded on request), rejection counters and the
// plugin's log.
//
//   auto plugin = earmag::testing::PluginLibrary::open("build/plugins/libearmag_my_stage.so");
//   earmag::testing::StageHarness h(plugin.table());
//   h.set_time(1'767'225'600'000'000'000);    // the start (UNIX ns), before configure: timers count from it
//   h.set("gain", "2");                       // checked like the host checks a config
//   h.set_host_setting("site.latitude_deg", "-33.9");  // the host config's site: / limits:
//   ASSERT_EQ(h.configure(), "");             // "" or the error the host would report
//   ASSERT_EQ(h.activate(), "");
//   h.deliver("raw/mag", batch);             // a declared input the plugin subscribed to
//   h.advance(500'000'000);                   // timers due meanwhile fire, in time order
//   auto out = h.published<earmag::msg::HeadingBatch>("heading");
//   EXPECT_EQ(h.rejects("nan"), 1u);
//
// Topics are the plugin's logical port names (no namespace or remap: those are
// the host config's). Writes while the instance is not active are suppressed
// and counted, as the host does. Not thread safe; one harness per instance.
// Header-only: include it in a test executable (link earmag::sdk; dlopen is in
// libc on the glibc this is tested with, ${CMAKE_DL_LIBS} elsewhere).
#pragma once

#include "earmag/messages.hpp"
#include "earmag/plugin_abi.h"

#include <dlfcn.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace earmag::testing {

// A plugin shared object opened the way the host opens one: its entry point
// called with this SDK's ABI version. Throws std::runtime_error when the file
// does not load or is not an earmag plugin of this ABI.
class PluginLibrary {
 public:
  static PluginLibrary open(const std::string& path) {
    void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (h == nullptr) throw std::runtime_error("dlopen " + path + ": " + ::dlerror());
    auto* entry = reinterpret_cast<earmag_plugin_entry_fn>(::dlsym(h, EARMAG_PLUGIN_ENTRY_NAME));
    const earmag_plugin_v1* table = entry ? entry(EARMAG_PLUGIN_ABI_VERSION) : nullptr;
    if (table == nullptr || table->abi_version != EARMAG_PLUGIN_ABI_VERSION) {
      ::dlclose(h);
      throw std::runtime_error(path + ": not an earmag plugin of ABI " +
                               std::to_string(EARMAG_PLUGIN_ABI_VERSION));
    }
    return PluginLibrary(h, table);
  }
  PluginLibrary(PluginLibrary&& o) noexcept : handle_(o.handle_), table_(o.table_) { o.handle_ = nullptr; }
  PluginLibrary(const PluginLibrary&) = delete;
  PluginLibrary& operator=(const PluginLibrary&) = delete;
  PluginLibrary& operator=(PluginLibrary&&) = delete;
  ~PluginLibrary() {
    if (handle_ != nullptr) ::dlclose(handle_);
  }
  // Owned by the library; valid while this object lives.
  const earmag_plugin_v1* table() const { return table_; }

 private:
  PluginLibrary(void* h, const earmag_plugin_v1* t) : handle_(h), table_(t) {}
  void* handle_;
  const earmag_plugin_v1* table_;
};

class StageHarness {
 public:
  // table: the plugin's (PluginLibrary::table(), or the entry function of a
  // plugin linked into the test); not owned, must outlive the harness.
  explicit StageHarness(const earmag_plugin_v1* table, std::string instance_name = "test")
      : table_(table), name_(std::move(instance_name)) {
    if (table_ == nullptr) throw std::invalid_argument("StageHarness: null plugin table");
    api_.abi_version = EARMAG_PLUGIN_ABI_VERSION;
    api_.struct_size = sizeof(earmag_host_api);
    api_.ctx = this;
    api_.open_reader = [](void* c, const char* topic, const char* type, earmag_handle* id) {
      return self(c)->open(false, topic, type, id);
    };
    api_.open_writer = [](void* c, const char* topic, const char* type, earmag_handle* id) {
      return self(c)->open(true, topic, type, id);
    };
    api_.write = [](void* c, earmag_handle w, const uint8_t* cdr, size_t size) {
      return self(c)->write(w, cdr, size);
    };
    api_.now_ns = [](void* c) { return self(c)->now_; };
    api_.add_timer = [](void* c, int64_t period, earmag_handle* id) {
      return self(c)->add_timer(period, id);
    };
    api_.count_reject = [](void* c, const char* reason) { ++self(c)->rejects_[reason ? reason : ""]; };
    api_.log = [](void* c, int level, const char* m) {
      self(c)->log_.emplace_back(level, m ? m : "");
    };
    api_.set_error = [](void* c, const char* m) { self(c)->error_ = m ? m : ""; };
    api_.instance_name = [](void* c) { return self(c)->name_.c_str(); };
    api_.host_setting = [](void* c, const char* name) -> const char* {
      auto it = self(c)->host_settings_.find(name ? name : "");
      return it == self(c)->host_settings_.end() ? nullptr : it->second.c_str();
    };
    instance_ = table_->create(&api_);
    if (instance_ == nullptr)
      throw std::runtime_error("create failed: " + (error_.empty() ? std::string("no reason given") : error_));
  }
  StageHarness(const StageHarness&) = delete;
  StageHarness& operator=(const StageHarness&) = delete;
  ~StageHarness() {
    if (active_) table_->deactivate(instance_);
    if (configured_) table_->cleanup(instance_);
    table_->destroy(instance_);
  }

  // --- Parameters and lifecycle. Each returns "" or the error the host would report.

  // Sets a parameter for configure(); checked there against the declarations.
  StageHarness& set(const std::string& name, const std::string& value) {
    params_[name] = value;
    return *this;
  }
  // Sets a host-wide setting ("site.latitude_deg", the host config's site: and
  // limits:) that the plugin reads through its context; unset ones are what a
  // host config without them gives: the plugin's defaults.
  StageHarness& set_host_setting(const std::string& name, const std::string& value) {
    host_settings_[name] = value;
    return *this;
  }
  std::string configure() {
    std::string why = resolve_params();
    if (!why.empty()) return why;
    std::vector<earmag_param> ps;
    for (const auto& [k, v] : resolved_) ps.push_back({k.c_str(), v.c_str()});
    if (table_->configure(instance_, ps.data(), static_cast<uint32_t>(ps.size())) != EARMAG_OK)
      return failure("configure");
    configured_ = true;
    return "";
  }
  std::string activate() {
    // Active before on_activate, as in the host: what the plugin publishes
    // there (a restored calibration, say) goes out.
    active_ = true;
    if (table_->activate(instance_) != EARMAG_OK) {
      active_ = false;
      return failure("activate");
    }
    return "";
  }
  std::string deactivate() {
    active_ = false;
    return table_->deactivate(instance_) == EARMAG_OK ? "" : failure("deactivate");
  }

  // --- The transport.

  // Delivers msg to the reader the plugin opened on topic, stamped with the
  // current time unless source_time_ns is given. "" or the plugin's error
  // (after which the host would isolate the instance).
  template <typename T>
  std::string deliver(const std::string& topic, const T& msg, int64_t source_time_ns = -1) {
    return deliver_cdr(topic, sdk::cdr_encode(msg), source_time_ns);
  }
  std::string deliver_cdr(const std::string& topic, const std::vector<uint8_t>& cdr,
                          int64_t source_time_ns = -1) {
    auto it = readers_.find(topic);
    if (it == readers_.end()) return "the plugin has no reader on '" + topic + "'";
    const earmag_sample_info info{source_time_ns < 0 ? now_ : source_time_ns, now_};
    if (table_->on_data(instance_, it->second, cdr.data(), cdr.size(), &info) != EARMAG_OK)
      return failure("on_data");
    return "";
  }

  // Every message published on topic so far, decoded (throws if one does not decode).
  template <typename T>
  std::vector<T> published(const std::string& topic) const {
    std::vector<T> out;
    auto it = published_.find(topic);
    if (it == published_.end()) return out;
    for (const auto& bytes : it->second) {
      T m;
      if (!sdk::cdr_decode(bytes.data(), bytes.size(), m))
        throw std::runtime_error("a publication on '" + topic + "' does not decode");
      out.push_back(std::move(m));
    }
    return out;
  }
  size_t publication_count(const std::string& topic) const {
    auto it = published_.find(topic);
    return it == published_.end() ? 0 : it->second.size();
  }
  void clear_published() { published_.clear(); }
  // Writes the instance made while not active (the host drops and counts them).
  uint64_t suppressed_writes() const { return suppressed_; }

  // --- The manual clock. Timers fire, in time order, as time passes them.

  int64_t now_ns() const { return now_; }
  // Moves the clock to t (never backwards: a programming error), firing what is due.
  std::string set_time(int64_t t_ns) {
    if (t_ns < now_) throw std::logic_error("StageHarness: time goes backwards");
    // A jump over millions of timer periods (a UNIX time set after configure,
    // from 0) would run for hours: say so instead. Set the start time first.
    uint64_t due = 0;
    for (const auto& [id, tm] : timers_)
      if (tm.due_ns <= t_ns) due += static_cast<uint64_t>((t_ns - tm.due_ns) / tm.period_ns) + 1;
    if (due > kMaxFiringsPerStep)
      throw std::logic_error("StageHarness: the clock would fire " + std::to_string(due) +
                             " timer callbacks at once; set_time() the start before configure()");
    for (;;) {
      Timer* next = nullptr;
      for (auto& [id, tm] : timers_)
        if (tm.due_ns <= t_ns && (next == nullptr || tm.due_ns < next->due_ns)) next = &tm;
      if (next == nullptr) break;
      now_ = next->due_ns;
      next->due_ns += next->period_ns;
      if (table_->on_timer(instance_, next->id, now_) != EARMAG_OK) return failure("on_timer");
    }
    now_ = t_ns;
    return "";
  }
  std::string advance(int64_t dt_ns) { return set_time(now_ + dt_ns); }

  // --- What the instance reported.

  uint64_t rejects(const std::string& reason) const {
    auto it = rejects_.find(reason);
    return it == rejects_.end() ? 0 : it->second;
  }
  const std::map<std::string, uint64_t>& all_rejects() const { return rejects_; }
  uint64_t total_rejects() const {
    uint64_t n = 0;
    for (const auto& [reason, count] : rejects_) n += count;
    return n;
  }
  const std::vector<std::pair<int, std::string>>& log() const { return log_; }
  // The parameters as configure() passed them (every declared one, defaults filled in).
  const std::map<std::string, std::string>& resolved_params() const { return resolved_; }

 private:
  static constexpr uint64_t kMaxFiringsPerStep = 1'000'000;
  struct Timer {
    earmag_handle id;
    int64_t period_ns;
    int64_t due_ns;
  };
  static StageHarness* self(void* c) { return static_cast<StageHarness*>(c); }

  const earmag_port_decl* port(bool writer, const char* topic, const char* type) const {
    const earmag_port_decl* ports = writer ? table_->outputs : table_->inputs;
    const uint32_t n = writer ? table_->output_count : table_->input_count;
    for (uint32_t i = 0; i < n; ++i)
      if (std::string(ports[i].topic) == topic && std::string(ports[i].type_name) == type) return &ports[i];
    return nullptr;
  }
  int open(bool writer, const char* topic, const char* type, earmag_handle* id) {
    if (topic == nullptr || type == nullptr || id == nullptr || port(writer, topic, type) == nullptr) {
      error_ = std::string("'") + (topic ? topic : "") + "' [" + (type ? type : "") + "] is not a declared " +
               (writer ? "output" : "input");
      log_.emplace_back(EARMAG_LOG_ERROR, error_);
      return EARMAG_FAILED;
    }
    *id = ++next_handle_;
    if (writer) writers_[*id] = topic;
    else readers_[topic] = *id;
    return EARMAG_OK;
  }
  int write(earmag_handle w, const uint8_t* cdr, size_t size) {
    auto it = writers_.find(w);
    if (it == writers_.end() || cdr == nullptr) return EARMAG_FAILED;
    if (!active_) {
      ++suppressed_;
      return EARMAG_OK;
    }
    published_[it->second].emplace_back(cdr, cdr + size);
    return EARMAG_OK;
  }
  int add_timer(int64_t period, earmag_handle* id) {
    if (period <= 0 || id == nullptr) return EARMAG_FAILED;
    *id = ++next_handle_;
    timers_[*id] = Timer{*id, period, now_ + period};
    return EARMAG_OK;
  }
  std::string failure(const char* what) {
    std::string e = what;
    e += " failed";
    if (!error_.empty()) e += ": " + error_;
    error_.clear();
    return e;
  }

  // The host's parameter rules: every name declared, values of the declared
  // type and within [min, max] when min <= max; undeclared defaults filled in.
  std::string resolve_params() {
    resolved_.clear();
    for (const auto& [name, value] : params_) {
      const earmag_param_decl* d = nullptr;
      for (uint32_t i = 0; i < table_->param_count; ++i)
        if (name == table_->params[i].name) d = &table_->params[i];
      if (d == nullptr) return "no parameter '" + name + "'";
      std::string why = check_value(*d, value);
      if (!why.empty()) return name + ": " + why;
    }
    for (uint32_t i = 0; i < table_->param_count; ++i) {
      const auto& d = table_->params[i];
      auto it = params_.find(d.name);
      resolved_[d.name] = it != params_.end() ? it->second : (d.default_value ? d.default_value : "");
    }
    return "";
  }
  static std::string check_value(const earmag_param_decl& d, const std::string& v) {
    const bool ranged = d.min_value <= d.max_value;
    char* end = nullptr;
    errno = 0;
    switch (d.type) {
      case EARMAG_PARAM_BOOL:
        return v == "true" || v == "false" ? "" : "'" + v + "' is not true or false";
      case EARMAG_PARAM_INT: {
        const long long x = std::strtoll(v.c_str(), &end, 10);
        if (v.empty() || *end != '\0' || errno != 0) return "'" + v + "' is not an integer";
        if (ranged && (x < d.min_value || x > d.max_value)) return "'" + v + "' is out of range";
        return "";
      }
      case EARMAG_PARAM_DOUBLE: {
        const double x = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != '\0' || !std::isfinite(x)) return "'" + v + "' is not a number";
        if (ranged && (x < d.min_value || x > d.max_value)) return "'" + v + "' is out of range";
        return "";
      }
      case EARMAG_PARAM_STRING:
        return "";
      default:
        return "declared with an unknown type";
    }
  }

  const earmag_plugin_v1* table_;
  std::string name_;
  earmag_host_api api_{};
  void* instance_ = nullptr;
  bool configured_ = false;
  bool active_ = false;
  int64_t now_ = 0;
  earmag_handle next_handle_ = 0;
  std::map<std::string, std::string> params_;
  std::map<std::string, std::string> host_settings_;
  std::map<std::string, std::string> resolved_;
  std::map<std::string, earmag_handle> readers_;
  std::map<earmag_handle, std::string> writers_;
  std::map<earmag_handle, Timer> timers_;
  std::map<std::string, std::vector<std::vector<uint8_t>>> published_;
  std::map<std::string, uint64_t> rejects_;
  std::vector<std::pair<int, std::string>> log_;
  uint64_t suppressed_ = 0;
  std::string error_;
};

}  // namespace earmag::testing

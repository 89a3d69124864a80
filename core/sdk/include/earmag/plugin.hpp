// The earmag plugin SDK: write a stage as a C++ class, register it with one macro.
//
// A stage (event detection, data checks, fitting, heading, ...) is a class
// derived from earmag::sdk::Plugin. The host calls on_configure once with the
// declared parameters resolved, where the plugin subscribes to its inputs and
// advertises its outputs through the Context; then on_activate, after which
// its publications go out. Every callback of one instance runs on one thread at
// a time, so a plugin needs no mutex. Time comes only from ctx.now_ns() (system
// time live, sample time in lockstep replay), which keeps a plugin deterministic
// on a recording.
//
//   class Echo : public earmag::sdk::Plugin {
//    public:
//     void on_configure(earmag::sdk::Context& ctx, const earmag::sdk::Params& p) override {
//       gain_ = p.get_double("gain");
//       out_ = ctx.advertise<earmag::msg::HeadingBatch>("heading");
//       ctx.subscribe<earmag::msg::MagBatch>("raw/mag",
//           [this](const earmag::msg::MagBatch& m, const earmag::sdk::SampleInfo&) { ... });
//     }
//    private:
//     earmag::sdk::Publisher<earmag::msg::HeadingBatch> out_;
//     double gain_ = 1;
//   };
//   static const earmag_param_decl kParams[] = {{"gain", EARMAG_PARAM_DOUBLE, "1.0", 0, 10, "", "..."}};
//   static const earmag_port_decl kInputs[] = {{"raw/mag", "earmag::msg::MagBatch", "..."}};
//   static const earmag_port_decl kOutputs[] = {{"heading", "earmag::msg::HeadingBatch", "..."}};
//   EARMAG_PLUGIN(Echo, "echo", "1.0.0", "What it does", kParams, kInputs, kOutputs)
//
// Errors: throw from a callback (any std::exception) and the SDK reports it to
// the host, which isolates the instance; throw earmag::sdk::ConfigError from
// on_configure to refuse a configuration. Bad input data is not an error: count
// it with ctx.reject("reason") and carry on.
#pragma once

#include "earmag/messages.hpp"
#include "earmag/plugin_abi.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace earmag::sdk {

// Refuses a configuration with a message for the operator.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SampleInfo {
  int64_t source_time_ns = 0;   // DDS source timestamp, UNIX ns
  int64_t receive_time_ns = 0;  // host receive time, UNIX ns
};

// The resolved parameters of one configure call, and the host-wide settings
// (the config's site: and limits:). The host has already validated names, types
// and ranges against the declarations, so a getter only fails (ConfigError) for
// a name the plugin did not declare: a programming error.
class Params {
 public:
  // host: where host_setting() asks; null for none (every setting unset).
  Params(const earmag_param* params, uint32_t count, const earmag_host_api* host = nullptr);
  explicit Params(std::map<std::string, std::string> values) : values_(std::move(values)) {}
  bool has(const std::string& name) const { return values_.count(name) != 0; }
  const std::string& get_string(const std::string& name) const;
  double get_double(const std::string& name) const;
  int64_t get_int(const std::string& name) const;
  bool get_bool(const std::string& name) const;
  // A host-wide setting by dotted name ("site.latitude_deg"), as text; false
  // when the host's config does not set it.
  bool host_setting(const std::string& name, std::string* value) const;

 private:
  std::map<std::string, std::string> values_;
  const earmag_host_api* host_ = nullptr;
};

template <typename T>
class Publisher;

// What a plugin instance can do with the host. Owned by the SDK; valid for the
// lifetime of the instance. Not copyable.
class Context {
 public:
  explicit Context(const earmag_host_api* host) : host_(host) {}
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  // Subscribes to a declared input. Malformed samples are counted as rejected
  // ("malformed_cdr") and never reach the handler. The message the handler
  // gets is valid only during the call: copy what must outlive it.
  template <typename T>
  void subscribe(const std::string& topic,
                 std::function<void(const T&, const SampleInfo&)> handler);

  // Creates a writer on a declared output.
  template <typename T>
  Publisher<T> advertise(const std::string& topic);

  // Calls fn every period_ns on the host clock, serialized with the data callbacks.
  void every(int64_t period_ns, std::function<void(int64_t now_ns)> fn);

  int64_t now_ns() const { return host_->now_ns(host_->ctx); }
  void reject(const char* reason) const { host_->count_reject(host_->ctx, reason); }
  void log(int level, const std::string& message) const {
    host_->log(host_->ctx, level, message.c_str());
  }
  void log_info(const std::string& m) const { log(EARMAG_LOG_INFO, m); }
  void log_warn(const std::string& m) const { log(EARMAG_LOG_WARN, m); }
  std::string instance_name() const { return host_->instance_name(host_->ctx); }

  // Used by the SDK's dispatch; not for plugin code.
  void dispatch_data(earmag_handle reader, const uint8_t* cdr, size_t size,
                     const earmag_sample_info& info) const;
  void dispatch_timer(earmag_handle timer, int64_t now_ns) const;
  const earmag_host_api* host() const { return host_; }

 private:
  using RawHandler = std::function<void(const uint8_t*, size_t, const SampleInfo&)>;
  earmag_handle open(bool writer, const std::string& topic, const char* type_name);

  const earmag_host_api* host_;
  std::map<earmag_handle, RawHandler> readers_;
  std::map<earmag_handle, std::function<void(int64_t)>> timers_;
};

// Publishes messages of one type on one output. Cheap to copy; default-
// constructed it is unbound and publish() throws (a programming error).
template <typename T>
class Publisher {
 public:
  Publisher() = default;
  // Returns false if the host failed to write (DDS error); suppressed writes
  // while the plugin is inactive return true and are counted by the host.
  bool publish(const T& msg) {
    if (host_ == nullptr) throw std::logic_error("Publisher used before advertise()");
    cdr_encode(msg, buffer_);
    return host_->write(host_->ctx, id_, buffer_.data(), buffer_.size()) == EARMAG_OK;
  }

 private:
  friend class Context;
  Publisher(const earmag_host_api* host, earmag_handle id) : host_(host), id_(id) {}
  const earmag_host_api* host_ = nullptr;
  earmag_handle id_ = 0;
  std::vector<uint8_t> buffer_;
};

// Base class of every plugin. Override what you need; defaults do nothing.
class Plugin {
 public:
  virtual ~Plugin() = default;
  virtual void on_configure(Context& ctx, const Params& params) = 0;
  virtual void on_activate() {}
  virtual void on_deactivate() {}
  virtual void on_cleanup() {}
};

template <typename T>
void Context::subscribe(const std::string& topic,
                        std::function<void(const T&, const SampleInfo&)> handler) {
  const earmag_handle id = open(false, topic, MsgTraits<T>::type_name);
  // One message per subscription, decoded into again and again: its sequences
  // keep their storage, so a batch costs no allocation. Safe because an
  // instance's callbacks never run at once; the handler's reference is valid
  // only during the call.
  readers_[id] = [this, h = std::move(handler), msg = T()](const uint8_t* data, size_t size,
                                                           const SampleInfo& info) mutable {
    if (!cdr_decode(data, size, msg)) {
      reject("malformed_cdr");
      return;
    }
    h(msg, info);
  };
}

template <typename T>
Publisher<T> Context::advertise(const std::string& topic) {
  return Publisher<T>(host_, open(true, topic, MsgTraits<T>::type_name));
}

namespace detail {

struct Instance {
  explicit Instance(const earmag_host_api* host) : ctx(host) {}
  Context ctx;
  std::unique_ptr<Plugin> plugin;
};

// Runs fn, turning any exception into EARMAG_FAILED with the message reported.
template <typename Fn>
int guarded(Instance* inst, const char* what, Fn&& fn) noexcept {
  const earmag_host_api* host = inst->ctx.host();
  try {
    fn();
    return EARMAG_OK;
  } catch (const std::exception& e) {
    host->set_error(host->ctx, (std::string(what) + ": " + e.what()).c_str());
  } catch (...) {
    host->set_error(host->ctx, (std::string(what) + ": unknown exception").c_str());
  }
  return EARMAG_FAILED;
}

template <typename P>
earmag_plugin_v1 make_table(const char* name, const char* version, const char* description,
                            const earmag_param_decl* params, uint32_t param_count,
                            const earmag_port_decl* inputs, uint32_t input_count,
                            const earmag_port_decl* outputs, uint32_t output_count,
                            const char* host_settings = nullptr) {
  earmag_plugin_v1 t{};
  t.abi_version = EARMAG_PLUGIN_ABI_VERSION;
  t.struct_size = sizeof(earmag_plugin_v1);
  t.name = name;
  t.version = version;
  t.description = description;
  t.params = params;
  t.param_count = param_count;
  t.inputs = inputs;
  t.input_count = input_count;
  t.outputs = outputs;
  t.output_count = output_count;
  t.host_settings = host_settings;
  t.create = [](const earmag_host_api* host) noexcept -> void* {
    // A host of another ABI, or one whose table is shorter than ours, cannot be
    // called safely; refuse before touching it further.
    if (host == nullptr || host->abi_version != EARMAG_PLUGIN_ABI_VERSION) return nullptr;
    if (host->struct_size < sizeof(earmag_host_api)) {
      // set_error is in every table of this ABI version: say why.
      host->set_error(host->ctx, "the plugin needs a newer host (its SDK's host table is larger than this host's)");
      return nullptr;
    }
    try {
      auto inst = std::make_unique<Instance>(host);
      inst->plugin = std::make_unique<P>();
      return inst.release();
    } catch (const std::exception& e) {
      host->set_error(host->ctx, (std::string("create: ") + e.what()).c_str());
    } catch (...) {
      host->set_error(host->ctx, "create: unknown exception");
    }
    return nullptr;
  };
  t.destroy = [](void* p) noexcept { delete static_cast<Instance*>(p); };
  t.configure = [](void* p, const earmag_param* ps, uint32_t n) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "configure", [&] { inst->plugin->on_configure(inst->ctx, Params(ps, n, inst->ctx.host())); });
  };
  t.activate = [](void* p) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "activate", [&] { inst->plugin->on_activate(); });
  };
  t.deactivate = [](void* p) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "deactivate", [&] { inst->plugin->on_deactivate(); });
  };
  t.cleanup = [](void* p) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "cleanup", [&] { inst->plugin->on_cleanup(); });
  };
  t.on_data = [](void* p, earmag_handle reader, const uint8_t* cdr, size_t size,
                 const earmag_sample_info* info) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "on_data", [&] { inst->ctx.dispatch_data(reader, cdr, size, *info); });
  };
  t.on_timer = [](void* p, earmag_handle timer, int64_t now) noexcept {
    auto* inst = static_cast<Instance*>(p);
    return guarded(inst, "on_timer", [&] { inst->ctx.dispatch_timer(timer, now); });
  };
  return t;
}

}  // namespace detail
}  // namespace earmag::sdk

namespace earmag::sdk::detail {
// A plugin without parameters (or inputs) passes nullptr instead of an array.
template <typename T, size_t N>
constexpr const T* data_of(const T (&a)[N]) { return a; }
template <typename T, size_t N>
constexpr uint32_t count_of(const T (&)[N]) { return static_cast<uint32_t>(N); }
constexpr std::nullptr_t data_of(std::nullptr_t) { return nullptr; }
constexpr uint32_t count_of(std::nullptr_t) { return 0; }
// Host-wide settings come only with a ParamSchema (earmag/params.hpp).
template <typename T, size_t N>
constexpr const char* host_settings_of(const T (&)[N]) { return nullptr; }
constexpr const char* host_settings_of(std::nullptr_t) { return nullptr; }
}  // namespace earmag::sdk::detail

// Registers PluginClass as this shared object's plugin. Use once per library.
// params/inputs/outputs are static arrays of earmag_param_decl / earmag_port_decl,
// or nullptr for none.
#define EARMAG_PLUGIN(PluginClass, name, version, description, params, inputs, outputs)       \
  extern "C" __attribute__((visibility("default"))) const earmag_plugin_v1*                 \
  earmag_plugin_entry(uint32_t host_abi_version) {                                           \
    namespace d = ::earmag::sdk::detail;                                                     \
    static const earmag_plugin_v1 table = d::make_table<PluginClass>(                       \
        name, version, description, d::data_of(params), d::count_of(params),               \
        d::data_of(inputs), d::count_of(inputs), d::data_of(outputs), d::count_of(outputs), \
        d::host_settings_of(params));                                                       \
    /* A host of another ABI gets nothing; it reports the mismatch. */                       \
    return host_abi_version == EARMAG_PLUGIN_ABI_VERSION ? &table : nullptr;                 \
  }

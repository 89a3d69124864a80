// Out-of-line parts of the plugin SDK (compiled into every plugin through the
// earmag_plugin_sdk static library).
#include "earmag/plugin.hpp"

#include <cerrno>
#include <cstdlib>

namespace earmag::sdk {

Params::Params(const earmag_param* params, uint32_t count, const earmag_host_api* host) : host_(host) {
  for (uint32_t i = 0; i < count; ++i) values_[params[i].name] = params[i].value;
}

bool Params::host_setting(const std::string& name, std::string* value) const {
  // The SDK's create() refused a host without host_setting; a null entry is a broken host.
  if (host_ == nullptr || host_->host_setting == nullptr) return false;
  const char* v = host_->host_setting(host_->ctx, name.c_str());
  if (v == nullptr) return false;
  *value = v;
  return true;
}

const std::string& Params::get_string(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) throw ConfigError("parameter '" + name + "' was not declared");
  return it->second;
}

double Params::get_double(const std::string& name) const {
  const std::string& v = get_string(name);
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v.c_str(), &end);
  if (end == v.c_str() || *end != '\0' || errno == ERANGE)
    throw ConfigError("parameter '" + name + "': '" + v + "' is not a number");
  return d;
}

int64_t Params::get_int(const std::string& name) const {
  const std::string& v = get_string(name);
  char* end = nullptr;
  errno = 0;
  const long long i = std::strtoll(v.c_str(), &end, 10);
  if (end == v.c_str() || *end != '\0' || errno == ERANGE)
    throw ConfigError("parameter '" + name + "': '" + v + "' is not an integer");
  return i;
}

bool Params::get_bool(const std::string& name) const {
  const std::string& v = get_string(name);
  if (v == "true") return true;
  if (v == "false") return false;
  throw ConfigError("parameter '" + name + "': '" + v + "' is not true/false");
}

earmag_handle Context::open(bool writer, const std::string& topic, const char* type_name) {
  earmag_handle id = 0;
  const int rc = writer ? host_->open_writer(host_->ctx, topic.c_str(), type_name, &id)
                        : host_->open_reader(host_->ctx, topic.c_str(), type_name, &id);
  // The host has set the error detail; the message here says which call failed.
  if (rc != EARMAG_OK)
    throw ConfigError(std::string(writer ? "cannot advertise '" : "cannot subscribe to '") + topic +
                      "'");
  return id;
}

void Context::every(int64_t period_ns, std::function<void(int64_t)> fn) {
  earmag_handle id = 0;
  if (host_->add_timer(host_->ctx, period_ns, &id) != EARMAG_OK)
    throw ConfigError("cannot create a timer of " + std::to_string(period_ns) + " ns");
  timers_[id] = std::move(fn);
}

void Context::dispatch_data(earmag_handle reader, const uint8_t* cdr, size_t size,
                            const earmag_sample_info& info) const {
  auto it = readers_.find(reader);
  if (it == readers_.end()) {
    reject("unknown_reader");
    return;
  }
  it->second(cdr, size, SampleInfo{info.source_time_ns, info.receive_time_ns});
}

void Context::dispatch_timer(earmag_handle timer, int64_t now_ns) const {
  auto it = timers_.find(timer);
  if (it != timers_.end()) it->second(now_ns);
}

}  // namespace earmag::sdk

#include "host/diagnostics_message.h"

namespace earmag::host {

msg::Diagnostics make_diagnostics(const std::string& host_id, const PluginInstance& instance,
                                  int64_t now_ns, int64_t uptime_ms) {
  const InstanceSnapshot s = instance.snapshot();
  const auto& table = instance.library().table();
  msg::Diagnostics d;
  d.host_id(host_id);
  d.plugin(instance.name());
  d.sample_time_ns(now_ns);
  d.receive_time_ns(now_ns);
  d.library(std::string(table.name).substr(0, 48));
  d.library_version(std::string(table.version).substr(0, 24));
  d.state(s.state);
  d.received(s.received);
  d.published(s.published);
  d.suppressed(s.suppressed);
  d.dropped(s.dropped);
  d.errors(s.errors);
  for (const auto& [reason, count] : s.rejected) {
    if (d.rejected().size() >= 32) break;  // the instance already caps reasons below this
    msg::ReasonCount rc;
    rc.reason(reason.substr(0, 48));
    rc.count(count);
    d.rejected().push_back(rc);
  }
  d.last_error(s.last_error.substr(0, 256));
  d.uptime_ms(static_cast<uint64_t>(uptime_ms < 0 ? 0 : uptime_ms));
  return d;
}

}  // namespace earmag::host

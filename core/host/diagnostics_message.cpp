#include "host/diagnostics_message.h"

#include <utility>
#include <vector>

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
  // The IDL bounds the list at 32: the host's own drop reasons first (they
  // say data was lost), then the plugin's; whatever does not fit is summed
  // into "other" so no count disappears.
  std::vector<std::pair<std::string, uint64_t>> ordered;
  for (const auto& kv : s.rejected)
    if (kv.first.rfind("host:", 0) == 0) ordered.push_back(kv);
  for (const auto& kv : s.rejected)
    if (kv.first.rfind("host:", 0) != 0 && kv.first != "other") ordered.push_back(kv);
  uint64_t other = s.rejected.count("other") ? s.rejected.at("other") : 0;
  constexpr size_t kSlots = 32;
  const size_t keep = ordered.size() + (other > 0 ? 1 : 0) > kSlots ? kSlots - 1 : ordered.size();
  for (size_t i = keep; i < ordered.size(); ++i) other += ordered[i].second;
  ordered.resize(keep);
  if (other > 0) ordered.emplace_back("other", other);
  for (const auto& [reason, count] : ordered) {
    msg::ReasonCount rc;
    rc.reason(reason.substr(0, 48));
    rc.count(count);
    d.rejected().push_back(rc);
  }
  d.last_error(s.last_error.substr(0, 256));
  d.uptime_ms(static_cast<uint64_t>(uptime_ms < 0 ? 0 : uptime_ms));
  return d;
}

msg::Diagnostics make_security_diagnostics(const std::string& host_id, uint64_t refused_participants,
                                           int64_t now_ns, int64_t uptime_ms) {
  msg::Diagnostics d;
  d.host_id(host_id);
  d.plugin("(dds security)");
  d.sample_time_ns(now_ns);
  d.receive_time_ns(now_ns);
  d.library("builtin PKI-DH, Access-Permissions");
  d.state(msg::PLUGIN_ACTIVE);
  if (refused_participants > 0) {
    msg::ReasonCount rc;
    rc.reason("dds:refused_participant");
    rc.count(refused_participants);
    d.rejected().push_back(rc);
  }
  d.uptime_ms(static_cast<uint64_t>(uptime_ms < 0 ? 0 : uptime_ms));
  return d;
}

}  // namespace earmag::host

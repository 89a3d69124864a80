// Builds the Diagnostics sample of one plugin instance.
#pragma once

#include "earmag/messages.hpp"
#include "host/plugin_instance.h"

#include <string>

namespace earmag::host {

msg::Diagnostics make_diagnostics(const std::string& host_id, const PluginInstance& instance,
                                  int64_t now_ns, int64_t uptime_ms);

// The row of a secured host's own participant (plugin "(dds security)"): the
// remote participants DDS Security refused, so that `earmag status` shows who
// is knocking without a valid identity, not only the host's stderr.
msg::Diagnostics make_security_diagnostics(const std::string& host_id, uint64_t refused_participants,
                                           int64_t now_ns, int64_t uptime_ms);

}  // namespace earmag::host

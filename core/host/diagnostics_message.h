// Builds the Diagnostics sample of one plugin instance.
#pragma once

#include "earmag/messages.hpp"
#include "host/plugin_instance.h"

#include <string>

namespace earmag::host {

msg::Diagnostics make_diagnostics(const std::string& host_id, const PluginInstance& instance,
                                  int64_t now_ns, int64_t uptime_ms);

}  // namespace earmag::host

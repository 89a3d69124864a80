// One line of what an input topic lost, for logs and `earmag status`.
#pragma once

#include "earmag/messages.hpp"

#include <string>

namespace earmag::host {

// "12 lost in DDS, 400 over capacity (refused u7/left, u7/right), 3 missing
// packets (worst u2/left 3)"; empty when nothing was lost.
std::string describe_loss(const msg::IngressDiagnostics& d);

}  // namespace earmag::host

#include "dds/capacity.h"

#include <algorithm>

namespace earmag::dds {

uint32_t instance_limit(const Capacity& capacity, const std::string& key) {
  uint64_t ids = capacity.devices;  // device_id, and anything unknown: the largest population
  if (key == "user_id") ids = capacity.users;
  // Ground truth covers every device, every user's head and phone.
  else if (key == "entity_id") ids = uint64_t{capacity.devices} + 2ull * capacity.users;
  else if (key.rfind("host_id", 0) == 0) ids = capacity.diagnostics;
  return static_cast<uint32_t>(std::clamp<uint64_t>(2 * ids, 16, 1u << 24));
}

}  // namespace earmag::dds

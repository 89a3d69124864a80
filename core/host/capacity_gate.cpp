#include "host/capacity_gate.h"

#include "util/idle_table.h"

namespace earmag::host {

bool CapacityGate::admit(IdKind kind, std::string_view id, int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto& table = kind == IdKind::kDevice ? devices_ : users_;
  auto it = table.find(id);
  if (it != table.end()) {
    it->second.last_seen_ns = now_ns;
    return true;
  }
  // The outcome is counted by the caller (over_capacity), not by reason here.
  const auto ignore = [](const char*) {};
  if (!util::make_room(table, capacity(kind), now_ns, idle_timeout_s_, ignore, "", "")) return false;
  table.emplace(std::string(id), Entry{now_ns});
  return true;
}

uint32_t CapacityGate::admitted(IdKind kind) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<uint32_t>((kind == IdKind::kDevice ? devices_ : users_).size());
}

}  // namespace earmag::host

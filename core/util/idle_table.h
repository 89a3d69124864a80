// Room in a bounded table of per-device or per-user state.
//
// Why: every stage keeps state per device or user, bounded so that a flood
// of ids cannot take the gateway's memory, and a full table must still take
// a newcomer when an old entry has gone quiet (buds are swapped, users
// leave). One rule for all of them: the longest-silent entry makes room if
// it has been silent for idle_s; otherwise the table is full and the newcomer
// is refused. Both outcomes are counted, under the caller's names.
//
//   if (!util::make_room(devices_, o_.max_devices, now_ns, o_.idle_s, reject_,
//                        "too_many_devices", "device_evicted_idle"))
//     return nullptr;
//   devices_.emplace(id, ...);
//
// Table: a std::map whose values have `int64_t last_seen_ns` (host clock).
// evictable(value) may keep entries that must not go (work in progress).
#pragma once

#include <cstddef>
#include <cstdint>

namespace earmag::util {

template <typename Map, typename Reject, typename Evictable>
bool make_room(Map& table, size_t max_entries, int64_t now_ns, double idle_s, const Reject& reject,
               const char* full_reason, const char* evicted_reason, const Evictable& evictable) {
  if (table.size() < max_entries) return true;
  auto oldest = table.end();
  for (auto it = table.begin(); it != table.end(); ++it)
    if (evictable(it->second) && (oldest == table.end() || it->second.last_seen_ns < oldest->second.last_seen_ns))
      oldest = it;
  if (oldest == table.end() || static_cast<double>(now_ns - oldest->second.last_seen_ns) * 1e-9 < idle_s) {
    reject(full_reason);
    return false;
  }
  table.erase(oldest);
  reject(evicted_reason);
  return true;
}

template <typename Map, typename Reject>
bool make_room(Map& table, size_t max_entries, int64_t now_ns, double idle_s, const Reject& reject,
               const char* full_reason, const char* evicted_reason) {
  return make_room(table, max_entries, now_ns, idle_s, reject, full_reason, evicted_reason,
                   [](const auto&) { return true; });
}

}  // namespace earmag::util

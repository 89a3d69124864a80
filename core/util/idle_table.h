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

// What a bounded table admits: its size, how long an entry must be silent to
// make room, and the counter names of the three refusals or evictions.
struct TableLimits {
  size_t max_entries;
  double idle_s;
  const char* bad_id_reason;   // e.g. "bad_device_id"
  const char* full_reason;     // e.g. "too_many_devices"
  const char* evicted_reason;  // e.g. "device_evicted_idle"
};

// The entry of id, seen now (last_seen_ns = now_ns): the one in the table, or
// a new one from make() when the id is valid and there is room; nullptr, and
// the reason counted, when refused. The sequence every per-device stage runs
// on each input.
template <typename Map, typename Reject, typename Make>
typename Map::mapped_type* find_or_admit(Map& table, const typename Map::key_type& id, bool id_valid, int64_t now_ns,
                                         const TableLimits& limits, const Reject& reject, const Make& make) {
  auto it = table.find(id);
  if (it != table.end()) {
    it->second.last_seen_ns = now_ns;
    return &it->second;
  }
  if (!id_valid) {
    reject(limits.bad_id_reason);
    return nullptr;
  }
  if (!make_room(table, limits.max_entries, now_ns, limits.idle_s, reject, limits.full_reason, limits.evicted_reason))
    return nullptr;
  auto& entry = table.emplace(id, make()).first->second;
  entry.last_seen_ns = now_ns;
  return &entry;
}

}  // namespace earmag::util

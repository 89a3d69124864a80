#include "host/sequence_tracker.h"

#include "util/idle_table.h"

#include <algorithm>

namespace earmag::host {
namespace {
// Beyond this a jump is a restarted counter, not loss: at a bridge's 10-50
// packets per second, 2^16 packets is 20 minutes to 2 hours of silence.
constexpr uint32_t kMaxGap = 1u << 16;
// A packet further behind than this is not late (radio and DDS reorder by a
// few packets at most): the counter went back, the bridge restarted.
constexpr uint32_t kLateWindow = 256;
}  // namespace

void SequenceTracker::on_packet(std::string_view device_id, uint32_t sequence, int64_t now_ns) {
  auto it = devices_.find(device_id);
  if (it == devices_.end()) {
    const auto ignore = [](const char*) {};
    // Always makes room: idle_s 0 lets the longest-silent device go.
    util::make_room(devices_, max_devices_, now_ns, 0.0, ignore, "", "");
    devices_.emplace(std::string(device_id), Device{sequence, 0, 0, now_ns});
    return;
  }
  Device& d = it->second;
  d.last_seen_ns = now_ns;
  const uint32_t ahead = sequence - d.last;   // modulo 2^32: wraps are in order
  const uint32_t behind = d.last - sequence;
  if (ahead >= 1 && ahead <= kMaxGap) {
    d.missing += ahead - 1;
    totals_.missing += ahead - 1;
    d.last = sequence;
  } else if (behind < kLateWindow) {
    ++d.reordered;
    ++totals_.reordered;
  } else {
    ++totals_.resets;
    d.last = sequence;
  }
}

std::vector<SequenceTracker::DeviceLoss> SequenceTracker::worst(size_t n) const {
  std::vector<DeviceLoss> all;
  for (const auto& [id, d] : devices_)
    if (d.missing > 0 || d.reordered > 0) all.push_back({id, d.missing, d.reordered});
  const auto worse = [](const DeviceLoss& a, const DeviceLoss& b) {
    return a.missing != b.missing ? a.missing > b.missing : a.reordered > b.reordered;
  };
  if (all.size() > n) {
    std::partial_sort(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(n), all.end(), worse);
    all.resize(n);
  } else {
    std::sort(all.begin(), all.end(), worse);
  }
  return all;
}

}  // namespace earmag::host

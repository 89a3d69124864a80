// Packet loss a bridge's counters reveal: gaps in packet_sequence per device.
//
// Every MagBatch and ImuBatch carries the bridge's packet counter (it wraps at
// 2^32). Loss before DDS (the radio link, the bridge) never reaches DDS's own
// counters; these gaps are how the host sees it. Per device and topic:
//   next = last + 1            in order
//   last + 1 < next <= +2^16   the numbers between were missing when next came
//                              ("missing"; a packet that comes later still counts:
//                              the stages ran without it)
//   next <= last, by < 256     late or repeated ("reordered"); last is kept
//   anything else              the bridge restarted its counter ("reset"): counting
//                              goes on from next
// The table is bounded (2 x capacity); the longest-silent device makes room.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace earmag::host {

class SequenceTracker {
 public:
  explicit SequenceTracker(size_t max_devices) : max_devices_(max_devices) {}

  struct Totals {
    uint64_t missing = 0;
    uint64_t reordered = 0;
    uint64_t resets = 0;
  };
  struct DeviceLoss {
    std::string id;
    uint64_t missing = 0;
    uint64_t reordered = 0;
  };

  void on_packet(std::string_view device_id, uint32_t sequence, int64_t now_ns);
  const Totals& totals() const { return totals_; }
  // The n devices with the most missing packets (then most reordered), worst first.
  std::vector<DeviceLoss> worst(size_t n) const;

 private:
  struct Device {
    uint32_t last = 0;
    uint64_t missing = 0;
    uint64_t reordered = 0;
    int64_t last_seen_ns = 0;
  };
  size_t max_devices_;
  Totals totals_;
  std::map<std::string, Device, std::less<>> devices_;
};

}  // namespace earmag::host

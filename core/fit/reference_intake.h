// The intake every phone-reference fitter applies before fitting.
//
// Why: offset_fit, paper_fit and fixed_heading_fit take references from the
// same topic under the same rules — a plausible reference (check_reference),
// not older than the fitter keeps references for, not implausibly far in the
// host clock's future, from a device the bounded table has room for, newer
// than that device's last one — and must count the same reasons for what
// they refuse. One copy of those rules keeps the three fitters comparable.
//
//   auto ref = fit::admit_reference(msg, limits, timing, now_ns, reject);
//   if (!ref) return;                      // counted
//   Device* d = fit::device_slot(devices_, ref->device_id, max_devices, reject);
//   if (d == nullptr || !fit::in_time_order(&d->last_time_ns, *ref, reject)) return;
#pragma once

#include "calibration_book.h"
#include "fit_reference.h"

#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace earmag::fit {

struct ReferenceTiming {
  double max_reference_age_s = 6 * 3600.0;  // older than this (host clock): "reference_stale"
  double max_clock_skew_s = 600.0;          // this far ahead of the host clock: "reference_time_implausible"
};

// check_reference, then the host-clock checks; nullopt once the reason is counted.
inline std::optional<Reference> admit_reference(const msg::CalibrationReference& m, const ReferenceLimits& limits,
                                                const ReferenceTiming& timing, int64_t now_ns,
                                                const RejectFn& reject) {
  CheckedReference checked = check_reference(m, limits);
  if (!checked.reference) {
    reject(checked.reject);
    return std::nullopt;
  }
  const double age_s = static_cast<double>(now_ns - checked.reference->sample_time_ns) * 1e-9;
  if (age_s > timing.max_reference_age_s) {
    reject("reference_stale");
    return std::nullopt;
  }
  if (-age_s > timing.max_clock_skew_s) {
    reject("reference_time_implausible");
    return std::nullopt;
  }
  return checked.reference;
}

// The device's slot, created if the table (at most max_devices) has room;
// nullptr once "too_many_devices" is counted.
template <typename Device>
Device* device_slot(std::map<std::string, Device>& devices, const std::string& id, size_t max_devices,
                    const RejectFn& reject) {
  auto it = devices.find(id);
  if (it != devices.end()) return &it->second;
  if (devices.size() >= max_devices) {
    reject("too_many_devices");
    return nullptr;
  }
  return &devices[id];
}

// True (and *last_time_ns advanced) when ref is newer than the device's last
// reference; otherwise counts "reference_duplicate" or "reference_time_backwards".
inline bool in_time_order(int64_t* last_time_ns, const Reference& ref, const RejectFn& reject) {
  if (ref.sample_time_ns <= *last_time_ns) {
    reject(ref.sample_time_ns == *last_time_ns ? "reference_duplicate" : "reference_time_backwards");
    return false;
  }
  *last_time_ns = ref.sample_time_ns;
  return true;
}

// The whole intake of a fitter that keeps one reference per time: the
// reference admitted, the device's slot, and the time order. The device, with
// the reference in *ref, or nullptr once the reason is counted.
template <typename Device>
Device* admit_to_device(std::map<std::string, Device>& devices, const msg::CalibrationReference& m,
                        const ReferenceLimits& limits, const ReferenceTiming& timing, size_t max_devices,
                        int64_t now_ns, const RejectFn& reject, std::optional<Reference>* ref) {
  *ref = admit_reference(m, limits, timing, now_ns, reject);
  if (!*ref) return nullptr;
  Device* d = device_slot(devices, (*ref)->device_id, max_devices, reject);
  if (d == nullptr || !in_time_order(&d->last_time_ns, **ref, reject)) return nullptr;
  return d;
}

}  // namespace earmag::fit

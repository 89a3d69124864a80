// Which devices and users a host serves: admission at the declared capacity.
//
// A host is sized for host.capacity devices and users (dds/capacity.h). The
// first samples of a new id admit it while there is room; an id silent for
// idle_timeout_s gives its place up to a newcomer (util/idle_table.h's rule:
// buds are swapped, users leave); past that the newcomer's samples are refused,
// counted on the topic's ingress diagnostics, and its id is named there and in
// the log, so an operator sees which device the host turned away. DDS itself
// cannot say this: it rejects by key hash, and only past twice the capacity.
//
// Thread-safe: every topic reader of the host admits through one gate.
#pragma once

#include "dds/capacity.h"

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <string_view>

namespace earmag::host {

enum class IdKind { kDevice, kUser };

class CapacityGate {
 public:
  CapacityGate(dds::Capacity capacity, double idle_timeout_s)
      : capacity_(capacity), idle_timeout_s_(idle_timeout_s) {}

  // True when id is (now) admitted; now_ns on a monotonic clock.
  bool admit(IdKind kind, std::string_view id, int64_t now_ns);
  uint32_t capacity(IdKind kind) const {
    return kind == IdKind::kDevice ? capacity_.devices : capacity_.users;
  }
  uint32_t admitted(IdKind kind) const;

 private:
  struct Entry {
    int64_t last_seen_ns = 0;
  };
  dds::Capacity capacity_;
  double idle_timeout_s_;
  mutable std::mutex mutex_;
  std::map<std::string, Entry, std::less<>> devices_, users_;
};

}  // namespace earmag::host

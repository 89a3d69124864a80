// How many devices and users a process's DDS endpoints are sized for.
//
// Fast DDS's default resource limits keep 10 instances per reader and writer:
// the 11th device's samples are dropped inside DDS. Every earmag endpoint is
// instead sized from a declared capacity (host.capacity in a host config,
// --devices/--users on the tools, the simulated population for `sim --live`),
// so the limits say what the deployment is meant to serve, and anything past
// them is counted (docs/topics.md, "Resource limits").
//
// The DDS instance limit of a topic is twice what the capacity names: the
// host's own admission table (host/capacity_gate.h) refuses the device past
// capacity by name, which DDS cannot (it only has a key hash), and devices
// that left without their bridge unregistering them still hold an instance
// until the reader purges them.
#pragma once

#include <cstdint>
#include <string>

namespace earmag::dds {

struct Capacity {
  uint32_t devices = 1024;     // earbuds at once ("<user>/<left|right>")
  uint32_t users = 512;        // users at once (phones, fused headings)
  uint32_t diagnostics = 512;  // (host, plugin) or (host, topic) pairs a status reader follows
};

// Instances an endpoint of a type keyed by `key` (MessageType::key) keeps:
// twice the capacity of that kind of id, at least 16.
uint32_t instance_limit(const Capacity& capacity, const std::string& key);

}  // namespace earmag::dds

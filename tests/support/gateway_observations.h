// What the gateway process tests read back: the raw/mag batches a simulator's
// recording (`earmag sim --out`) holds, and what a host says it received, as
// `earmag status --json` prints its diagnostics/ingress entries.
#pragma once

#include "earmag/messages.hpp"
#include "mcap/mcap_reader.h"
#include "support/cli_runner.h"
#include "support/recorded_messages.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace earmag::test {

// Per device: raw/mag batches and the packet numbers missing between them,
// as the simulator published them.
struct PublishedMag {
  std::map<std::string, uint64_t> batches;
  uint64_t total = 0;
  uint64_t missing = 0;
};

inline PublishedMag published_mag(const std::string& mcap_path) {
  PublishedMag p;
  auto r = mcap::Reader::open(mcap_path);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  if (!r) return p;
  std::map<std::string, uint32_t> last;
  for (const auto& m : earmag::testing::recorded_messages(*r).views) {
    if (r->channels().at(m.channel_id).topic != "raw/mag") continue;
    msg::MagBatch b;
    EXPECT_TRUE(sdk::cdr_decode(m.data, m.size, b));
    const std::string id = b.device_id().to_string();
    ++p.batches[id];
    ++p.total;
    auto it = last.find(id);
    if (it != last.end() && b.packet_sequence() > it->second) p.missing += b.packet_sequence() - it->second - 1;
    last[id] = b.packet_sequence();
  }
  return p;
}

// The ingress entries of the hosts under namespace ns (only host's, when
// given), by DDS topic; profile: the client profile, when not the default.
inline std::map<std::string, nlohmann::json> ingress_by_topic(const std::string& domain, const std::string& ns,
                                                             const std::string& host = {},
                                                             const std::string& profile = {}) {
  std::vector<std::string> args = {"status", "--domain", domain, "--namespace", ns, "--wait", "4", "--json"};
  if (!profile.empty()) args.insert(args.end(), {"--profile", profile});
  const auto st = run_cli(args);
  EXPECT_EQ(st.exit_code, 0) << st.err;
  std::map<std::string, nlohmann::json> by_topic;
  const auto j = nlohmann::json::parse(st.out, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << st.out;
  if (j.is_discarded()) return by_topic;
  for (const auto& e : j["ingress"])
    if (host.empty() || e["host_id"] == host) by_topic[e["topic"].get<std::string>()] = e;
  return by_topic;
}

}  // namespace earmag::test

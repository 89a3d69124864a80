// Who wrote a sample: the tag each earmag writer carries in its DDS user_data.
//
// Why: a host accepts some topics only from the instance the config names
// (host.authority, docs/configuration.md): the heading stage must not apply a
// calibration that any participant on the domain published. DDS tells a
// reader which writer (GUID) a sample came from, and discovery tells which
// user_data that writer announced; earmag writers announce
// "earmag.writer:<tag>" (the plugin instance's name, or "host:<id>" for a
// host's own diagnostics). Without DDS Security anyone can announce any tag:
// this keeps out a replayed recording, a misconfigured tool or a second
// fitter, not a determined attacker (docs/security.md's threat model).
//
// Thread-safety: written from the host thread (local writers) and Fast DDS's
// discovery thread (remote ones), read from its data threads. One mutex.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace earmag::dds {

using WriterKey = std::array<uint8_t, 16>;  // the RTPS GUID: prefix (12) and entity id (4)

// The user_data an earmag writer announces, and the tag read back from one.
std::vector<uint8_t> writer_user_data(const std::string& tag);
std::string tag_from_user_data(const std::vector<uint8_t>& user_data);  // "" when not an earmag writer's

// What a reader reports for a writer discovery has not told it about (yet).
inline constexpr const char* kUndiscoveredWriter = "(undiscovered)";
// ... and for a writer that announced no earmag tag (another DDS program).
inline constexpr const char* kForeignWriter = "(foreign)";

class WriterTags {
 public:
  void set(const WriterKey& key, std::string tag);
  void erase(const WriterKey& key);
  // The writer's tag, kForeignWriter when it has none, kUndiscoveredWriter when unknown.
  std::string find(const WriterKey& key) const;

 private:
  mutable std::mutex mutex_;
  std::map<WriterKey, std::string> tags_;
};

}  // namespace earmag::dds

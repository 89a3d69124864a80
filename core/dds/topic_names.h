// Maps a plugin's logical topic names to DDS topic names.
//
// Plugins name topics logically ("raw/mag"). A host config can put all of
// them under a namespace (so two deployments share a domain without mixing)
// and remap single topics (so a partner's stage can read "bridge/raw/mag").
// A remap target that starts with '/' is absolute and skips the namespace.
#pragma once

#include <map>
#include <string>

namespace earmag::dds {

class TopicNames {
 public:
  TopicNames() = default;
  explicit TopicNames(std::string topic_namespace, std::map<std::string, std::string> remaps = {})
      : namespace_(std::move(topic_namespace)), remaps_(std::move(remaps)) {}

  // DDS topic name for a logical topic: remap, then namespace ("earmag/raw/mag").
  std::string resolve(const std::string& logical) const;
  // The same names with extra remaps layered on top (a plugin's own remaps).
  TopicNames with_remaps(const std::map<std::string, std::string>& more) const;
  const std::string& topic_namespace() const { return namespace_; }

 private:
  std::string namespace_;
  std::map<std::string, std::string> remaps_;
};

}  // namespace earmag::dds

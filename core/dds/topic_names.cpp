#include "dds/topic_names.h"

namespace earmag::dds {

std::string TopicNames::resolve(const std::string& logical) const {
  auto it = remaps_.find(logical);
  const std::string name = it == remaps_.end() ? logical : it->second;
  if (!name.empty() && name.front() == '/') return name.substr(1);
  return namespace_.empty() ? name : namespace_ + "/" + name;
}

TopicNames TopicNames::with_remaps(const std::map<std::string, std::string>& more) const {
  TopicNames out = *this;
  for (const auto& [from, to] : more) out.remaps_[from] = to;
  return out;
}

}  // namespace earmag::dds

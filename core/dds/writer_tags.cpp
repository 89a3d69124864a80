#include "dds/writer_tags.h"

namespace earmag::dds {
namespace {
constexpr const char kPrefix[] = "earmag.writer:";
constexpr size_t kPrefixLength = sizeof(kPrefix) - 1;
constexpr size_t kMaxTag = 128;
}  // namespace

std::vector<uint8_t> writer_user_data(const std::string& tag) {
  const std::string text = kPrefix + tag.substr(0, kMaxTag);
  return std::vector<uint8_t>(text.begin(), text.end());
}

std::string tag_from_user_data(const std::vector<uint8_t>& user_data) {
  if (user_data.size() <= kPrefixLength || user_data.size() > kPrefixLength + kMaxTag) return {};
  if (std::string(user_data.begin(), user_data.begin() + kPrefixLength) != kPrefix) return {};
  return std::string(user_data.begin() + kPrefixLength, user_data.end());
}

void WriterTags::set(const WriterKey& key, std::string tag) {
  std::lock_guard<std::mutex> lock(mutex_);
  tags_[key] = tag.empty() ? kForeignWriter : std::move(tag);
}

void WriterTags::erase(const WriterKey& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  tags_.erase(key);
}

std::string WriterTags::find(const WriterKey& key) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = tags_.find(key);
  return it == tags_.end() ? kUndiscoveredWriter : it->second;
}

}  // namespace earmag::dds

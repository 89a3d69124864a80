#include "dds/user_shard.h"

#include "dds/cdr_header.h"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/topic/IContentFilter.hpp>
#include <fastdds/dds/topic/IContentFilterFactory.hpp>

#include <charconv>

namespace earmag::dds {
namespace {

namespace fdds = eprosima::fastdds::dds;
using ReturnCode = eprosima::fastrtps::types::ReturnCode_t;

class UserShardFilter final : public fdds::IContentFilter {
 public:
  explicit UserShardFilter(Shard shard) : shard_(shard) {}
  bool evaluate(const SerializedPayload& payload, const FilterSampleInfo&, const GUID_t&) const override {
    return in_shard(payload.data, payload.length, shard_);
  }

 private:
  const Shard shard_;
};

// Stateless but for the filters it made; Fast DDS keeps a pointer to it for
// as long as a participant has it registered, so it is never destroyed.
class UserShardFilterFactory final : public fdds::IContentFilterFactory {
 public:
  ReturnCode create_content_filter(const char* filter_class_name, const char*, const fdds::TopicDataType*,
                                   const char* filter_expression, const ParameterSeq&,
                                   fdds::IContentFilter*& filter_instance) override {
    if (filter_class_name == nullptr || std::string_view(filter_class_name) != kUserShardFilter)
      return ReturnCode::RETCODE_BAD_PARAMETER;
    // Fast DDS asks again with a null expression when only the parameters
    // changed; a shard has none, so the filter stays as it is.
    if (filter_expression == nullptr) return filter_instance ? ReturnCode::RETCODE_OK : ReturnCode::RETCODE_BAD_PARAMETER;
    const auto shard = parse_shard_expression(filter_expression);
    if (!shard) return ReturnCode::RETCODE_BAD_PARAMETER;
    // An update replaces the filter it had made. Every filter_instance Fast
    // DDS hands back is one of ours, and IContentFilter has no virtual
    // destructor: delete it as what it is.
    delete static_cast<UserShardFilter*>(filter_instance);
    filter_instance = new UserShardFilter(*shard);
    return ReturnCode::RETCODE_OK;
  }
  ReturnCode delete_content_filter(const char*, fdds::IContentFilter* filter_instance) override {
    delete static_cast<UserShardFilter*>(filter_instance);
    return ReturnCode::RETCODE_OK;
  }
};

UserShardFilterFactory& factory() {
  static auto* f = new UserShardFilterFactory();  // outlives every participant
  return *f;
}

}  // namespace

std::string_view user_of(std::string_view id) {
  const size_t slash = id.find('/');
  return slash == std::string_view::npos ? id : id.substr(0, slash);
}

uint32_t shard_of(std::string_view id, uint32_t count) {
  // FNV-1a, 32 bit (Fowler, Noll, Vo): stable across machines and releases,
  // so every host and tool computes the same split.
  uint32_t h = 2166136261u;
  for (const char c : user_of(id)) {
    h ^= static_cast<uint8_t>(c);
    h *= 16777619u;
  }
  return count <= 1 ? 0 : h % count;
}

bool in_shard(const uint8_t* cdr, size_t size, const Shard& shard) {
  if (shard.everyone()) return true;
  const auto id = cdr_leading_string(cdr, size);
  return !id || shard_of(*id, shard.count) == shard.index;
}

bool Shard::valid() const { return count >= 1 && count <= kMaxShards && index < count; }

std::string shard_expression(const Shard& shard) {
  return std::to_string(shard.index) + "/" + std::to_string(shard.count);
}

std::optional<Shard> parse_shard_expression(std::string_view e) {
  const size_t slash = e.find('/');
  if (slash == std::string_view::npos) return std::nullopt;
  Shard s;
  const auto a = std::from_chars(e.data(), e.data() + slash, s.index);
  const auto b = std::from_chars(e.data() + slash + 1, e.data() + e.size(), s.count);
  if (a.ec != std::errc() || a.ptr != e.data() + slash || b.ec != std::errc() || b.ptr != e.data() + e.size())
    return std::nullopt;
  if (!s.valid()) return std::nullopt;
  return s;
}

bool register_user_shard_filter(fdds::DomainParticipant* participant) {
  return participant->register_content_filter_factory(kUserShardFilter, &factory()) == ReturnCode::RETCODE_OK;
}

}  // namespace earmag::dds

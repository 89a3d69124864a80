// Which users a host serves when several hosts share a domain.
//
// A gateway that outgrows one machine is split by user: each host is given a
// shard (host.shard: { index, count }, docs/deployment.md) and reads only the
// samples of the users in it. A user's shard is FNV-1a (32 bit) of the user id
// modulo the count; a device ("<user>/<left|right>") is in its user's shard, so
// both buds and the phone of a user always land on the same host.
//
// The split happens inside DDS: a host's readers are content-filtered topics
// of the filter class kUserShardFilter, and every earmag participant registers
// that class (register_user_shard_filter), so a writer in an earmag process
// evaluates the filter before sending and a sample crosses the network only to
// the host that serves its user. A writer in a participant that does not know
// the class sends everything, and the reader filters on arrival.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace eprosima::fastdds::dds {
class DomainParticipant;
}

namespace earmag::dds {

struct Shard {
  uint32_t index = 0;
  uint32_t count = 1;  // 1: every user (no split)
  bool everyone() const { return count <= 1; }
  bool valid() const;  // 1 <= count <= kMaxShards and index < count
  bool operator==(const Shard& o) const { return index == o.index && count == o.count; }
};

// Whether a type with this key (msgs::MessageType::key) is split by shard:
// those keyed by a device or a user id; diagnostics and ground truth are not.
inline bool split_by_shard(std::string_view key) { return key == "device_id" || key == "user_id"; }

// The user an id names: a device id's part before '/', else the id itself.
std::string_view user_of(std::string_view id);
// The shard (0..count-1) of a user or device id; count must be >= 1.
uint32_t shard_of(std::string_view id, uint32_t count);
// Whether a sample whose CDR bytes begin with a user or device id is in the
// shard. Bytes with no leading id are kept: the stage that decodes them
// rejects and counts them (a filter that dropped them would lose them silently).
bool in_shard(const uint8_t* cdr, size_t size, const Shard& shard);

// The filter class name, and the expression a reader of `shard` uses ("1/3").
inline constexpr const char* kUserShardFilter = "EARMAG_USER_SHARD";
std::string shard_expression(const Shard& shard);
// The inverse; nullopt for anything but "INDEX/COUNT" with INDEX < COUNT <= 4096.
std::optional<Shard> parse_shard_expression(std::string_view expression);
inline constexpr uint32_t kMaxShards = 4096;

// Registers kUserShardFilter with the participant. Returns false if Fast DDS refused.
bool register_user_shard_filter(eprosima::fastdds::dds::DomainParticipant* participant);

}  // namespace earmag::dds

#include "dds/user_shard.h"

#include "earmag/messages.hpp"

#include <gtest/gtest.h>

#include <map>

namespace earmag::dds {
namespace {

TEST(UserShard, IsFnv1aOfTheUserModuloTheCount) {
  // FNV-1a 32-bit test vectors (draft-eastlake-fnv): "" -> 0x811c9dc5, "a" -> 0xe40c292c.
  EXPECT_EQ(shard_of("", 0x7fffffff), 0x811c9dc5u % 0x7fffffffu);
  EXPECT_EQ(shard_of("a", 0x7fffffff), 0xe40c292cu % 0x7fffffffu);
  EXPECT_EQ(shard_of("a", 1), 0u);
}

TEST(UserShard, ADeviceIsInItsUsersShard) {
  EXPECT_EQ(user_of("u17/left"), "u17");
  EXPECT_EQ(user_of("u17"), "u17");
  for (uint32_t count : {2u, 3u, 7u, 64u})
    for (int u = 0; u < 200; ++u) {
      const std::string user = "u" + std::to_string(u);
      EXPECT_EQ(shard_of(user + "/left", count), shard_of(user, count));
      EXPECT_EQ(shard_of(user + "/right", count), shard_of(user, count));
    }
}

TEST(UserShard, SpreadsUsersEvenly) {
  std::map<uint32_t, int> per_shard;
  for (int u = 0; u < 3000; ++u) ++per_shard[shard_of("user-" + std::to_string(u), 3)];
  ASSERT_EQ(per_shard.size(), 3u);
  for (const auto& [shard, n] : per_shard) EXPECT_NEAR(n, 1000, 100) << "shard " << shard;
}

TEST(UserShard, ExpressionRoundTripsAndRejectsWhatIsNotAShard) {
  EXPECT_EQ(shard_expression(Shard{1, 3}), "1/3");
  EXPECT_EQ(parse_shard_expression("1/3"), (Shard{1, 3}));
  EXPECT_EQ(parse_shard_expression("0/1"), (Shard{0, 1}));
  for (const char* bad : {"", "1", "3/3", "1/0", "-1/3", "1/3 ", " 1/3", "1//3", "a/3", "1/4097", "1/3/4"})
    EXPECT_FALSE(parse_shard_expression(bad)) << "'" << bad << "'";
}

TEST(UserShard, ReadsTheIdFromTheSamplesBytes) {
  msg::MagBatch b;
  b.device_id("u5/left");
  b.user_id("u5");
  const auto cdr = sdk::cdr_encode(b);
  const uint32_t mine = shard_of("u5", 4);
  for (uint32_t i = 0; i < 4; ++i) EXPECT_EQ(in_shard(cdr.data(), cdr.size(), Shard{i, 4}), i == mine) << i;
  EXPECT_TRUE(in_shard(cdr.data(), cdr.size(), Shard{}));
  // Bytes without an id are kept, for the stage that decodes them to reject and count.
  const uint8_t junk[] = {0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f};
  for (uint32_t i = 0; i < 4; ++i) EXPECT_TRUE(in_shard(junk, sizeof junk, Shard{i, 4}));
}

}  // namespace
}  // namespace earmag::dds

// The in-process transport: a sample reaches every enabled reader of its
// topic, in the order they were opened, as one shared copy of its bytes.
#include "replay/lockstep_transport.h"

#include <gtest/gtest.h>

#include <vector>

namespace earmag::replay {
namespace {

struct Seen {
  host::Payload payload;
  int64_t time_ns = 0;
  std::string writer;
};

TEST(LockstepTransport, ASampleReachesEveryEnabledReaderAsOneSharedCopy) {
  host::ManualClock clock;
  LockstepTransport transport(clock);
  std::vector<Seen> seen;
  auto reader = [&] {
    return transport.open_reader("earmag/raw/mag", "earmag::msg::MagBatch",
                                 [&seen](const host::Payload& cdr, int64_t t, const std::string& writer) {
                                   seen.push_back({cdr, t, writer});
                                 });
  };
  auto a = reader(), b = reader(), paused = reader();
  ASSERT_TRUE(a && b && paused);
  ASSERT_TRUE((*a)->enable().ok());
  ASSERT_TRUE((*b)->enable().ok());

  const std::vector<uint8_t> cdr = {0, 1, 0, 0, 7, 8, 9};
  EXPECT_EQ(transport.deliver("earmag/raw/mag", cdr, 42, "w"), 2u) << "the paused reader gets nothing";
  ASSERT_EQ(seen.size(), 2u);
  for (const Seen& s : seen) {
    ASSERT_TRUE(s.payload);
    EXPECT_EQ(*s.payload, cdr);
    EXPECT_EQ(s.time_ns, 42);
    EXPECT_EQ(s.writer, "w");
  }
  EXPECT_EQ(seen[0].payload.get(), seen[1].payload.get()) << "one copy for both readers, not one each";
  EXPECT_NE(seen[0].payload->data(), cdr.data()) << "the readers' copy outlives the caller's bytes";

  EXPECT_EQ(transport.deliver("earmag/raw/imu", cdr, 43, "w"), 0u) << "no reader of that topic";
}

}  // namespace
}  // namespace earmag::replay

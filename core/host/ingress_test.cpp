// The host's ingress accounting, piece by piece: the CDR header reader, the
// packet-sequence gap counter, admission at capacity and the resource limits
// every DDS endpoint is sized with.
#include "dds/capacity.h"
#include "dds/cdr_header.h"
#include "dds/qos.h"
#include "earmag/messages.hpp"
#include "host/capacity_gate.h"
#include "host/ingress_report.h"
#include "host/sequence_tracker.h"
#include "msgs/message_catalog.h"

#include <gtest/gtest.h>

namespace earmag {
namespace {

constexpr int64_t kSec = 1'000'000'000;

std::vector<uint8_t> mag_batch(const std::string& device, const std::string& user, uint32_t seq) {
  msg::MagBatch b;
  b.device_id(device);
  b.user_id(user);
  b.receive_time_ns(1'700'000'000'000'000'123);
  b.packet_sequence(seq);
  b.samples().resize(3);
  return sdk::cdr_encode(b);
}

// ---- dds/cdr_header ----------------------------------------------------------

TEST(CdrHeader, ReadsTheKeyAndPacketSequenceOfEncodedBatches) {
  for (const std::string user : {"u", "user-with-a-longer-id", "u1234567"}) {
    const auto cdr = mag_batch(user + "/left", user, 4'000'000'001u);
    const auto h = dds::cdr_batch_header(cdr.data(), cdr.size());
    ASSERT_TRUE(h) << user;
    EXPECT_EQ(h->device_id, user + "/left");
    EXPECT_EQ(h->packet_sequence, 4'000'000'001u);
    EXPECT_EQ(dds::cdr_leading_string(cdr.data(), cdr.size()), user + "/left");
  }
  msg::ImuBatch imu;
  imu.device_id("u7/right");
  imu.user_id("u7");
  imu.packet_sequence(9);
  const auto cdr = sdk::cdr_encode(imu);
  const auto h = dds::cdr_batch_header(cdr.data(), cdr.size());
  ASSERT_TRUE(h);
  EXPECT_EQ(h->device_id, "u7/right");
  EXPECT_EQ(h->packet_sequence, 9u);
}

TEST(CdrHeader, BigEndianBytesReadAlike) {
  // The same batch as big-endian CDR, built by hand: encapsulation 00 00.
  std::vector<uint8_t> be = {0, 0, 0, 0,  0, 0, 0, 3, 'a', '/', 0, 0,  // "a/" (+NUL), pad
                             0, 0, 0, 2, 'a', 0, 0, 0,                  // "a", pad to 8
                             0, 0, 0, 0, 0, 0, 0, 1,                    // receive_time_ns
                             0x01, 0x02, 0x03, 0x04};                   // packet_sequence
  const auto h = dds::cdr_batch_header(be.data(), be.size());
  ASSERT_TRUE(h);
  EXPECT_EQ(h->device_id, "a/");
  EXPECT_EQ(h->packet_sequence, 0x01020304u);
}

TEST(CdrHeader, MalformedBytesGiveNothing) {
  const auto good = mag_batch("u1/left", "u1", 5);
  for (size_t cut = 0; cut < 36 && cut < good.size(); ++cut)
    EXPECT_FALSE(dds::cdr_batch_header(good.data(), cut)) << "cut at " << cut;
  auto bad_length = good;
  bad_length[4] = 0xff;  // string length far past the end
  bad_length[5] = 0xff;
  EXPECT_FALSE(dds::cdr_leading_string(bad_length.data(), bad_length.size()));
  auto no_nul = good;
  no_nul[4 + 4 + 7] = 'x';  // where "u1/left" keeps its NUL
  EXPECT_FALSE(dds::cdr_leading_string(no_nul.data(), no_nul.size()));
  EXPECT_FALSE(dds::cdr_leading_string(nullptr, 0));
  auto bad_encapsulation = good;
  bad_encapsulation[0] = 0x7f;
  EXPECT_FALSE(dds::cdr_leading_string(bad_encapsulation.data(), bad_encapsulation.size()));
  auto xcdr2 = good;
  xcdr2[1] = 0x07;  // PL_CDR2_LE: not the layout this reader knows
  EXPECT_FALSE(dds::cdr_batch_header(xcdr2.data(), xcdr2.size()));
}

// ---- host/sequence_tracker ---------------------------------------------------

TEST(SequenceTracker, CountsGapsPerDeviceAcrossTheWrap) {
  host::SequenceTracker t(16);
  for (uint32_t s : {10u, 11u, 14u, 15u}) t.on_packet("a/left", s, 0);  // 12, 13 missing
  for (uint32_t s : {0xfffffffeu, 0xffffffffu, 0u, 2u}) t.on_packet("b/left", s, 0);  // 1 missing
  EXPECT_EQ(t.totals().missing, 3u);
  EXPECT_EQ(t.totals().reordered, 0u);
  const auto worst = t.worst(8);
  ASSERT_EQ(worst.size(), 2u);
  EXPECT_EQ(worst[0].id, "a/left");
  EXPECT_EQ(worst[0].missing, 2u);
  EXPECT_EQ(worst[1].id, "b/left");
}

TEST(SequenceTracker, LateAndRepeatedPacketsAreReorderedNotLoss) {
  host::SequenceTracker t(16);
  for (uint32_t s : {1u, 2u, 5u, 3u, 5u, 6u}) t.on_packet("a/left", s, 0);
  // 3 and 4 were missing when 5 came; 3 arriving late does not undo the count
  // (a gap is what the stages saw), 4 never came.
  EXPECT_EQ(t.totals().missing, 2u);
  EXPECT_EQ(t.totals().reordered, 2u);  // the late 3 and the repeated 5
  EXPECT_EQ(t.totals().resets, 0u);
}

TEST(SequenceTracker, ARestartedCounterIsAResetNotBillionsLost) {
  host::SequenceTracker t(16);
  t.on_packet("a/left", 3'000'000'000u, 0);
  t.on_packet("a/left", 0, kSec);  // the bridge restarted
  t.on_packet("a/left", 1, kSec);
  EXPECT_EQ(t.totals().missing, 0u);
  EXPECT_EQ(t.totals().resets, 1u);
}

TEST(SequenceTracker, AnEarlyRestartIsAResetAndGapsAfterItCount) {
  // A bridge restarting after 5000 packets (minutes, not hours): its new
  // counter is thousands behind, not "reordered", and loss in the new run shows.
  host::SequenceTracker t(16);
  for (uint32_t s = 0; s < 5000; ++s) t.on_packet("a/left", s, 0);
  for (uint32_t s : {0u, 1u, 2u, 5u, 6u}) t.on_packet("a/left", s, kSec);
  EXPECT_EQ(t.totals().resets, 1u);
  EXPECT_EQ(t.totals().reordered, 0u);
  EXPECT_EQ(t.totals().missing, 2u);  // 3 and 4 of the new run
}

TEST(SequenceTracker, TheTableIsBounded) {
  host::SequenceTracker t(4);
  for (int i = 0; i < 100; ++i) t.on_packet("d" + std::to_string(i) + "/left", 1, i);
  for (int i = 96; i < 100; ++i) t.on_packet("d" + std::to_string(i) + "/left", 3, 200);
  EXPECT_EQ(t.totals().missing, 4u);  // the four newest were kept
  EXPECT_EQ(t.worst(100).size(), 4u);
}

// ---- host/capacity_gate ------------------------------------------------------

TEST(CapacityGate, AdmitsUpToCapacityThenRefusesNewcomers) {
  dds::Capacity c;
  c.devices = 3;
  c.users = 1;
  host::CapacityGate gate(c, 60.0);
  for (const char* id : {"a/left", "a/right", "b/left"})
    EXPECT_TRUE(gate.admit(host::IdKind::kDevice, id, 0)) << id;
  EXPECT_FALSE(gate.admit(host::IdKind::kDevice, "b/right", kSec));
  EXPECT_TRUE(gate.admit(host::IdKind::kDevice, "a/left", kSec));  // known ids keep flowing
  EXPECT_EQ(gate.admitted(host::IdKind::kDevice), 3u);
  // Users are counted apart from devices.
  EXPECT_TRUE(gate.admit(host::IdKind::kUser, "a", 0));
  EXPECT_FALSE(gate.admit(host::IdKind::kUser, "b", 0));
}

TEST(CapacityGate, AnIdSilentForTheIdleTimeoutGivesItsPlaceUp) {
  dds::Capacity c;
  c.devices = 2;
  host::CapacityGate gate(c, 60.0);
  EXPECT_TRUE(gate.admit(host::IdKind::kDevice, "a/left", 0));
  EXPECT_TRUE(gate.admit(host::IdKind::kDevice, "a/right", 0));
  EXPECT_TRUE(gate.admit(host::IdKind::kDevice, "a/right", 50 * kSec));
  EXPECT_FALSE(gate.admit(host::IdKind::kDevice, "b/left", 59 * kSec));
  EXPECT_TRUE(gate.admit(host::IdKind::kDevice, "b/left", 61 * kSec));  // a/left silent 61 s
  EXPECT_FALSE(gate.admit(host::IdKind::kDevice, "b/right", 62 * kSec));  // a/right only 12 s
  EXPECT_EQ(gate.admitted(host::IdKind::kDevice), 2u);
}

// ---- dds/capacity and dds/qos --------------------------------------------------

TEST(Capacity, EveryEndpointIsSizedFromTheCapacityNotFastDdsDefaults) {
  dds::Capacity c;
  c.devices = 400;
  c.users = 200;
  c.diagnostics = 64;
  for (const msgs::MessageType& t : msgs::all_types()) {
    const auto r = dds::reader_qos(t, c, {});
    const auto w = dds::writer_qos(t, c, {});
    const std::string key = t.key;
    const int32_t expected = key == "device_id"  ? 800
                             : key == "user_id"  ? 400
                             : key == "entity_id" ? 1600
                                                  : 128;
    EXPECT_EQ(r.resource_limits().max_instances, expected) << t.type_name;
    EXPECT_EQ(w.resource_limits().max_instances, expected) << t.type_name;
    EXPECT_EQ(r.resource_limits().max_samples_per_instance, r.history().depth) << t.type_name;
    EXPECT_EQ(r.resource_limits().max_samples, expected * r.history().depth) << t.type_name;
    EXPECT_EQ(w.resource_limits().max_samples, expected * w.history().depth) << t.type_name;
    EXPECT_LE(r.resource_limits().allocated_samples, r.resource_limits().max_samples);
  }
  // Tiny capacities still leave room for a handful of ids.
  dds::Capacity one;
  one.devices = 1;
  EXPECT_EQ(dds::instance_limit(one, "device_id"), 16u);
}

// ---- host/ingress_report -------------------------------------------------------

TEST(IngressReport, NothingLostSaysNothingAndEachLossIsNamed) {
  msg::IngressDiagnostics d;
  d.received(100);
  EXPECT_EQ(host::describe_loss(d), "");
  d.dds_lost(3);
  d.over_capacity(7);
  d.capacity(20);
  d.refused().push_back(msg::Id("u9/left"));
  d.missing_packets(2);
  msg::IdLoss w;
  w.id("u1/right");
  w.missing_packets(2);
  d.worst().push_back(w);
  EXPECT_EQ(host::describe_loss(d),
            "3 lost in DDS, 7 over capacity (20; refused u9/left), 2 missing packets (worst u1/right 2)");
}

}  // namespace
}  // namespace earmag

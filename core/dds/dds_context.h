// The DDS context of one earmag process: one participant, typed by topic name.
//
// Every earmag process (a host, `earmag echo`, the simulator, a test) talks to
// DDS through exactly one DdsContext. It creates the participant from a Fast
// DDS XML profile file that is named explicitly (never an implicit file in the
// working directory: SKIP_DEFAULT_XML_FILE is forced), registers each earmag
// type once, and hands out readers and writers by DDS topic name and IDL type
// name, with the QoS the type's class prescribes (docs/topics.md).
//
// Readers and writers move CDR bytes; use dds/typed_endpoints.h for C++
// messages. Both must be destroyed before their context: the context deletes
// the participant, and Fast DDS crashes when entities outlive it.
//
//   auto ctx = DdsContext::create({.domain_id = 7, .profile_file = "deploy/profiles/udp_loopback.xml"});
//   if (!ctx) return fail(ctx.error());
//   auto w = (*ctx)->create_writer("earmag/raw/mag", "earmag::msg::MagBatch");
#pragma once

#include "dds/capacity.h"
#include "dds/user_shard.h"
#include "dds/writer_tags.h"
#include "util/result.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace eprosima::fastdds::dds {
class DomainParticipant;
class Publisher;
class Subscriber;
class Topic;
class ContentFilteredTopic;
class TopicDescription;
class DataWriter;
class DataReader;
}  // namespace eprosima::fastdds::dds

namespace earmag::dds {

struct ParticipantOptions {
  uint32_t domain_id = 0;            // 0..232 (the RTPS port formula overflows above)
  std::string profile_file;          // Fast DDS XML profile file; required
  std::string profile_name = "earmag";  // participant profile inside the file
  std::string participant_name;      // shown by DDS tools; defaults to "earmag"
  Capacity capacity;                 // sizes every endpoint's resource limits (dds/capacity.h)
  // DDS Security: the identity directory to join as (`earmag security add`,
  // security/identity_store.h); checked and loaded by create(); empty: not secured.
  std::string security_dir;
  // The users this participant's readers take (dds/user_shard.h): a reader of
  // a type keyed by a user or device id reads only this shard's samples.
  Shard shard;
  // The strength of this participant's writers of exclusively owned types
  // (heading, heading/fused): the strongest live writer's samples are the ones
  // read. Tools write at 0; a host at host.ownership_strength (default 100).
  uint32_t ownership_strength = 0;
  // How long after its last message the other participants take this one
  // for dead (its DDS participant lease; it announces itself every quarter
  // of it); 0: the profile's. When a host dies its exclusively owned
  // headings pass to the next strongest writer at this moment.
  double lease_s = 0;
};

class DdsContext;

// A writer of one topic. Not copyable; destroy before its context.
class DdsWriter {
 public:
  ~DdsWriter();
  DdsWriter(const DdsWriter&) = delete;
  DdsWriter& operator=(const DdsWriter&) = delete;

  // Publishes CDR bytes (with encapsulation header). Thread-safe.
  Status write(const uint8_t* cdr, size_t size);
  // Readers currently matched (discovery is asynchronous).
  int matched_readers() const;
  const std::string& topic() const { return topic_; }

 private:
  friend class DdsContext;
  DdsWriter(DdsContext* ctx, eprosima::fastdds::dds::DataWriter* w, std::string topic)
      : ctx_(ctx), writer_(w), topic_(std::move(topic)) {}
  DdsContext* ctx_;
  eprosima::fastdds::dds::DataWriter* writer_;
  std::string topic_;
};

// A reader of one topic. The callback runs on a Fast DDS thread; it must be
// quick (the host copies the bytes into the plugin's queue). Not copyable;
// destroy before its context. Destruction waits for a running callback.
class DdsReader {
 public:
  struct Sample {
    const std::vector<uint8_t>& cdr;
    int64_t source_time_ns;
    // Who wrote it (dds/writer_tags.h): its tag, kForeignWriter or
    // kUndiscoveredWriter; empty from a reader that does not identify writers.
    const std::string& writer;
  };
  using Callback = std::function<void(const Sample&)>;

  ~DdsReader();
  DdsReader(const DdsReader&) = delete;
  DdsReader& operator=(const DdsReader&) = delete;

  int matched_writers() const;
  // Starts delivery of a reader created disabled (idempotent).
  Status enable();
  // Samples DDS reported lost (SAMPLE_LOST: gaps, or samples it could not
  // keep) or rejected (SAMPLE_REJECTED, by the resource limit that refused them).
  struct Loss {
    uint64_t lost = 0;
    uint64_t rejected_instances = 0;     // REJECTED_BY_INSTANCES_LIMIT
    uint64_t rejected_samples = 0;       // REJECTED_BY_SAMPLES_LIMIT
    uint64_t rejected_per_instance = 0;  // REJECTED_BY_SAMPLES_PER_INSTANCE_LIMIT
    uint64_t total() const { return lost + rejected_instances + rejected_samples + rejected_per_instance; }
  };
  Loss loss() const;
  uint64_t lost() const { return lost_.load(); }
  uint64_t rejected() const {
    return rejected_instances_.load() + rejected_samples_.load() + rejected_per_instance_.load();
  }
  const std::string& topic() const { return topic_; }

 private:
  friend class DdsContext;
  class Listener;
  DdsReader(DdsContext* ctx, std::string topic, Callback cb, bool identify_writers);
  DdsContext* ctx_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::unique_ptr<Listener> listener_;
  std::string topic_;
  Callback callback_;
  const bool identify_writers_;  // look each sample's writer up (a lock and a map per sample)
  std::atomic<uint64_t> lost_{0};
  std::atomic<uint64_t> rejected_instances_{0};
  std::atomic<uint64_t> rejected_samples_{0};
  std::atomic<uint64_t> rejected_per_instance_{0};
};

class DdsContext {
 public:
  static Result<std::unique_ptr<DdsContext>> create(const ParticipantOptions& options);
  ~DdsContext();
  DdsContext(const DdsContext&) = delete;
  DdsContext& operator=(const DdsContext&) = delete;

  // writer_tag: announced in the writer's user_data (dds/writer_tags.h), so
  // that readers can tell who wrote a sample; empty: none.
  Result<std::unique_ptr<DdsWriter>> create_writer(const std::string& topic,
                                                   const std::string& type_name,
                                                   const std::string& writer_tag = {});
  // A reader created with enabled = false receives nothing (and does not
  // match writers) until DdsReader::enable(); durable samples arrive then.
  // identify_writers: Sample.writer names each sample's writer; only where
  // someone asks (host.authority), as it costs a lookup per sample.
  Result<std::unique_ptr<DdsReader>> create_reader(const std::string& topic,
                                                   const std::string& type_name,
                                                   DdsReader::Callback callback,
                                                   bool enabled = true, bool identify_writers = false);

  // "domain 12, profile 'earmag' from /path/udp_loopback.xml"
  const std::string& description() const { return description_; }
  uint32_t domain_id() const { return options_.domain_id; }
  bool secured() const { return !security_summary_.empty(); }
  // Remote participants DDS Security refused (a failed handshake: another CA,
  // an expired identity, no permissions for the domain); each is said once on stderr.
  uint64_t refused_participants() const;
  const Capacity& capacity() const { return options_.capacity; }

 private:
  friend class DdsWriter;
  friend class DdsReader;
  class Discovery;
  explicit DdsContext(ParticipantOptions options);
  Result<eprosima::fastdds::dds::Topic*> topic_for(const std::string& topic,
                                                   const std::string& type_name);
  // What a reader of the topic reads: the topic, or its shard's view of it.
  Result<eprosima::fastdds::dds::TopicDescription*> read_view(const std::string& topic,
                                                              const std::string& type_name);
  void delete_writer(eprosima::fastdds::dds::DataWriter* w);
  void delete_reader(eprosima::fastdds::dds::DataReader* r);

  // ": not permitted by this identity's permissions (...)" when secured, else empty.
  std::string denial() const;

  ParticipantOptions options_;
  std::string description_;
  std::string security_summary_;  // "identity gw1 (role gateway, valid until ...)"; empty: not secured
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;  // guards topics_ and entity creation/deletion
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  // The shard's filtered view of each topic read (dds/user_shard.h).
  std::map<std::string, eprosima::fastdds::dds::ContentFilteredTopic*> shard_views_;
  int live_endpoints_ = 0;
  WriterTags writer_tags_;               // local writers at creation, remote ones by discovery
  std::unique_ptr<Discovery> discovery_;  // outlives the participant (deleted in ~DdsContext)
};

}  // namespace earmag::dds

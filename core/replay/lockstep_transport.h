// The in-process transport of lockstep replay.
//
// Why: a replay must give the same output every time, so nothing may depend
// on threads, sockets or the wall clock. Here a plugin's write does not go
// anywhere by itself: it lands in an outbox, stamped with the host clock, and
// the replay driver (lockstep_replay.h) takes it out, records it and delivers
// it — to every reader of its topic, in the order the readers were opened.
// Together with inline strands that makes a replay one fixed sequence of
// plugin calls.
//
// Single-threaded by design: open, deliver and take from the one driver
// thread (plugins run inline on it).
#pragma once

#include "dds/user_shard.h"
#include "host/clock.h"
#include "host/transport.h"

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace earmag::replay {

class LockstepTransport final : public host::Transport {
 public:
  // clock (not owned) stamps what plugins publish. shard: the host's
  // (host.shard): a reader of a type keyed by a user or device id gets only
  // that shard's samples, as the host's DDS readers would (dds/user_shard.h).
  explicit LockstepTransport(const host::Clock& clock, dds::Shard shard = {}) : clock_(clock), shard_(shard) {}
  LockstepTransport(const LockstepTransport&) = delete;
  LockstepTransport& operator=(const LockstepTransport&) = delete;

  struct Published {
    std::string topic;  // resolved name
    std::string type_name;
    std::vector<uint8_t> cdr;
    int64_t time_ns = 0;  // host clock when written
    std::string writer;   // the writer's tag
  };
  // The writer a recording's samples are delivered as (host.authority).
  static constexpr const char* kRecordingWriter = "(recording)";

  Result<std::unique_ptr<host::TransportWriter>> open_writer(const std::string& topic,
                                                             const std::string& type_name,
                                                             const std::string& writer_tag) override;
  Result<std::unique_ptr<host::TransportReader>> open_reader(const std::string& topic,
                                                             const std::string& type_name,
                                                             Delivery delivery) override;

  // Hands one sample to every enabled reader of topic; returns how many.
  size_t deliver(const std::string& topic, const std::vector<uint8_t>& cdr, int64_t source_time_ns,
                 const std::string& writer = kRecordingWriter);
  // The oldest sample published and not yet taken; false when none.
  bool take(Published* out);

  // Topics some open reader / writer uses, with the type it declared.
  std::map<std::string, std::string> reader_types() const;
  std::map<std::string, std::string> writer_types() const;

  struct Subscriber {
    std::string type_name;
    Delivery delivery;
    bool enabled = false;
    bool closed = false;
    bool in_shard_only = false;  // a type split by shard, under a host.shard: only that shard's samples
  };

 private:
  const host::Clock& clock_;
  const dds::Shard shard_;
  std::map<std::string, std::vector<std::shared_ptr<Subscriber>>> readers_;
  std::map<std::string, std::string> writer_types_;
  std::deque<Published> outbox_;
};

}  // namespace earmag::replay

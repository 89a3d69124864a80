// Writes earmag messages into an MCAP recording the way every earmag tool does.
//
// One channel per logical topic ("raw/mag"), message encoding "cdr" (the bytes
// exactly as on DDS), one schema per IDL type with encoding "omgidl" whose data
// is a self-contained IDL text (common.idl followed by the type's own file,
// #include lines removed), so Foxglove and any omgidl reader can decode a
// recording without earmag. Channel metadata records the IDL type, the QoS
// class and the DDS topic name the data came from (or would go to).
//
//   auto w = RecordingWriter::open("run.mcap", "earmag sim");
//   w->write("raw/mag", "earmag::msg::MagBatch", log_time_ns, publish_time_ns, cdr);
//   w->close();
#pragma once

#include "mcap/mcap_writer.h"
#include "util/result.h"

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace earmag::recording {

// The self-contained omgidl schema text for an earmag type, or an error for
// an unknown type.
Result<std::string> schema_text(const std::string& type_name);

class RecordingWriter {
 public:
  static Result<RecordingWriter> open(const std::string& path, const std::string& library,
                                      const std::string& topic_namespace = "earmag");
  RecordingWriter(RecordingWriter&&) noexcept = default;
  RecordingWriter& operator=(RecordingWriter&&) noexcept = default;

  // Adds the message; creates the topic's channel (and the type's schema) on
  // first use. A topic always carries one type.
  Status write(const std::string& topic, const std::string& type_name, uint64_t log_time_ns,
               uint64_t publish_time_ns, const std::vector<uint8_t>& cdr);
  Status close();
  uint64_t message_count() const { return writer_.message_count(); }
  uint64_t bytes_written() const { return writer_.bytes_written(); }
  const std::map<std::string, uint64_t>& per_topic() const { return per_topic_; }

 private:
  RecordingWriter(mcap::Writer w, std::string ns) : writer_(std::move(w)), namespace_(std::move(ns)) {}
  struct ChannelInfo {
    uint16_t id;
    std::string type_name;
    uint32_t sequence = 0;
  };
  mcap::Writer writer_;
  std::string namespace_;
  std::map<std::string, uint16_t> schemas_;   // type -> schema id
  std::map<std::string, ChannelInfo> channels_;  // topic -> channel
  std::map<std::string, uint64_t> per_topic_;
};

}  // namespace earmag::recording

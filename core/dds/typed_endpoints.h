// Typed wrappers over DdsWriter/DdsReader for processes that hold C++
// messages: the CLI, the simulator, the demo and tests.
#pragma once

#include "dds/dds_context.h"
#include "earmag/messages.hpp"

#include <functional>
#include <memory>

namespace earmag::dds {

template <typename T>
class TypedWriter {
 public:
  // writer_tag: what readers are told wrote the samples (dds/writer_tags.h).
  static Result<TypedWriter> create(DdsContext& ctx, const std::string& topic, const std::string& writer_tag = {}) {
    auto w = ctx.create_writer(topic, sdk::MsgTraits<T>::type_name, writer_tag);
    if (!w) return w.error();
    return TypedWriter(std::move(*w));
  }
  Status write(const T& msg) {
    sdk::cdr_encode(msg, buffer_);
    return writer_->write(buffer_.data(), buffer_.size());
  }
  DdsWriter& raw() { return *writer_; }

 private:
  explicit TypedWriter(std::unique_ptr<DdsWriter> w) : writer_(std::move(w)) {}
  std::unique_ptr<DdsWriter> writer_;
  std::vector<uint8_t> buffer_;
};

// Calls on_sample with each decoded message (on a Fast DDS thread); malformed
// samples go to on_malformed (counted by the caller).
template <typename T>
Result<std::unique_ptr<DdsReader>> make_typed_reader(
    DdsContext& ctx, const std::string& topic, std::function<void(const T&, int64_t)> on_sample,
    std::function<void()> on_malformed = [] {}) {
  return ctx.create_reader(topic, sdk::MsgTraits<T>::type_name,
                           [on_sample = std::move(on_sample),
                            on_malformed = std::move(on_malformed)](const DdsReader::Sample& s) {
                             T msg;
                             if (sdk::cdr_decode(s.cdr.data(), s.cdr.size(), msg))
                               on_sample(msg, s.source_time_ns);
                             else
                               on_malformed();
                           });
}

// Reads topic `heading` (one HeadingBatch per magnetometer packet) and calls
// on_heading with each heading of each batch, in order: for the tools and
// tests that look at headings one at a time.
inline Result<std::unique_ptr<DdsReader>> make_heading_reader(
    DdsContext& ctx, const std::string& topic, std::function<void(const msg::Heading&, int64_t)> on_heading,
    std::function<void()> on_malformed = [] {}) {
  return make_typed_reader<msg::HeadingBatch>(
      ctx, topic,
      [on_heading = std::move(on_heading)](const msg::HeadingBatch& b, int64_t source_time_ns) {
        for (const auto& h : b.headings()) on_heading(h, source_time_ns);
      },
      std::move(on_malformed));
}

// The same for topic `heading/fused` (one FusedHeadingBatch per heading batch).
inline Result<std::unique_ptr<DdsReader>> make_fused_reader(
    DdsContext& ctx, const std::string& topic, std::function<void(const msg::FusedHeading&, int64_t)> on_fused,
    std::function<void()> on_malformed = [] {}) {
  return make_typed_reader<msg::FusedHeadingBatch>(
      ctx, topic,
      [on_fused = std::move(on_fused)](const msg::FusedHeadingBatch& b, int64_t source_time_ns) {
        for (const auto& f : b.headings()) on_fused(f, source_time_ns);
      },
      std::move(on_malformed));
}

}  // namespace earmag::dds

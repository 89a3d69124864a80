// Typed wrappers over DdsWriter/DdsReader for processes that hold C++
// messages: the CLI, the simulator, the demo and tests.
#pragma once

#include "dds/dds_context.h"
#include "earmag/messages.hpp"

#include <functional>
#include <memory>
#include <type_traits>
#include <utility>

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

// Reads a topic of batches (HeadingBatch, FusedHeadingBatch) and calls
// on_element with each element of each batch, in order: for the tools and tests
// that look at headings one at a time.
template <typename Batch>
Result<std::unique_ptr<DdsReader>> make_flat_reader(
    DdsContext& ctx, const std::string& topic,
    std::function<void(const typename std::decay_t<decltype(std::declval<Batch>().headings())>::value_type&, int64_t)>
        on_element,
    std::function<void()> on_malformed = [] {}) {
  return make_typed_reader<Batch>(
      ctx, topic,
      [on_element = std::move(on_element)](const Batch& b, int64_t source_time_ns) {
        for (const auto& e : b.headings()) on_element(e, source_time_ns);
      },
      std::move(on_malformed));
}

// Topic `heading`: one HeadingBatch per magnetometer packet.
inline Result<std::unique_ptr<DdsReader>> make_heading_reader(
    DdsContext& ctx, const std::string& topic, std::function<void(const msg::Heading&, int64_t)> on_heading,
    std::function<void()> on_malformed = [] {}) {
  return make_flat_reader<msg::HeadingBatch>(ctx, topic, std::move(on_heading), std::move(on_malformed));
}

// Topic `heading/fused`: one FusedHeadingBatch per heading batch.
inline Result<std::unique_ptr<DdsReader>> make_fused_reader(
    DdsContext& ctx, const std::string& topic, std::function<void(const msg::FusedHeading&, int64_t)> on_fused,
    std::function<void()> on_malformed = [] {}) {
  return make_flat_reader<msg::FusedHeadingBatch>(ctx, topic, std::move(on_fused), std::move(on_malformed));
}

}  // namespace earmag::dds

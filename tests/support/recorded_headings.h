// The headings of a recorded `heading` or `heading/fused` message, for tests:
// those topics carry one HeadingBatch per magnetometer batch and one
// FusedHeadingBatch per heading batch (idl/heading.idl).
#pragma once

#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "earmag/messages.hpp"
#include "mcap/mcap_reader.h"

namespace earmag::testing {

// A recorded batch's elements, in order; a test failure when it does not decode.
template <typename Batch>
auto recorded_batch(const mcap::MessageView& m) {
  Batch b;
  if (!sdk::cdr_decode(m.data, m.size, b)) {
    ADD_FAILURE() << "a message of " << m.size << " bytes does not decode as " << sdk::MsgTraits<Batch>::type_name;
    b.headings().clear();
  }
  return std::move(b.headings());
}

inline std::vector<msg::Heading> recorded_headings(const mcap::MessageView& m) {
  return recorded_batch<msg::HeadingBatch>(m);
}
inline std::vector<msg::FusedHeading> recorded_fused(const mcap::MessageView& m) {
  return recorded_batch<msg::FusedHeadingBatch>(m);
}

}  // namespace earmag::testing

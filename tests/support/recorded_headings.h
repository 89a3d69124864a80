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

// The batch's headings, in order; a test failure when it does not decode.
inline std::vector<msg::Heading> recorded_headings(const mcap::MessageView& m) {
  msg::HeadingBatch b;
  if (!sdk::cdr_decode(m.data, m.size, b)) {
    ADD_FAILURE() << "a heading message of " << m.size << " bytes does not decode as HeadingBatch";
    return {};
  }
  return std::move(b.headings());
}

// The same for a recorded `heading/fused` message (a FusedHeadingBatch).
inline std::vector<msg::FusedHeading> recorded_fused(const mcap::MessageView& m) {
  msg::FusedHeadingBatch b;
  if (!sdk::cdr_decode(m.data, m.size, b)) {
    ADD_FAILURE() << "a heading/fused message of " << m.size << " bytes does not decode as FusedHeadingBatch";
    return {};
  }
  return std::move(b.headings());
}

}  // namespace earmag::testing

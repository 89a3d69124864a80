// A recording's messages as a list, for tests: mcap::copy_messages, failing the
// test when the file cannot be read back.
//
// Returned by value, so `for (const auto& m : recorded_messages(*reader).views)`
// keeps the copies alive for the loop.
#pragma once

#include <gtest/gtest.h>

#include <utility>

#include "mcap/mcap_reader.h"

namespace earmag::testing {

inline mcap::MessageCopies recorded_messages(const mcap::Reader& reader,
                                             mcap::Reader::Order order = mcap::Reader::Order::kFile) {
  Result<mcap::MessageCopies> copies = mcap::copy_messages(reader, order);
  if (!copies) {
    ADD_FAILURE() << copies.error().message;
    return mcap::MessageCopies{};
  }
  return std::move(*copies);
}

inline mcap::MessageCopies recorded_messages_by_log_time(const mcap::Reader& reader) {
  return recorded_messages(reader, mcap::Reader::Order::kLogTime);
}

}  // namespace earmag::testing

// One message of the recording being made: topic, type, log time and the CDR
// bytes exactly as they would cross DDS.
//
// Why a plain list: each stream (earbud, phone, truth) is produced on its own,
// then the importer sorts the union by log time (stable, so equal times keep
// the order the streams were appended in) and writes it. A trial is at most a
// few hundred thousand small messages; holding them is cheaper than a merge.
#pragma once

#include "earmag/messages.hpp"

#include <cstdint>
#include <vector>

namespace earmag::broad {

struct OutMessage {
  const char* topic = "";      // logical topic, e.g. "raw/mag"
  const char* type_name = "";  // IDL type, e.g. "earmag::msg::MagBatch"
  int64_t log_time_ns = 0;     // the message's (last) sample time, UNIX ns
  std::vector<uint8_t> cdr;
};

template <class T>
void push_message(std::vector<OutMessage>* out, const char* topic, int64_t log_time_ns, const T& msg) {
  OutMessage m;
  m.topic = topic;
  m.type_name = sdk::MsgTraits<T>::type_name;
  m.log_time_ns = log_time_ns;
  sdk::cdr_encode(msg, m.cdr);
  out->push_back(std::move(m));
}

}  // namespace earmag::broad

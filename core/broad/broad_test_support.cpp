#include "broad_test_support.h"
#include "support/recorded_messages.h"

#include "mcap/mcap_reader.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>

namespace earmag::broad::testing {
namespace {

const Trial& load(const char* name) {
  static std::map<std::string, Trial> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    auto t = read_trial_csv(fixture(name));
    if (!t) {
      ADD_FAILURE() << t.error().message;
      static const Trial empty;
      return empty;
    }
    it = cache.emplace(name, std::move(*t)).first;
  }
  return it->second;
}

template <class T>
void take(const mcap::MessageView& m, std::vector<T>* out, std::vector<uint64_t>* log) {
  T msg;
  if (!sdk::cdr_decode(m.data, m.size, msg)) {
    ADD_FAILURE() << "undecodable " << sdk::MsgTraits<T>::type_name << " at " << m.log_time;
    return;
  }
  out->push_back(msg);
  log->push_back(m.log_time);
}

}  // namespace

std::string fixture(const std::string& name) { return std::string(EARMAG_SOURCE_DIR) + "/tests/fixtures/broad/" + name; }

const Trial& excerpt() { return load(kExcerpt); }
const Trial& dropout_excerpt() { return load(kDropoutExcerpt); }

std::string temp_path(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string p = ::testing::TempDir() + "broad_" + (info ? std::string(info->test_suite_name()) + "_" + info->name() : "x") +
                  "_" + name;
  std::remove(p.c_str());
  std::remove((p + ".part").c_str());
  return p;
}

std::vector<uint8_t> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

Decoded decode(const std::string& path) {
  Decoded d;
  auto r = mcap::Reader::open(path);
  if (!r) {
    ADD_FAILURE() << r.error().message;
    return d;
  }
  for (const mcap::MessageView& m : earmag::testing::recorded_messages(*r).views) {
    const std::string& topic = r->channels().at(m.channel_id).topic;
    d.log_times.push_back(m.log_time);
    d.topics.push_back(topic);
    if (topic == "raw/mag") {
      take(m, &d.mag, &d.mag_log);
    } else if (topic == "raw/imu") {
      take(m, &d.imu, &d.imu_log);
    } else if (topic == "phone/state") {
      take(m, &d.states, &d.state_log);
    } else if (topic == "phone/event") {
      take(m, &d.events, &d.event_log);
    } else if (topic == "truth") {
      take(m, &d.truth, &d.truth_log);
    } else {
      ADD_FAILURE() << "unexpected topic " << topic;
    }
  }
  return d;
}

Imported import_and_decode(const Trial& trial, const ImportOptions& o, const std::string& name) {
  Imported out;
  out.path = temp_path(name);
  auto s = import_trial(trial, o, out.path);
  if (!s) {
    ADD_FAILURE() << s.error().message;
    return out;
  }
  out.summary = *s;
  out.d = decode(out.path);
  return out;
}

}  // namespace earmag::broad::testing

// A simulated run written to a recording the way `earmag sim --out` writes it
// (log time = publish time), for tests that replay or evaluate recordings.
#pragma once

#include "recording/recording_writer.h"
#include "sim/simulator.h"
#include "util/result.h"

#include <string>

namespace earmag::test {

// Writes `scenario` under `options` to path.
inline Status write_simulation(const std::string& path, const sim::Scenario& scenario, const sim::SimOptions& options) {
  auto s = sim::Simulator::create(scenario, options);
  if (!s) return s.error();
  auto w = recording::RecordingWriter::open(path, "earmag test");
  if (!w) return w.error();
  sim::OutMessage m;
  while (s->next(&m))
    if (Status st = w->write(m.topic, m.type_name, static_cast<uint64_t>(m.log_time_ns),
                             static_cast<uint64_t>(m.log_time_ns), m.cdr);
        !st)
      return st;
  return w->close();
}

// Writes preset `scenario` under `options` to path.
inline Status write_simulation(const std::string& path, const std::string& scenario, const sim::SimOptions& options) {
  auto sc = sim::preset(scenario);
  if (!sc) return sc.error();
  return write_simulation(path, *sc, options);
}

}  // namespace earmag::test

#include "security/roles.h"

#include <initializer_list>

namespace earmag::security {

namespace {

using Topics = std::vector<std::string>;

// Topics of one kind, in any namespace (docs/topics.md lists them).
const Topics& bridge_topics() {
  static const Topics t = {"*/raw/mag", "*/raw/imu", "*/phone/state", "*/phone/event"};
  return t;
}
const Topics& pipeline_topics() {
  static const Topics t = {"*/alignment/candidate", "*/calibration/reference", "*/calibration",
                           "*/calibration/health", "*/calibration/interference", "*/heading",
                           "*/orientation", "*/heading/fused"};
  return t;
}
const Topics& heading_topics() {
  static const Topics t = {"*/heading", "*/heading/fused"};
  return t;
}
const Topics& diagnostics_topics() {
  static const Topics t = {"*/diagnostics", "*/diagnostics/ingress"};
  return t;
}
const Topics& truth_topics() {
  static const Topics t = {"*/truth"};
  return t;
}

Topics join(std::initializer_list<const Topics*> lists) {
  Topics out;
  for (const Topics* l : lists) out.insert(out.end(), l->begin(), l->end());
  return out;
}

}  // namespace

const std::vector<Role>& roles() {
  static const std::vector<Role> table = {
      {"bridge", "an earbud or phone bridge: writes the sensors' topics, reads nothing", bridge_topics(), {}},
      {"simulator",
       "a test bed standing in for bridges (`sim --live`, `replay` of a recording's inputs): a bridge that "
       "also writes ground truth",
       join({&bridge_topics(), &truth_topics()}),
       {}},
      {"gateway",
       "a host (`earmag run`): reads the sensors' topics and its stages' own, writes the pipeline's topics "
       "and diagnostics",
       join({&pipeline_topics(), &diagnostics_topics()}),
       join({&bridge_topics(), &pipeline_topics()})},
      {"viewer", "an application: reads headings and diagnostics", {},
       join({&heading_topics(), &diagnostics_topics()})},
      {"recorder", "`earmag record`, the bench's bare subscriber: reads every topic", {}, {"*"}},
      {"operator", "`earmag status`, `earmag echo diagnostics`: reads diagnostics", {}, diagnostics_topics()},
  };
  return table;
}

const Role* find_role(const std::string& name) {
  for (const Role& r : roles())
    if (r.name == name) return &r;
  return nullptr;
}

std::string role_names() {
  std::string out;
  for (const Role& r : roles()) out += (out.empty() ? "" : ", ") + r.name;
  return out;
}

}  // namespace earmag::security

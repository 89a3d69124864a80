// Options and helpers shared by the CLI commands.
#pragma once

#include "dds/dds_context.h"
#include "dds/topic_names.h"

#include <CLI/CLI.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace earmag::cli {

// How a command that is not a host reaches the DDS domain.
struct DdsOptions {
  uint32_t domain_id = 0;
  std::string profile_file;  // empty: default_profile_file()
  std::string profile_name = "earmag";
  std::string topic_namespace = "earmag";
  dds::Capacity capacity;  // --capacity-devices/--capacity-users: what the tool's endpoints are sized for
  std::string security_dir;  // --security: a DDS Security identity directory; empty: not secured

  // The participant's options (secured when --security names an identity).
  dds::ParticipantOptions participant(const std::string& name) const;
  dds::TopicNames topics() const { return dds::TopicNames(topic_namespace); }
};

void add_dds_options(CLI::App& cmd, DdsOptions& o);

// The tool's participant (named TOOL, e.g. "earmag record"); null after saying
// why on stderr as "TOOL: ...".
std::unique_ptr<dds::DdsContext> open_dds(const DdsOptions& o, const std::string& tool);

// The UDP loopback profile shipped with earmag: installed next to the binary
// (<exe>/../share/earmag/profiles) or in the source tree of this build.
std::string default_profile_file();
// The installed/source deploy directory holding profiles and configs.
std::string deploy_dir();

// Says on stderr what a tool's reader lost inside DDS, if anything
// ("earmag echo: 12 samples lost in DDS on earmag/raw/mag (...)").
void report_dds_loss(const std::string& tool, const dds::DdsReader& reader);

// Sends Fast DDS's own log to stderr (stdout carries command output, e.g. JSON lines).
void route_dds_log_to_stderr();

}  // namespace earmag::cli

#include "cli/common.h"

#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>

#include <filesystem>
#include <iostream>

#ifndef EARMAG_SOURCE_DEPLOY_DIR
#define EARMAG_SOURCE_DEPLOY_DIR ""
#endif

namespace earmag::cli {
namespace fs = std::filesystem;

dds::ParticipantOptions DdsOptions::participant(const std::string& name) const {
  dds::ParticipantOptions p;
  p.domain_id = domain_id;
  p.profile_file = profile_file.empty() ? default_profile_file() : profile_file;
  p.profile_name = profile_name;
  p.participant_name = name;
  p.capacity = capacity;
  p.security_dir = security_dir;
  return p;
}

void add_dds_options(CLI::App& cmd, DdsOptions& o) {
  cmd.add_option("--domain", o.domain_id, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  cmd.add_option("--profile", o.profile_file, "Fast DDS XML profile file (default: the UDP loopback profile)");
  cmd.add_option("--profile-name", o.profile_name, "participant profile inside the file")->capture_default_str();
  cmd.add_option("--namespace", o.topic_namespace, "topic namespace")->capture_default_str();
  cmd.add_option("--capacity-devices", o.capacity.devices,
                 "devices the DDS endpoints are sized for (as host.capacity.devices)")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  cmd.add_option("--capacity-users", o.capacity.users,
                 "users the DDS endpoints are sized for (as host.capacity.users)")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  cmd.add_option("--security", o.security_dir,
                 "join a secured domain as this DDS Security identity (a directory of `earmag security add`)");
}

std::unique_ptr<dds::DdsContext> open_dds(const DdsOptions& o, const std::string& tool) {
  auto ctx = dds::DdsContext::create(o.participant(tool));
  if (!ctx) {
    std::cerr << tool << ": " << ctx.error().message << "\n";
    return nullptr;
  }
  return std::move(*ctx);
}

std::string deploy_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path() / ".." / "share" / "earmag";
    if (fs::is_directory(installed / "profiles", ec)) return installed.lexically_normal().string();
  }
  return EARMAG_SOURCE_DEPLOY_DIR;
}

std::string default_profile_file() {
  return (fs::path(deploy_dir()) / "profiles" / "udp_loopback.xml").string();
}

void report_dds_loss(const std::string& tool, const dds::DdsReader& reader) {
  const auto l = reader.loss();
  if (l.total() == 0) return;
  std::cerr << tool << ": " << l.total() << " samples lost in DDS on " << reader.topic() << " ("
            << l.lost << " lost, " << l.rejected_instances << " rejected at the instance limit, "
            << l.rejected_samples << " at the sample limit, " << l.rejected_per_instance
            << " at the per-instance limit; size with --capacity-devices/--capacity-users)\n";
}

void route_dds_log_to_stderr() {
  using eprosima::fastdds::dds::Log;
  Log::ClearConsumers();
  auto consumer = std::make_unique<eprosima::fastdds::dds::StdoutErrConsumer>();
  consumer->stderr_threshold(Log::Kind::Info);
  Log::RegisterConsumer(std::move(consumer));
  Log::SetVerbosity(Log::Kind::Warning);
}

}  // namespace earmag::cli

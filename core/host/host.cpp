#include "host/host.h"

#include "host/diagnostics_message.h"
#include "host/ingress_report.h"

#include <spdlog/spdlog.h>

namespace earmag::host {

namespace {

// A plugin that reads the site while the config sets none runs with the
// default place (the simulator's, Cambridge UK): anywhere else its expected
// field is wrong and references are refused on magnitude or dip. Say so once.
void warn_unset_site(const config::HostConfig& config, const config::PluginConfig& p, const PluginLibrary& lib,
                     bool& warned) {
  if (warned || config.host_blocks_set.count("site")) return;
  for (const auto& block : lib.host_settings())
    if (block == "site") {
      spdlog::warn("{}: plugin '{}' reads the host's site:, which {} does not set: it uses the default place "
                   "(latitude {}, longitude {}); set site: for this gateway",
                   p.where, p.name, config.file, config.host_settings.at("site.latitude_deg"),
                   config.host_settings.at("site.longitude_deg"));
      warned = true;
      return;
    }
}

}  // namespace

Result<std::unique_ptr<Host>> Host::prepare(const config::HostConfig& config,
                                            StartFailure* failure) {
  auto fail = [&](StartFailure kind, Error e) {
    if (failure != nullptr) *failure = kind;
    return e;
  };
  std::unique_ptr<Host> host(new Host(config));
  const dds::TopicNames names(config.topic_namespace, config.remaps);
  for (const auto& [topic, instance] : config.authority) host->authority_[names.resolve(topic)] = instance;
  bool warned_site = false;
  for (const auto& p : config.plugins) {
    auto lib = PluginLibrary::open(p.library_path);
    if (!lib)
      return fail(StartFailure::kPlugin,
                  make_error(p.where + ": plugin '" + p.name + "': " + lib.error().message));
    if (Status s = config::check_remaps(p, (*lib)->table()); !s)
      return fail(StartFailure::kConfig, s.error());
    warn_unset_site(config, p, **lib, warned_site);
    auto params = config::resolve_params(p, config.file, (*lib)->table());
    if (!params) return fail(StartFailure::kConfig, params.error());
    host->prepared_.push_back(Prepared{std::move(*lib), std::move(*params)});
  }
  return host;
}

Host::~Host() { stop(); }

Status Host::start() {
  dds::ParticipantOptions opts;
  opts.domain_id = config_.domain_id;
  opts.profile_file = config_.profile_file;
  opts.profile_name = config_.profile_name;
  opts.participant_name = "earmag host " + config_.host_id;
  opts.capacity = config_.capacity;
  opts.security_dir = config_.security_dir;
  opts.shard = config_.shard;
  opts.ownership_strength = config_.ownership_strength;
  opts.lease_s = config_.lease_s;
  auto ctx = dds::DdsContext::create(opts);
  if (!ctx) {
    failure_ = StartFailure::kDds;
    return ctx.error();
  }
  dds_ = std::move(*ctx);
  spdlog::info("host '{}': DDS participant on {}; capacity {} devices, {} users; {}; heading ownership strength {}",
               config_.host_id, dds_->description(), config_.capacity.devices, config_.capacity.users,
               config_.shard.everyone() ? std::string("serving every user")
                                        : "serving shard " + std::to_string(config_.shard.index) + " of " +
                                              std::to_string(config_.shard.count),
               config_.ownership_strength);
  std::set<std::string> identified;
  for (const auto& [topic, instance] : authority_) identified.insert(topic);
  dds_transport_ = std::make_unique<DdsTransport>(*dds_, config_.capacity_idle_timeout_s, std::move(identified));
  live_timers_ = std::make_unique<LiveTimerService>(system_clock_);
  if (config_.workers > 0)
    executor_ = std::make_unique<Executor>(config_.workers, std::chrono::microseconds(config_.wake_coalesce_us));
  HostRuntime runtime;
  runtime.transport = dds_transport_.get();
  runtime.clock = &system_clock_;
  runtime.timers = live_timers_.get();
  return start_plugins(runtime);
}

Status Host::start_with(const HostRuntime& runtime) {
  if (runtime.transport == nullptr || runtime.clock == nullptr) {
    failure_ = StartFailure::kConfig;
    return make_error("host '" + config_.host_id + "': a runtime needs a transport and a clock");
  }
  return start_plugins(runtime);
}

Status Host::start_plugins(const HostRuntime& runtime) {
  clock_ = runtime.clock;
  timers_ = runtime.timers;
  started_ns_ = clock_->now_ns();

  const dds::TopicNames names(config_.topic_namespace, config_.remaps);
  auto diag = runtime.transport->open_writer(names.resolve("diagnostics"), "earmag::msg::Diagnostics",
                                             "host:" + config_.host_id);
  if (!diag) {
    failure_ = StartFailure::kDds;
    stop();
    return diag.error();
  }
  diagnostics_ = std::move(*diag);
  if (dds_transport_) {
    auto ingress = runtime.transport->open_writer(names.resolve("diagnostics/ingress"),
                                                  "earmag::msg::IngressDiagnostics", "host:" + config_.host_id);
    if (!ingress) {
      failure_ = StartFailure::kDds;
      stop();
      return ingress.error();
    }
    ingress_diagnostics_ = std::move(*ingress);
  }

  HostServices services;
  services.transport = runtime.transport;
  services.clock = clock_;
  services.timers = timers_;
  services.topics = names;
  services.queue_capacity = config_.queue_capacity;
  services.inline_execution = runtime.inline_execution;
  services.executor = runtime.inline_execution ? nullptr : executor_.get();
  services.host_settings = &config_.host_settings;
  services.authority = &authority_;
  for (size_t i = 0; i < config_.plugins.size(); ++i) {
    const auto& pc = config_.plugins[i];
    instances_.push_back(std::make_unique<PluginInstance>(pc.name, prepared_[i].library, services,
                                                          pc.remaps));
    if (Status s = instances_.back()->configure(prepared_[i].params); !s) {
      failure_ = StartFailure::kPlugin;
      stop();
      return make_error(pc.where + ": " + s.message());
    }
  }
  for (size_t i = 0; i < instances_.size(); ++i) {
    if (Status s = instances_[i]->activate(); !s) {
      failure_ = StartFailure::kPlugin;
      stop();
      return make_error(config_.plugins[i].where + ": " + s.message());
    }
  }
  for (const auto& inst : instances_) {
    const auto& t = inst->library().table();
    spdlog::info("plugin '{}' ({} {}) active: reads [{}] writes [{}]", inst->name(), t.name,
                 t.version, fmt::join(inst->input_topics(), ", "),
                 fmt::join(inst->output_topics(), ", "));
  }
  return Status::Ok();
}

void Host::publish_diagnostics() {
  if (!diagnostics_) return;
  const int64_t now = clock_->now_ns();
  std::vector<uint8_t> cdr;
  for (const auto& inst : instances_) {
    const msg::Diagnostics d =
        make_diagnostics(config_.host_id, *inst, now, (now - started_ns_) / 1000000);
    sdk::cdr_encode(d, cdr);
    if (Status s = diagnostics_->write(cdr.data(), cdr.size()); !s)
      spdlog::warn("diagnostics: {}", s.message());
  }
  if (dds_ && dds_->secured()) {
    sdk::cdr_encode(make_security_diagnostics(config_.host_id, dds_->refused_participants(), now,
                                              (now - started_ns_) / 1000000),
                    cdr);
    if (Status s = diagnostics_->write(cdr.data(), cdr.size()); !s) spdlog::warn("diagnostics: {}", s.message());
  }
  publish_ingress_diagnostics();
}

void Host::check_watchdog() {
  if (config_.watchdog_s <= 0) return;
  const int64_t now = monotonic_ns();
  for (const auto& inst : instances_) inst->watchdog(now, static_cast<int64_t>(config_.watchdog_s * 1e9));
}

void Host::publish_ingress_diagnostics() {
  if (!ingress_diagnostics_ || !dds_transport_) return;
  const int64_t now = clock_->now_ns();
  std::vector<uint8_t> cdr;
  for (msg::IngressDiagnostics& d : dds_transport_->ingress(config_.host_id)) {
    d.sample_time_ns(now);
    d.receive_time_ns(now);
    sdk::cdr_encode(d, cdr);
    if (Status s = ingress_diagnostics_->write(cdr.data(), cdr.size()); !s)
      spdlog::warn("diagnostics/ingress: {}", s.message());
  }
}

void Host::report_loss() const {
  std::vector<std::string> lines;
  if (dds_transport_) {
    for (const auto& d : dds_transport_->ingress(config_.host_id)) {
      const std::string what = describe_loss(d);
      if (!what.empty()) lines.push_back(d.topic().to_string() + ": " + what);
    }
  }
  for (const auto& inst : instances_) {
    const InstanceSnapshot s = inst->snapshot();
    if (s.dropped > 0)
      lines.push_back("plugin '" + inst->name() + "': " + std::to_string(s.dropped) +
                      " inputs dropped (queue full, inactive or in error)");
  }
  if (lines.empty()) {
    spdlog::info("host '{}': no data lost", config_.host_id);
    return;
  }
  spdlog::warn("host '{}': data was lost during this run:", config_.host_id);
  for (const auto& l : lines) spdlog::warn("  {}", l);
}

void Host::stop() {
  if (stopped_) return;
  stopped_ = true;
  // Before the endpoints close (each topic's ingress goes with its last reader).
  if (!instances_.empty()) {
    publish_ingress_diagnostics();
    report_loss();
  }
  // 1. Plugins stop producing (deactivate, cleanup) and their endpoints close.
  for (auto it = instances_.rbegin(); it != instances_.rend(); ++it) (*it)->shutdown();
  if (timers_ != nullptr) timers_->stop();
  // A last word on diagnostics: every plugin FINALIZED, with its final counters.
  publish_diagnostics();
  // 2. Every remaining DDS entity, then the participant.
  diagnostics_.reset();
  ingress_diagnostics_.reset();
  dds_transport_.reset();
  live_timers_.reset();
  dds_.reset();
  // 3. Plugin objects, then (with prepared_) the libraries. A hung instance's
  // call may still be running: it, its plugin object and (through it) its
  // library are left alive until the process ends.
  for (auto& inst : instances_) {
    if (inst->hung()) {
      spdlog::warn("plugin '{}' is hung: left to the end of the process", inst->name());
      (void)inst.release();
      continue;
    }
    inst->destroy_plugin();
  }
  instances_.clear();
  executor_.reset();  // every strand has stopped
  prepared_.clear();
}

}  // namespace earmag::host

// `earmag bench gateway`: what a gateway costs per user, measured as an
// operator would see it, with DDS's own cost beside it in the same run.
//
// One invocation runs the same simulated users (same scenario, seed and
// duration) twice over DDS:
//   1. plumbing: a bare Fast DDS subscriber of the gateway's input topics
//      (same QoS, no plugins: `earmag bench subscriber`) and a host running
//      only the null_sink stage (with the pipeline config's host settings:
//      workers, wake-up coalescing, queues), side by side on the same samples;
//   2. pipeline: a host running the configured pipeline (deploy/gateway.yaml
//      by default), with this process reading heading and heading/fused as an
//      application would, for latency.
// Each process's CPU time and peak RSS come from /proc while it runs; what
// reached each one per topic from its own counters. docs/performance.md says
// what the figures mean; scripts/bench-gateway.sh sweeps the user count.
#include "cli/batch_latency.h"
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "config/host_config.h"
#include "dds/typed_endpoints.h"
#include "msgs/message_catalog.h"
#include "plot/svg_plot.h"
#include "security/identity_store.h"
#include "sim/scenario.h"
#include "sim/simulator.h"
#include "util/process_usage.h"
#include "util/subprocess.h"

#include <fastdds/dds/log/Log.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

namespace earmag::cli {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

const std::vector<std::string> kInputTopics = {"raw/mag", "raw/imu", "phone/state", "phone/event"};

int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The lines a host logs under "data was lost during this run:", joined; "none"
// when it said "no data lost".
std::string stop_summary(const std::string& log) {
  if (log.find("no data lost") != std::string::npos) return "none";
  const auto at = log.find("data was lost during this run:");
  if (at == std::string::npos) return "unknown (the host did not report; see its log)";
  std::stringstream lines(log.substr(at));
  std::string line, out;
  std::getline(lines, line);  // the heading line
  const std::string mark = "warning   ";
  while (std::getline(lines, line)) {
    const auto p = line.find(mark);
    if (p == std::string::npos) break;
    out += (out.empty() ? "" : "; ") + line.substr(p + mark.size());
  }
  return out;
}

// ---- earmag bench subscriber ---------------------------------------------------

struct SubscriberOptions {
  DdsOptions dds;
  std::string topics = "raw/mag,raw/imu,phone/state,phone/event";
};

// Counts what arrives on each topic until SIGINT/SIGTERM, then prints
// {"received": {...}, "lost": {...}} on stdout.
int bare_subscriber(const SubscriberOptions& o) {
  auto ctx = dds::DdsContext::create(o.dds.participant("earmag bench subscriber"));
  if (!ctx) {
    std::cerr << "earmag bench subscriber: " << ctx.error().message << "\n";
    return kExitDds;
  }
  std::vector<std::string> topics;
  std::stringstream list(o.topics);
  for (std::string t; std::getline(list, t, ',');) topics.push_back(t);
  std::vector<std::atomic<uint64_t>> counts(topics.size());
  std::vector<std::unique_ptr<dds::DdsReader>> readers;
  for (size_t i = 0; i < topics.size(); ++i) {
    const char* type = msgs::type_of_standard_topic(topics[i]);
    if (type == nullptr) {
      std::cerr << "earmag bench subscriber: '" << topics[i] << "' is not a standard topic\n";
      return kExitUsage;
    }
    auto r = (*ctx)->create_reader(o.dds.topics().resolve(topics[i]), type,
                                   [&counts, i](const dds::DdsReader::Sample&) { ++counts[i]; });
    if (!r) {
      std::cerr << "earmag bench subscriber: " << r.error().message << "\n";
      return kExitDds;
    }
    readers.push_back(std::move(*r));
  }
  std::cerr << "earmag bench subscriber: ready" << std::endl;
  while (wait_for_stop(1.0) == 0) {
  }
  json received = json::object(), lost = json::object();
  for (size_t i = 0; i < topics.size(); ++i) {
    received[topics[i]] = counts[i].load();
    lost[topics[i]] = readers[i]->loss().total();
  }
  readers.clear();
  std::cout << json{{"received", received}, {"lost", lost}}.dump() << std::endl;
  return kExitOk;
}

// ---- earmag bench gateway ------------------------------------------------------

struct GatewayOptions {
  int users = 10;
  double rate = 1.0;
  double duration_s = 30.0;
  std::string scenario = "wild-outdoor";
  std::string config;   // the pipeline; default <deploy>/gateway.yaml
  std::string profile;  // default: the UDP loopback profile
  uint32_t domain_id = 90;
  uint64_t seed = 1;
  bool json_out = false;
  bool secure = false;  // also run the pipeline under DDS Security, for its cost per message
};

struct ProcessFigures {
  double cpu_s = 0;
  int64_t peak_rss_kb = 0;
  std::map<std::string, uint64_t> received;  // per input topic
  std::map<std::string, uint64_t> lost;
  // Of the gateway's inputs only: the pipeline host also reads its own
  // stages' outputs (heading, calibration/*), which are not input messages.
  uint64_t total_received() const {
    uint64_t n = 0;
    for (const auto& t : kInputTopics) n += received.count(t) ? received.at(t) : 0;
    return n;
  }
};

// A host's figures: CPU between two readings, peak RSS, and per topic what its
// ingress received and lost (diagnostics/ingress).
ProcessFigures host_figures(const ProcessUsage& before, const ProcessUsage& after,
                            const std::map<std::string, msg::IngressDiagnostics>& ingress) {
  ProcessFigures f;
  f.cpu_s = after.cpu_s - before.cpu_s;
  f.peak_rss_kb = after.peak_rss_kb;
  for (const auto& [t, d] : ingress) {
    f.received[t] = d.received();
    f.lost[t] = d.dds_lost() + d.dds_rejected_instances() + d.dds_rejected_samples() +
                d.dds_rejected_per_instance() + d.over_capacity();
  }
  return f;
}

struct PhaseResult {
  double wall_s = 0;  // while the simulator published
  std::map<std::string, ProcessFigures> processes;  // "bare", "null_sink", "pipeline"
  std::vector<double> heading_ms, fused_ms;
  std::vector<double> produced_ms;  // publication -> the heading stage's output (its receive_time_ns)
  std::string host_loss;  // the host's own stop summary
};

class Bench {
 public:
  Bench(GatewayOptions o, std::string dir) : o_(std::move(o)), dir_(std::move(dir)) {}

  int run();

 private:
  Result<std::map<std::string, uint64_t>> published_per_topic(const std::string& scenario_file);
  std::string write_scenario();
  Result<std::string> write_null_sink_config();
  std::string pipeline_config() const { return o_.config.empty() ? deploy_dir() + "/gateway.yaml" : o_.config; }
  Result<Subprocess> start(const std::vector<std::string>& args, const std::string& name);
  bool wait_for_line(const std::string& file, const std::string& text, Subprocess& p, double timeout_s);
  Result<double> run_sim(const std::string& scenario_file, const std::string& ns, int readers);
  Result<PhaseResult> plumbing(const std::string& scenario_file);
  Result<PhaseResult> pipeline(const std::string& scenario_file);
  // A throwaway authority in the scratch directory, and identities for the
  // host (gateway), the simulator (simulator) and the bench's readers (recorder).
  Status make_identities();
  std::string identity(const std::string& name) const { return dir_ + "/security/identities/" + name; }
  std::map<std::string, msg::IngressDiagnostics> host_ingress(dds::DdsContext& ctx,
                                                              const std::string& ns);
  uint32_t capacity_devices() const { return static_cast<uint32_t>(2 * o_.users + 16); }
  std::vector<std::string> dds_args(const std::string& ns) const {
    std::vector<std::string> a = {"--domain", std::to_string(o_.domain_id), "--namespace", ns, "--profile", profile(),
                                  "--capacity-devices", std::to_string(capacity_devices()), "--capacity-users",
                                  std::to_string(o_.users + 8)};
    if (secured_) a.insert(a.end(), {"--security", identity("sim")});
    return a;
  }
  std::string profile() const {
    // Absolute: the generated configs live in a scratch directory and resolve relative paths from there.
    return o_.profile.empty() ? default_profile_file() : fs::absolute(o_.profile).lexically_normal().string();
  }
  // This process's own DDS options: the same domain, profile and sizing.
  DdsOptions bench_dds(const std::string& ns) const {
    DdsOptions d;
    d.domain_id = o_.domain_id;
    d.profile_file = profile();
    d.topic_namespace = ns;
    d.capacity.devices = capacity_devices();
    d.capacity.users = static_cast<uint32_t>(o_.users + 8);
    if (secured_) d.security_dir = identity("bench");
    return d;
  }
  void print(const std::map<std::string, uint64_t>& sent, const PhaseResult& a, const PhaseResult& b,
             const PhaseResult* secured);

  GatewayOptions o_;
  std::string dir_;
  bool secured_ = false;  // the phase running now is secured
};

Status Bench::make_identities() {
  security::AuthorityOptions a;
  a.dir = dir_ + "/security";
  if (auto s = security::init_authority(a); !s) return s;
  for (const auto& [name, role] : {std::pair{"gw", "gateway"}, std::pair{"sim", "simulator"},
                                   std::pair{"bench", "recorder"}}) {
    security::IdentityOptions i;
    i.dir = a.dir;
    i.identity = name;
    i.role = role;
    if (auto r = security::add_identity(i); !r) return r.error();
  }
  return Status::Ok();
}

std::string Bench::write_scenario() {
  // No radio latency: a batch goes out at its last sample's time, so latency
  // is measured from publication (burst_latency.h).
  const std::string path = dir_ + "/bench-scenario.yaml";
  // Packets spread over the period, as independent buds' radios send them: with
  // the simulator's default every bud's packet ends in the same 12.5 ms of each
  // 50 ms, and at 200 users the bursts alone made the median 14 ms.
  std::ofstream(path) << "base: " << o_.scenario << "\nradio:\n  latency_ms: 0\n  spread_packet_phase: true\n";
  return path;
}

Result<std::string> Bench::write_null_sink_config() {
  // The pipeline config's own host settings (workers, wake-up coalescing,
  // queues): the plumbing host differs from the pipeline host by its plugins only.
  auto cfg = config::load_host_config(pipeline_config());
  if (!cfg) return cfg.error();
  const config::HostConfig& host = *cfg;
  const std::string path = dir_ + "/null_sink.yaml";
  std::ofstream(path) << "host:\n  id: bench-null-sink\n  domain_id: " << o_.domain_id
                      << "\n  profile_file: " << profile() << "\n  namespace: bench-plumbing\n"
                      << "  workers: " << host.workers << "\n  wake_coalesce_us: " << host.wake_coalesce_us
                      << "\n  queue_capacity: " << host.queue_capacity << "\n"
                      << "  capacity: { devices: " << capacity_devices() << ", users: " << o_.users + 8
                      << " }\nplugins:\n  - plugin: null_sink\n";
  return path;
}

Result<std::map<std::string, uint64_t>> Bench::published_per_topic(const std::string& scenario_file) {
  auto scenario = sim::resolve_scenario(scenario_file);
  if (!scenario) return scenario.error();
  sim::SimOptions so;
  so.seed = o_.seed;
  so.duration_s = o_.duration_s;
  so.users = o_.users;
  auto simulator = sim::Simulator::create(*scenario, so);
  if (!simulator) return simulator.error();
  std::map<std::string, uint64_t> sent;
  sim::OutMessage m;
  while (simulator->next(&m)) ++sent[m.topic];
  return sent;
}

Result<Subprocess> Bench::start(const std::vector<std::string>& args, const std::string& name) {
  std::vector<std::string> argv = {self_executable()};
  argv.insert(argv.end(), args.begin(), args.end());
  return Subprocess::start({argv, dir_ + "/" + name + ".out", dir_ + "/" + name + ".err"});
}

bool Bench::wait_for_line(const std::string& file, const std::string& text, Subprocess& p,
                          double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (slurp(file).find(text) != std::string::npos) return true;
    if (!p.running() || poll_stop() != 0) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

Result<double> Bench::run_sim(const std::string& scenario_file, const std::string& ns, int readers) {
  std::vector<std::string> args = {"sim", "--live", "--scenario", scenario_file, "--users",
                                   std::to_string(o_.users), "--duration", std::to_string(o_.duration_s),
                                   "--rate", std::to_string(o_.rate), "--seed", std::to_string(o_.seed),
                                   "--wait-for", std::to_string(readers), "-q"};
  for (const auto& a : dds_args(ns)) args.push_back(a);
  auto sim = start(args, "sim-" + ns);
  if (!sim) return sim.error();
  // The simulator waits for the readers, then publishes in real time (or xR).
  const auto t0 = std::chrono::steady_clock::now();
  const double limit_s = o_.duration_s / std::max(o_.rate, 0.01) + 120;
  int rc = -1;
  while ((rc = sim->wait(0.2)) == -1) {
    if (poll_stop() != 0) return make_error("interrupted");
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > limit_s)
      return make_error("earmag sim did not finish in " + std::to_string(limit_s) + " s");
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (rc != 0)
    return make_error("earmag sim exited " + std::to_string(rc) + ": " + slurp(dir_ + "/sim-" + ns + ".err"));
  return wall;
}

std::map<std::string, msg::IngressDiagnostics> Bench::host_ingress(dds::DdsContext& ctx,
                                                                   const std::string& ns) {
  std::mutex m;
  std::map<std::string, msg::IngressDiagnostics> latest;
  const dds::TopicNames names(ns);
  auto r = dds::make_typed_reader<msg::IngressDiagnostics>(
      ctx, names.resolve("diagnostics/ingress"), [&](const msg::IngressDiagnostics& d, int64_t) {
        std::lock_guard<std::mutex> lock(m);
        const std::string t = d.topic().to_string();
        latest[t.substr(ns.size() + 1)] = d;
      });
  if (!r) {
    std::cerr << "earmag bench gateway: " << r.error().message << "\n";
    return latest;
  }
  // Hosts publish every second: two periods see every topic.
  wait_for_stop(2.5);
  r->reset();
  std::lock_guard<std::mutex> lock(m);
  return latest;
}

Result<PhaseResult> Bench::plumbing(const std::string& scenario_file) {
  const std::string ns = "bench-plumbing";
  auto null_sink_config = write_null_sink_config();
  if (!null_sink_config) return null_sink_config.error();
  auto host = start({"run", "--config", *null_sink_config}, "host-null-sink");
  if (!host) return host.error();
  std::vector<std::string> sub_args = {"bench", "subscriber"};
  for (const auto& a : dds_args(ns)) sub_args.push_back(a);
  auto sub = start(sub_args, "bare");
  if (!sub) return sub.error();
  if (!wait_for_line(dir_ + "/host-null-sink.err", "running 1 plugin(s)", *host, 30))
    return make_error("the null_sink host did not start: " + slurp(dir_ + "/host-null-sink.err"));
  if (!wait_for_line(dir_ + "/bare.err", "ready", *sub, 30))
    return make_error("the bare subscriber did not start: " + slurp(dir_ + "/bare.err"));
  auto ctx = dds::DdsContext::create(bench_dds(ns).participant("earmag bench"));
  if (!ctx) return ctx.error();

  auto host0 = process_usage(host->pid()), sub0 = process_usage(sub->pid());
  if (!host0 || !sub0) return make_error("cannot read /proc for the bench's processes");
  PhaseResult r;
  auto wall = run_sim(scenario_file, ns, 2);
  if (!wall) return wall.error();
  r.wall_s = *wall;
  // CPU over the simulator's run only (the same window as wall_s).
  auto host1 = process_usage(host->pid()), sub1 = process_usage(sub->pid());
  if (!host1 || !sub1) return make_error("a bench process died during the run");
  const auto ingress = host_ingress(**ctx, ns);  // also lets the last samples drain
  host->signal(SIGINT);
  sub->signal(SIGINT);
  if (host->wait(30) != 0) return make_error("the null_sink host did not stop cleanly");
  if (sub->wait(30) != 0) return make_error("the bare subscriber did not stop cleanly");

  r.processes["null_sink"] = host_figures(*host0, *host1, ingress);
  ProcessFigures& b = r.processes["bare"];
  b.cpu_s = sub1->cpu_s - sub0->cpu_s;
  b.peak_rss_kb = sub1->peak_rss_kb;
  const auto counts = json::parse(slurp(dir_ + "/bare.out"), nullptr, false);
  if (counts.is_discarded()) return make_error("the bare subscriber printed no counts");
  for (const auto& [t, n] : counts["received"].items()) b.received[t] = n.get<uint64_t>();
  for (const auto& [t, n] : counts["lost"].items()) b.lost[t] = n.get<uint64_t>();
  return r;
}

Result<PhaseResult> Bench::pipeline(const std::string& scenario_file) {
  const std::string config = pipeline_config();
  auto cfg = config::load_host_config(config);
  if (!cfg) return cfg.error();
  const std::string ns = cfg->topic_namespace;
  std::vector<std::string> args = {"run", "--config", config, "--domain", std::to_string(o_.domain_id),
                                   "--profile", profile(), "--host-id", "bench-pipeline",
                                   "--capacity-devices", std::to_string(capacity_devices()),
                                   "--capacity-users", std::to_string(o_.users + 8)};
  if (secured_) args.insert(args.end(), {"--security", identity("gw")});
  const std::string name = secured_ ? "host-pipeline-secured" : "host-pipeline";
  auto host = start(args, name);
  if (!host) return host.error();
  if (!wait_for_line(dir_ + "/" + name + ".err", "plugin(s) from", *host, 60))
    return make_error("the pipeline host did not start: " + slurp(dir_ + "/" + name + ".err"));
  auto ctx = dds::DdsContext::create(bench_dds(ns).participant("earmag bench"));
  if (!ctx) return ctx.error();
  std::mutex m;
  BatchLatency latency;
  const dds::TopicNames names(ns);
  auto hr = dds::make_heading_reader(**ctx, names.resolve("heading"),
                                                 [&](const msg::Heading& h, int64_t) {
                                                   const int64_t now = wall_ns();
                                                   std::lock_guard<std::mutex> lock(m);
                                                   latency.on_heading(h.device_id().to_string(), h.user_id().to_string(),
                                                                      h.sample_time_ns(), h.receive_time_ns(), now);
                                                 });
  auto fr = dds::make_fused_reader(**ctx, names.resolve("heading/fused"),
                                                      [&](const msg::FusedHeading& f, int64_t) {
                                                        const int64_t now = wall_ns();
                                                        std::lock_guard<std::mutex> lock(m);
                                                        latency.on_fused(f.user_id().to_string(), f.sample_time_ns(), now);
                                                      });
  if (!hr || !fr) return make_error("cannot read the pipeline's outputs");

  auto host0 = process_usage(host->pid());
  if (!host0) return host0.error();
  PhaseResult r;
  auto wall = run_sim(scenario_file, ns, 1);
  if (!wall) return wall.error();
  r.wall_s = *wall;
  auto host1 = process_usage(host->pid());
  if (!host1) return make_error("the pipeline host died during the run");
  const auto ingress = host_ingress(**ctx, ns);
  report_dds_loss("earmag bench (heading reader)", **hr);
  report_dds_loss("earmag bench (heading/fused reader)", **fr);
  hr->reset();
  fr->reset();
  host->signal(SIGINT);
  if (host->wait(30) != 0) return make_error("the pipeline host did not stop cleanly");
  {
    std::lock_guard<std::mutex> lock(m);
    latency.finish();
    r.produced_ms = latency.stage_ms();
    r.heading_ms = latency.heading_ms();
    r.fused_ms = latency.fused_ms();
  }
  r.processes["pipeline"] = host_figures(*host0, *host1, ingress);
  r.host_loss = stop_summary(slurp(dir_ + "/" + name + ".err"));
  return r;
}

void Bench::print(const std::map<std::string, uint64_t>& sent, const PhaseResult& a,
                  const PhaseResult& b, const PhaseResult* secured) {
  const auto& bare = a.processes.at("bare");
  const auto& sink = a.processes.at("null_sink");
  const auto& pipe = b.processes.at("pipeline");
  uint64_t inputs_sent = 0;
  for (const auto& t : kInputTopics) inputs_sent += sent.count(t) ? sent.at(t) : 0;
  const auto per_msg_us = [](const ProcessFigures& f) {
    const uint64_t n = f.total_received();
    return n > 0 ? f.cpu_s / static_cast<double>(n) * 1e6 : 0.0;
  };
  const double ratio = per_msg_us(bare) > 0 ? per_msg_us(sink) / per_msg_us(bare) : 0;
  json j = {{"users", o_.users}, {"rate", o_.rate}, {"duration_s", o_.duration_s},
            {"scenario", o_.scenario}, {"profile", fs::path(profile()).filename().string()},
            {"input_messages_sent", inputs_sent},
            {"input_messages_per_s", static_cast<double>(inputs_sent) / b.wall_s},
            {"latency_ms", {{"heading_stage", {{"p50", nearest_rank(b.produced_ms, 0.5)},
                                               {"p99", nearest_rank(b.produced_ms, 0.99)}}},
                            {"heading", {{"p50", nearest_rank(b.heading_ms, 0.5)},
                                         {"p99", nearest_rank(b.heading_ms, 0.99)},
                                         {"bursts", b.heading_ms.size()}}},
                            {"fused", {{"p50", nearest_rank(b.fused_ms, 0.5)},
                                       {"p99", nearest_rank(b.fused_ms, 0.99)},
                                       {"bursts", b.fused_ms.size()}}}}},
            {"null_sink_over_bare", ratio}, {"host_loss", b.host_loss}};
  for (const auto& [name, f, phase] : {std::tuple{"bare", &bare, &a}, std::tuple{"null_sink", &sink, &a},
                                       std::tuple{"pipeline", &pipe, &b}}) {
    j["processes"][name] = {{"cpu_percent_of_one_core", 100.0 * f->cpu_s / phase->wall_s},
                            {"cpu_us_per_input_message", per_msg_us(*f)},
                            {"peak_rss_mb", static_cast<double>(f->peak_rss_kb) / 1024.0},
                            {"received", f->received}, {"lost", f->lost}};
  }
  const ProcessFigures* sec = secured != nullptr ? &secured->processes.at("pipeline") : nullptr;
  if (sec != nullptr) {
    j["processes"]["pipeline_secured"] = {{"cpu_percent_of_one_core", 100.0 * sec->cpu_s / secured->wall_s},
                                          {"cpu_us_per_input_message", per_msg_us(*sec)},
                                          {"peak_rss_mb", static_cast<double>(sec->peak_rss_kb) / 1024.0},
                                          {"received", sec->received}, {"lost", sec->lost}};
    j["security"] = {{"cpu_us_per_input_message", per_msg_us(*sec) - per_msg_us(pipe)},
                     {"secured_over_plain", per_msg_us(pipe) > 0 ? per_msg_us(*sec) / per_msg_us(pipe) : 0.0},
                     {"latency_ms", {{"heading", {{"p50", nearest_rank(secured->heading_ms, 0.5)},
                                                  {"p99", nearest_rank(secured->heading_ms, 0.99)}}},
                                     {"fused", {{"p50", nearest_rank(secured->fused_ms, 0.5)},
                                                {"p99", nearest_rank(secured->fused_ms, 0.99)}}}}},
                     {"host_loss", secured->host_loss}};
  }
  j["sent"] = sent;
  if (o_.json_out) {
    std::cout << j.dump(2) << std::endl;
    return;
  }
  std::printf("earmag bench gateway: %d users, %s, %.0f s at %gx, seed %llu, profile %s\n", o_.users,
              o_.scenario.c_str(), o_.duration_s, o_.rate, static_cast<unsigned long long>(o_.seed),
              profile().c_str());
  std::printf("  %.0f input messages/s (%llu sent on raw/mag, raw/imu, phone/state, phone/event)\n\n",
              static_cast<double>(inputs_sent) / b.wall_s, static_cast<unsigned long long>(inputs_sent));
  std::printf("  %-20s %14s %16s %10s\n", "process", "CPU % of 1 core", "CPU/input msg", "peak RSS");
  for (const auto& [name, f, phase] : {std::tuple{"bare Fast DDS", &bare, &a},
                                       std::tuple{"host + null_sink", &sink, &a},
                                       std::tuple{"host + pipeline", &pipe, &b}})
    std::printf("  %-20s %13.1f%% %13.1f us %7.1f MB\n", name, 100.0 * f->cpu_s / phase->wall_s,
                per_msg_us(*f), static_cast<double>(f->peak_rss_kb) / 1024.0);
  std::printf("  host + null_sink / bare Fast DDS, per input message: %.2fx\n\n", ratio);
  std::printf("  %-14s %10s %12s %12s %12s\n", "received", "sent", "bare", "null_sink", "pipeline");
  for (const auto& t : kInputTopics) {
    const auto get = [&](const ProcessFigures& f) { return f.received.count(t) ? f.received.at(t) : 0; };
    std::printf("  %-14s %10llu %12llu %12llu %12llu\n", t.c_str(),
                static_cast<unsigned long long>(sent.count(t) ? sent.at(t) : 0),
                static_cast<unsigned long long>(get(bare)), static_cast<unsigned long long>(get(sink)),
                static_cast<unsigned long long>(get(pipe)));
  }
  std::printf("\n  latency, batch published -> output at an application (ms):\n");
  std::printf("    heading stage  p50 %6.2f  p99 %6.2f  (published by the stage, by its clock)\n",
              nearest_rank(b.produced_ms, 0.5), nearest_rank(b.produced_ms, 0.99));
  std::printf("    heading        p50 %6.2f  p99 %6.2f  (%zu batches)\n", nearest_rank(b.heading_ms, 0.5),
              nearest_rank(b.heading_ms, 0.99), b.heading_ms.size());
  std::printf("    heading/fused  p50 %6.2f  p99 %6.2f  (%zu batches)\n", nearest_rank(b.fused_ms, 0.5),
              nearest_rank(b.fused_ms, 0.99), b.fused_ms.size());
  std::printf("  pipeline host's loss: %s\n", b.host_loss.c_str());
  if (sec == nullptr) return;
  std::printf("\n  DDS Security (PKI-DH, access control, AES-GCM on discovery, metadata and payload), same run:\n");
  std::printf("  %-20s %13.1f%% %13.1f us %7.1f MB\n", "host + pipeline, sec", 100.0 * sec->cpu_s / secured->wall_s,
              per_msg_us(*sec), static_cast<double>(sec->peak_rss_kb) / 1024.0);
  std::printf("  security cost per input message: %+.1f us (secured / plain %.2fx); received %llu of %llu inputs\n",
              per_msg_us(*sec) - per_msg_us(pipe), per_msg_us(pipe) > 0 ? per_msg_us(*sec) / per_msg_us(pipe) : 0.0,
              static_cast<unsigned long long>(sec->total_received()), static_cast<unsigned long long>(inputs_sent));
  std::printf("    heading        p50 %6.2f  p99 %6.2f  secured\n", nearest_rank(secured->heading_ms, 0.5),
              nearest_rank(secured->heading_ms, 0.99));
  std::printf("    heading/fused  p50 %6.2f  p99 %6.2f  secured\n", nearest_rank(secured->fused_ms, 0.5),
              nearest_rank(secured->fused_ms, 0.99));
  std::printf("  secured pipeline host's loss: %s\n", secured->host_loss.c_str());
}

int Bench::run() {
  if (!sim::resolve_scenario(o_.scenario)) {
    std::cerr << "earmag bench gateway: unknown scenario preset '" << o_.scenario << "'\n";
    return kExitUsage;
  }
  const std::string scenario_file = write_scenario();
  auto sent = published_per_topic(scenario_file);
  if (!sent) {
    std::cerr << "earmag bench gateway: " << sent.error().message << "\n";
    return kExitUsage;
  }
  if (!o_.json_out) std::fprintf(stderr, "earmag bench gateway: plumbing (bare subscriber, null_sink host)...\n");
  auto a = plumbing(scenario_file);
  if (!a) {
    std::cerr << "earmag bench gateway: " << a.error().message << "\n";
    return poll_stop() != 0 ? kExitInterrupted : kExitFailure;
  }
  if (!o_.json_out) std::fprintf(stderr, "earmag bench gateway: pipeline...\n");
  auto b = pipeline(scenario_file);
  if (!b) {
    std::cerr << "earmag bench gateway: " << b.error().message << "\n";
    return poll_stop() != 0 ? kExitInterrupted : kExitFailure;
  }
  std::optional<PhaseResult> c;
  if (o_.secure) {
    if (!o_.json_out) std::fprintf(stderr, "earmag bench gateway: pipeline under DDS Security...\n");
    if (auto s = make_identities(); !s) {
      std::cerr << "earmag bench gateway: " << s.message() << "\n";
      return kExitFailure;
    }
    secured_ = true;
    auto r = pipeline(scenario_file);
    secured_ = false;
    if (!r) {
      std::cerr << "earmag bench gateway: secured: " << r.error().message << "\n";
      return poll_stop() != 0 ? kExitInterrupted : kExitFailure;
    }
    c = std::move(*r);
  }
  print(*sent, *a, *b, c ? &*c : nullptr);
  return kExitOk;
}

int bench_gateway(const GatewayOptions& o) {
  // The bench's own readers come and go around running hosts; Fast DDS's
  // warnings about that are noise here. Errors still print.
  eprosima::fastdds::dds::Log::SetVerbosity(eprosima::fastdds::dds::Log::Kind::Error);
  std::string tmpl = (fs::temp_directory_path() / "earmag-bench-XXXXXX").string();
  if (mkdtemp(tmpl.data()) == nullptr) {
    std::cerr << "earmag bench gateway: cannot make a scratch directory\n";
    return kExitFailure;
  }
  const int rc = Bench(o, tmpl).run();
  std::error_code ec;
  if (rc == kExitOk) fs::remove_all(tmpl, ec);
  else std::cerr << "earmag bench gateway: the processes' logs are in " << tmpl << "\n";
  return rc;
}

// ---- earmag bench report -------------------------------------------------------

struct ReportOptions {
  std::vector<std::string> inputs;  // `bench gateway --json` outputs
  std::string plot;                 // SVG: CPU and p99 latency against users
};

// A markdown table (stdout) and a figure of several `bench gateway --json` runs.
int bench_report(const ReportOptions& o) {
  std::vector<json> runs;
  for (const auto& path : o.inputs) {
    auto j = json::parse(slurp(path), nullptr, false);
    if (j.is_discarded() || !j.contains("users") || !j.contains("processes")) {
      std::cerr << "earmag bench report: " << path << " is not the output of `earmag bench gateway --json`\n";
      return kExitUsage;
    }
    runs.push_back(std::move(j));
  }
  std::sort(runs.begin(), runs.end(), [](const json& a, const json& b) { return a["users"] < b["users"]; });
  const auto proc = [](const json& r, const char* p, const char* k) { return r["processes"][p][k].get<double>(); };
  std::printf("| users | input msg/s | host CPU %% of a core | CPU/input msg: bare DDS | host + null_sink | "
              "ratio | host + pipeline | heading p50 / p99 ms | fused p50 / p99 ms | peak RSS MB | lost |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
  plot::Series cpu{"host + pipeline, CPU % of one core", "#1f77b4", {}, false};
  plot::Series p99{"sample published -> fused heading, p99 (ms)", "#d62728", {}, false};
  for (const json& r : runs) {
    const auto& lat = r["latency_ms"];
    uint64_t lost = 0;
    for (const auto& [t, n] : r["processes"]["pipeline"]["lost"].items()) lost += n.get<uint64_t>();
    const double users = r["users"].get<double>();
    std::printf("| %d | %.0f | %.0f | %.1f µs | %.1f µs | %.2f× | %.1f µs | %.1f / %.1f | %.1f / %.1f | %.1f | %s |\n",
                r["users"].get<int>(), r["input_messages_per_s"].get<double>(),
                proc(r, "pipeline", "cpu_percent_of_one_core"), proc(r, "bare", "cpu_us_per_input_message"),
                proc(r, "null_sink", "cpu_us_per_input_message"), r["null_sink_over_bare"].get<double>(),
                proc(r, "pipeline", "cpu_us_per_input_message"), lat["heading"]["p50"].get<double>(),
                lat["heading"]["p99"].get<double>(), lat["fused"]["p50"].get<double>(),
                lat["fused"]["p99"].get<double>(), proc(r, "pipeline", "peak_rss_mb"),
                lost == 0 ? "nothing in DDS" : (std::to_string(lost) + " in DDS").c_str());
    cpu.points.emplace_back(users, proc(r, "pipeline", "cpu_percent_of_one_core"));
    p99.points.emplace_back(users, lat["fused"]["p99"].get<double>());
  }
  if (!o.plot.empty()) {
    plot::Figure f;
    f.title = "earmag bench gateway: the pipeline host against simulated users";
    f.x_label = "users (two buds and a phone each)";
    f.panels.push_back({"CPU % of one core", 0, 0, {cpu}, {}, ""});
    f.panels.push_back({"p99 latency, ms", 0, 0, {p99}, {}, ""});
    if (Status s = plot::write_svg(f, o.plot); !s) {
      std::cerr << "earmag bench report: " << s.message() << "\n";
      return kExitFailure;
    }
  }
  return kExitOk;
}

}  // namespace

void add_bench_command(CLI::App& app, int* exit_code) {
  CLI::App* bench = app.add_subcommand("bench", "Measure what earmag costs (docs/performance.md)");
  bench->require_subcommand(1);

  auto g = std::make_shared<GatewayOptions>();
  CLI::App* gw = bench->add_subcommand(
      "gateway", "A host fed by simulated users over DDS: CPU, memory, delivery and latency, beside a bare Fast DDS subscriber");
  gw->add_option("--users", g->users, "simulated users (two buds and a phone each)")
      ->check(CLI::Range(1, 5000))->capture_default_str();
  gw->add_option("--rate", g->rate, "simulator pacing (1: real time; latency is only meaningful at 1)")
      ->check(CLI::Range(0.1, 100.0))->capture_default_str();
  gw->add_option("--duration", g->duration_s, "simulated seconds per phase")
      ->check(CLI::Range(2.0, 3600.0))->capture_default_str();
  gw->add_option("--scenario", g->scenario, "simulator preset")->capture_default_str();
  gw->add_option("--config", g->config, "the pipeline host's config (default: deploy/gateway.yaml)");
  gw->add_option("--profile", g->profile, "Fast DDS profile for every process (default: UDP loopback)")
      ->check(CLI::ExistingFile);
  gw->add_option("--domain", g->domain_id, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  gw->add_option("--seed", g->seed, "simulator seed")->capture_default_str();
  gw->add_flag("--json", g->json_out, "machine-readable output");
  gw->add_flag("--secure", g->secure,
               "also run the pipeline under DDS Security (a throwaway CA and identities): its cost per message");
  gw->callback([g, exit_code] { *exit_code = bench_gateway(*g); });

  auto s = std::make_shared<SubscriberOptions>();
  CLI::App* sub = bench->add_subcommand("subscriber", "A bare Fast DDS subscriber that counts (used by bench gateway)");
  sub->add_option("--topics", s->topics, "logical topics, comma-separated")->capture_default_str();
  add_dds_options(*sub, s->dds);
  sub->group("");  // internal: started by bench gateway
  sub->callback([s, exit_code] { *exit_code = bare_subscriber(*s); });

  auto r = std::make_shared<ReportOptions>();
  CLI::App* report = bench->add_subcommand("report", "A markdown table and a figure of `bench gateway --json` runs");
  report->add_option("inputs", r->inputs, "JSON files")->required()->check(CLI::ExistingFile);
  report->add_option("--plot", r->plot, "write an SVG of CPU and p99 latency against users");
  report->callback([r, exit_code] { *exit_code = bench_report(*r); });
}

}  // namespace earmag::cli

#include "cli/demo_pipeline.h"

#include "cli/demo_host.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "dds/typed_endpoints.h"
#include "eval/heading_errors.h"
#include "earmag/domain/heading_math.h"
#include "msgs/message_json.h"
#include "util/subprocess.h"

#include <Eigen/Geometry>

#include <chrono>
#include <cstdio>
#include <deque>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

namespace earmag::cli {
namespace {

struct Estimate {
  int64_t t_ns;
  double heading_deg;
  bool valid;
};

// One entity (a bud or a user's fused heading) against its truth series.
struct Track {
  eval::TruthSeries truth;
  eval::ErrorAccumulator calibrated;
  eval::ErrorAccumulator uncalibrated;
  std::deque<Estimate> pending, pending_raw;
  int64_t truth_until = INT64_MIN;
  double last_heading = NAN, last_truth = NAN;
  bool last_valid = false;

  // Estimates wait until truth brackets them (truth runs at 20 Hz).
  void settle() {
    for (auto* q : {&pending, &pending_raw}) {
      while (!q->empty() && q->front().t_ns <= truth_until) {
        const Estimate e = q->front();
        q->pop_front();
        auto t = truth.at(e.t_ns);
        if (!t) continue;
        const double err = domain::angle_diff_deg(e.heading_deg, *t);
        if (q == &pending) {
          calibrated.add(e.t_ns, err, e.valid);
          last_heading = e.heading_deg;
          last_truth = *t;
          last_valid = e.valid;
        } else {
          uncalibrated.add(e.t_ns, err, true);
        }
      }
    }
  }
};

struct Orientation {
  int64_t t_ns = 0;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
};

std::string user_of(const std::string& device) { return device.substr(0, device.find('/')); }

bool is_fused(const std::string& id) { return id.find("/fused") != std::string::npos; }

// What this process watches, fed by the DDS readers' threads (hence the mutex).
struct Watch {
  std::mutex m;
  std::map<std::string, Track> tracks;               // device or "<user>/fused"
  std::map<std::string, Orientation> orientation;    // device -> latest true orientation
  std::map<std::string, int64_t> first_commit;       // device -> sample time of its first commit
  std::map<std::string, std::string> last_cal_state;
  std::map<std::string, uint64_t> ref_outcomes;      // "accepted" or reject reason
  std::set<std::string> users;

  // A user's head truth scores the user's fused heading.
  void on_truth(const msg::GroundTruth& g) {
    std::lock_guard<std::mutex> lock(m);
    std::string id = g.entity_id().to_string();
    const bool head = id.size() > 5 && id.compare(id.size() - 5, 5, "/head") == 0;
    if (head) id = user_of(id) + "/fused";
    Track& tr = tracks[id];
    tr.truth.add(g.sample_time_ns(), g.heading_deg());
    tr.truth_until = std::max(tr.truth_until, g.sample_time_ns());
    if (!head) orientation[id] = Orientation{g.sample_time_ns(), Eigen::Quaterniond(g.qw(), g.qx(), g.qy(), g.qz()).normalized()};
    tr.settle();
  }

  void on_heading(const msg::Heading& h) {
    std::lock_guard<std::mutex> lock(m);
    Track& tr = tracks[h.device_id().to_string()];
    tr.pending.push_back({h.sample_time_ns(), h.heading_deg(), h.valid()});
    tr.settle();
  }

  void on_fused(const msg::FusedHeading& f) {
    std::lock_guard<std::mutex> lock(m);
    const std::string user = f.user_id().to_string();
    users.insert(user);
    Track& tr = tracks[user + "/fused"];
    tr.pending.push_back({f.sample_time_ns(), f.heading_deg(), f.valid()});
    tr.settle();
  }

  // Scoring starts at a bud's first commit (its user's fused heading at the first of its buds').
  void on_calibration(const msg::Calibration& c) {
    std::lock_guard<std::mutex> lock(m);
    const std::string dev = c.device_id().to_string();
    last_cal_state[dev] = msgs::name_of(c.state());
    if (c.state() != msg::CALIBRATION_COMMITTED || first_commit.count(dev)) return;
    first_commit[dev] = c.sample_time_ns();
    tracks[dev].calibrated.set_start(c.sample_time_ns());
    tracks[dev].uncalibrated.set_start(c.sample_time_ns());  // the same samples, no calibration
    Track& fused = tracks[user_of(dev) + "/fused"];
    if (!fused.calibrated.started()) fused.calibrated.set_start(c.sample_time_ns());
  }

  void on_reference(const msg::CalibrationReference& r) {
    std::lock_guard<std::mutex> lock(m);
    ++ref_outcomes[r.accepted() ? std::string("accepted") : std::string(msgs::name_of(r.reason()))];
  }

  // The uncalibrated baseline: the same tilt compensation with the true
  // tilt and no offsets; what a bud without earmag would report.
  void on_raw_mag(const msg::MagBatch& b) {
    std::lock_guard<std::mutex> lock(m);
    const std::string dev = b.device_id().to_string();
    auto it = orientation.find(dev);
    if (it == orientation.end()) return;
    const Eigen::Vector3d up = it->second.q.toRotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
    Track& tr = tracks[dev];
    for (const auto& s : b.samples()) {
      const auto hc = domain::tilt_compensated_heading({s.x_ut(), s.y_ut(), s.z_ut()}, up, 0.05);
      if (hc) tr.pending_raw.push_back({s.sample_time_ns(), hc->heading_deg, true});
    }
    tr.settle();
  }

  void print_live_line() {
    std::lock_guard<std::mutex> lock(m);
    std::string line;
    for (const auto& [id, tr] : tracks) {
      if (std::isnan(tr.last_heading)) continue;
      char buf[128];
      std::snprintf(buf, sizeof buf, "  %s %5.1f (truth %5.1f%s)", id.c_str(), tr.last_heading, tr.last_truth,
                    tr.last_valid ? "" : ", invalid");
      line += buf;
    }
    std::printf("%s\n", line.empty() ? "  (waiting for headings)" : line.c_str());
  }
};

using Readers = std::vector<std::unique_ptr<dds::DdsReader>>;

// Every topic the watch reads; false after saying why on stderr. The heading
// and fused heading readers are readers[1] and readers[2].
bool subscribe(dds::DdsContext& ctx, const dds::TopicNames& names, Watch& w, Readers& readers) {
  auto add = [&](auto reader) {
    if (!reader) {
      std::cerr << "earmag demo: " << reader.error().message << "\n";
      return false;
    }
    readers.push_back(std::move(*reader));
    return true;
  };
  bool ok = add(dds::make_typed_reader<msg::GroundTruth>(ctx, names.resolve("truth"),
                                                         [&w](const msg::GroundTruth& g, int64_t) { w.on_truth(g); }));
  ok = ok && add(dds::make_heading_reader(ctx, names.resolve("heading"),
                                                      [&w](const msg::Heading& h, int64_t) { w.on_heading(h); }));
  ok = ok && add(dds::make_fused_reader(
                 ctx, names.resolve("heading/fused"), [&w](const msg::FusedHeading& f, int64_t) { w.on_fused(f); }));
  ok = ok && add(dds::make_typed_reader<msg::Calibration>(
                 ctx, names.resolve("calibration"), [&w](const msg::Calibration& c, int64_t) { w.on_calibration(c); }));
  ok = ok && add(dds::make_typed_reader<msg::CalibrationReference>(
                 ctx, names.resolve("calibration/reference"),
                 [&w](const msg::CalibrationReference& r, int64_t) { w.on_reference(r); }));
  ok = ok && add(dds::make_typed_reader<msg::MagBatch>(ctx, names.resolve("raw/mag"),
                                                       [&w](const msg::MagBatch& b, int64_t) { w.on_raw_mag(b); }));
  return ok;
}

// `earmag sim --live` into the domain; --wait-for 2: our raw/mag reader plus
// at least one of the host's.
std::optional<Subprocess> start_sim(const PipelineDemoOptions& o, const std::string& domain) {
  auto sim = Subprocess::start({{self_executable(), "sim", "--live", "--scenario", o.scenario, "--seed",
                                 std::to_string(o.seed), "--duration", std::to_string(o.duration_s),
                                 "--rate", std::to_string(o.rate), "--wait-for", "2", "--domain", domain,
                                 "--namespace", o.dds.topic_namespace, "-q"},
                                "/dev/null", ""});
  if (!sim) {
    std::cerr << "earmag demo: " << sim.error().message << "\n";
    return std::nullopt;
  }
  return std::move(*sim);
}

// A live line a second until the simulator exits; false when a stop signal came first.
bool watch_while_running(const PipelineDemoOptions& o, Subprocess& sim, Watch& w) {
  while (sim.running()) {
    if (wait_for_stop(1.0) != 0) return false;
    if (!o.quiet) w.print_live_line();
  }
  return true;
}

bool fused_within_limits(const eval::ErrorSummary& c, const PipelineDemoOptions& o) {
  return c.valid > 0 && c.mean_abs_deg < o.max_mean_error_deg && c.p95_deg < o.max_p95_error_deg;
}

// One row per track; whether every fused track calibrated within the limits
// (and there was one).
bool print_tracks(const PipelineDemoOptions& o, const std::map<std::string, Track>& tracks) {
  std::printf("\nearmag demo: heading error vs ground truth after each bud's first committed calibration (degrees)\n");
  std::printf("  %-12s %8s %7s %8s %7s %7s %8s  %s\n", "", "samples", "valid", "mean|e|", "rmse", "p95",
              "silent", "uncalibrated mean|e| (p95)");
  bool pass = true;
  bool any_fused = false;
  for (const auto& [id, tr] : tracks) {
    const auto c = tr.calibrated.summary();
    const auto u = tr.uncalibrated.summary();
    if (!tr.calibrated.started()) {
      std::printf("  %-12s never calibrated\n", id.c_str());
      if (is_fused(id)) pass = false;
      continue;
    }
    std::printf("  %-12s %8llu %6.1f%% %8.2f %7.2f %7.2f %7.2f%%", id.c_str(),
                static_cast<unsigned long long>(c.samples),
                c.samples ? 100.0 * static_cast<double>(c.valid) / static_cast<double>(c.samples) : 0.0,
                c.mean_abs_deg, c.rmse_deg, c.p95_deg, 100.0 * c.silent_error_fraction);
    if (u.samples) std::printf("  %.1f (%.1f)", u.mean_abs_deg, u.p95_deg);
    std::printf("\n");
    if (is_fused(id)) {
      any_fused = true;
      if (!fused_within_limits(c, o)) pass = false;
    }
  }
  return pass && any_fused;
}

// The final report, once the readers are gone; the demo's exit code.
int report(const PipelineDemoOptions& o, Watch& w, bool interrupted, int sim_rc, int host_rc) {
  std::lock_guard<std::mutex> lock(w.m);
  for (auto& [id, tr] : w.tracks) {
    tr.truth_until = INT64_MAX;
    tr.settle();
  }
  const bool tracks_pass = print_tracks(o, w.tracks);
  const bool pass = !interrupted && sim_rc == 0 && host_rc == 0 && tracks_pass;
  std::printf("  references:");
  for (const auto& [k, n] : w.ref_outcomes) std::printf(" %s=%llu", k.c_str(), static_cast<unsigned long long>(n));
  std::printf("\n  sim exited %d, host exited %d\n", sim_rc, host_rc);
  if (!pass && !interrupted)
    std::printf("earmag demo: FAILED (wanted fused mean |error| < %.1f deg and p95 < %.1f deg)\n",
                o.max_mean_error_deg, o.max_p95_error_deg);
  return interrupted ? kExitInterrupted : (pass ? kExitOk : kExitFailure);
}

}  // namespace

int run_pipeline_demo(const PipelineDemoOptions& o) {
  const std::string domain = std::to_string(o.dds.domain_id);
  std::printf("earmag demo: host with %s, scenario %s (seed %llu, %.0f s at %.0fx) on domain %s\n",
              o.config.c_str(), o.scenario.c_str(), static_cast<unsigned long long>(o.seed), o.duration_s,
              o.rate, domain.c_str());
  auto host = start_demo_host(o.config, {"--domain", domain, "--host-id", "demo-gateway"});
  if (!host) return kExitFailure;
  auto ctx = open_dds(o.dds, "earmag demo");
  if (!ctx) return kExitDds;
  Watch watch;
  Readers readers;
  if (!subscribe(*ctx, o.dds.topics(), watch, readers)) return kExitDds;

  // The host is ready when its heading and fusion stages are matched.
  const auto stages_matched = [&] {
    return readers[1]->matched_writers() >= 1 && readers[2]->matched_writers() >= 1;
  };
  if (const int rc = wait_for_demo_host(*host, stages_matched, 30, "the host's stages"); rc != kExitOk) return rc;
  auto sim = start_sim(o, domain);
  if (!sim) return kExitFailure;
  const bool interrupted = !watch_while_running(o, *sim, watch);
  const int sim_rc = interrupted ? sim->terminate() : sim->wait(5);
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // the last outputs in flight
  readers.clear();
  const int host_rc = host->terminate(15);
  return report(o, watch, interrupted, sim_rc, host_rc);
}

}  // namespace earmag::cli

#include "sim/simulator.h"

#include "sim/message_streams.h"
#include "sim/user_world.h"
#include "wmm/wmm.h"

#include <cmath>
#include <cstdint>
#include <functional>
#include <queue>
#include <sstream>

namespace earmag::sim {
namespace {

Status check_options(const SimOptions& o) {
  std::ostringstream os;
  if (!(o.duration_s > 0.0 && o.duration_s <= 1e6))
    os << "duration " << o.duration_s << " s is out of range (0, 1000000]";
  else if (o.users < 1 || o.users > 10000)
    os << "users = " << o.users << " is out of range [1, 10000]";
  else if (o.start_time_ns < 0 || o.start_time_ns > INT64_MAX / 2)
    os << "start time " << o.start_time_ns << " ns is out of range";
  else
    return Status::Ok();
  return Error{"sim: " + os.str()};
}

}  // namespace

struct Simulator::Impl {
  Scenario scenario;
  SimOptions options;
  Eigen::Vector3d field_world_ut;
  double field_total_ut = 0.0;
  std::vector<std::unique_ptr<UserWorld>> users;
  std::vector<std::unique_ptr<Stream>> streams;
  // Min-heap of (publication time, stream index): ties go to the lower index.
  using Entry = std::pair<int64_t, size_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;

  void add(std::unique_ptr<Stream> s) {
    streams.push_back(std::move(s));
    if (streams.back()->advance()) heap.push({streams.back()->log_time_ns(), streams.size() - 1});
  }
};

Result<Simulator> Simulator::create(const Scenario& scenario, const SimOptions& options) {
  if (Status st = validate(scenario); !st) return st.error();
  if (Status st = check_options(options); !st) return st.error();
  auto field = wmm::Model::wmm2025().evaluate({options.latitude_deg, options.longitude_deg, options.altitude_km},
                                              options.decimal_year);
  if (!field) return Error{"sim: " + field.error().message};

  auto impl = std::make_unique<Impl>();
  impl->scenario = scenario;
  impl->options = options;
  // World x is magnetic north, so the field is (H, 0, -Z): WMM's horizontal
  // intensity along x and its downward component as negative up (nT -> uT).
  impl->field_world_ut = Eigen::Vector3d(field->horizontal_nt, 0.0, -field->down_nt) * 1e-3;
  impl->field_total_ut = field->total_nt * 1e-3;

  const Clock clock{options.start_time_ns, options.start_time_ns + std::llround(options.duration_s * 1e9)};
  for (int i = 0; i < options.users; ++i)
    impl->users.push_back(build_user(scenario, options.seed, i, options.duration_s, impl->field_world_ut));
  for (const auto& u : impl->users) {
    for (size_t b = 0; b < 2; ++b) impl->add(make_mag_stream(*u, b, scenario, clock, options.seed));
    for (size_t b = 0; b < 2; ++b) impl->add(make_imu_stream(*u, b, scenario, clock, options.seed));
    impl->add(make_phone_state_stream(*u, scenario, clock, options.seed));
    impl->add(make_phone_event_stream(*u, scenario, clock, options.seed));
    impl->add(make_truth_stream(*u, scenario, clock));
  }
  return Simulator(std::move(impl));
}

Simulator::Simulator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;
Simulator::~Simulator() = default;

bool Simulator::next(OutMessage* out) {
  if (impl_->heap.empty()) return false;
  const size_t i = impl_->heap.top().second;
  impl_->heap.pop();
  Stream& s = *impl_->streams[i];
  s.emit(out);
  if (s.advance()) impl_->heap.push({s.log_time_ns(), i});
  return true;
}

std::vector<UnlockTruth> Simulator::unlock_truth() const {
  std::vector<UnlockTruth> out;
  for (const auto& u : impl_->users) {
    const auto& plan = u->phone->plan();
    for (size_t i = 0; i < plan.size(); ++i)
      out.push_back(UnlockTruth{u->user_id, impl_->options.start_time_ns + std::llround(plan[i].time_s * 1e9),
                                plan[i].kind, u->phone->facing_heading_deg(i)});
  }
  return out;
}

const Eigen::Vector3d& Simulator::field_world_ut() const { return impl_->field_world_ut; }
double Simulator::field_total_ut() const { return impl_->field_total_ut; }

}  // namespace earmag::sim

#include "eval/recording_data.h"

#include "earmag/messages.hpp"

#include <algorithm>
#include <cmath>

namespace earmag::eval {
namespace {

enum class Topic { kTruth, kHeadingBatch, kHeading, kFusedBatch, kFused, kCalibration, kReference, kMag, kImu };

struct TopicSpec {
  const char* topic;
  const char* type_name;
  Topic kind;
};

// The topics eval reads, with the type each must carry (docs/topics.md); a
// topic listed twice takes either, the first being today's.
const TopicSpec kTopics[] = {
    {"truth", sdk::MsgTraits<msg::GroundTruth>::type_name, Topic::kTruth},
    {"heading", sdk::MsgTraits<msg::HeadingBatch>::type_name, Topic::kHeadingBatch},
    {"heading", sdk::MsgTraits<msg::Heading>::type_name, Topic::kHeading},  // recordings before IDL 4
    {"heading/fused", sdk::MsgTraits<msg::FusedHeadingBatch>::type_name, Topic::kFusedBatch},
    {"heading/fused", sdk::MsgTraits<msg::FusedHeading>::type_name, Topic::kFused},  // recordings before IDL 4
    {"calibration", sdk::MsgTraits<msg::Calibration>::type_name, Topic::kCalibration},
    {"calibration/reference", sdk::MsgTraits<msg::CalibrationReference>::type_name, Topic::kReference},
    {"raw/mag", sdk::MsgTraits<msg::MagBatch>::type_name, Topic::kMag},
    {"raw/imu", sdk::MsgTraits<msg::ImuBatch>::type_name, Topic::kImu},
};

template <typename T>
void sort_by_time(std::vector<T>& v) {
  std::stable_sort(v.begin(), v.end(), [](const T& a, const T& b) { return a.t_ns < b.t_ns; });
}

// Decodes one message into the data; false when it cannot be used.
class Decoder {
 public:
  explicit Decoder(RecordingData& d) : d_(d) {}

  bool decode(Topic kind, const uint8_t* data, size_t size) {
    switch (kind) {
      case Topic::kTruth: return truth(data, size);
      case Topic::kHeadingBatch: return batch(data, size, &hb_, &Decoder::heading);
      case Topic::kHeading: return sdk::cdr_decode(data, size, h_) && heading(h_);
      case Topic::kFusedBatch: return batch(data, size, &fb_, &Decoder::fused);
      case Topic::kFused: return sdk::cdr_decode(data, size, f_) && fused(f_);
      case Topic::kCalibration: return calibration(data, size);
      case Topic::kReference: return reference(data, size);
      case Topic::kMag: return mag(data, size);
      case Topic::kImu: return imu(data, size);
    }
    return false;
  }

 private:
  bool truth(const uint8_t* data, size_t size) {
    if (!sdk::cdr_decode(data, size, gt_) || gt_.entity_id().size() == 0) return false;
    if (!std::isfinite(gt_.heading_deg())) {
      ++d_.rejected_truth;
      return true;
    }
    TruthSample s;
    s.t_ns = gt_.sample_time_ns();
    s.heading_deg = gt_.heading_deg();
    s.scored = !gt_.unscored();
    s.has_calibration = gt_.has_calibration();
    s.offset_ut = {gt_.offset_x_ut(), gt_.offset_y_ut(), gt_.offset_z_ut()};
    s.scale = {gt_.scale_x(), gt_.scale_y(), gt_.scale_z()};
    d_.truth[gt_.entity_id().to_string()].push_back(s);
    if (!d_.first_truth_ns || s.t_ns < *d_.first_truth_ns) d_.first_truth_ns = s.t_ns;
    return true;
  }

  // The enum as it came, in 16 bits; a value no release defines (CDR carries 32) is -1, "UNKNOWN".
  static int16_t reason_of(msg::HeadingInvalidReason r) {
    const auto v = static_cast<int64_t>(r);
    return v >= 0 && v <= INT16_MAX ? static_cast<int16_t>(v) : int16_t{-1};
  }

  // A batch is used whole or not at all: one element without its entity id
  // makes it undecodable. Decoded into *into, reused across messages.
  template <typename Batch, typename Take>
  bool batch(const uint8_t* data, size_t size, Batch* into, Take take) {
    if (!sdk::cdr_decode(data, size, *into)) return false;
    for (const auto& e : into->headings())
      if (id_of(e).size() == 0) return false;
    for (const auto& e : into->headings()) (this->*take)(e);
    return true;
  }
  static const auto& id_of(const msg::Heading& h) { return h.device_id(); }
  static const auto& id_of(const msg::FusedHeading& f) { return f.user_id(); }

  bool heading(const msg::Heading& h) {
    if (h.device_id().size() == 0) return false;
    DeviceData& dev = d_.devices[h.device_id().to_string()];
    if (h.valid() && !std::isfinite(h.heading_deg())) {
      ++dev.rejected_headings;
      return true;
    }
    dev.headings.push_back(EstimateSample{h.sample_time_ns(), h.heading_deg(), h.valid(),
                                          reason_of(h.invalid_reason())});
    return true;
  }

  bool fused(const msg::FusedHeading& f) {
    if (f.user_id().size() == 0) return false;
    UserData& u = d_.users[f.user_id().to_string()];
    if (f.valid() && !std::isfinite(f.heading_deg())) {
      ++u.rejected_headings;
      return true;
    }
    u.fused.push_back(EstimateSample{f.sample_time_ns(), f.heading_deg(), f.valid(), 0});
    return true;
  }

  bool calibration(const uint8_t* data, size_t size) {
    if (!sdk::cdr_decode(data, size, c_) || c_.device_id().size() == 0) return false;
    d_.devices[c_.device_id().to_string()].calibrations.push_back(
        CalibrationEvent{c_.sample_time_ns(), static_cast<int>(c_.state()), c_.version()});
    return true;
  }

  bool reference(const uint8_t* data, size_t size) {
    if (!sdk::cdr_decode(data, size, r_) || r_.device_id().size() == 0) return false;
    d_.devices[r_.device_id().to_string()].references.push_back(
        ReferenceEvent{r_.sample_time_ns(), r_.candidate_id(), r_.accepted(), static_cast<int>(r_.reason())});
    return true;
  }

  bool mag(const uint8_t* data, size_t size) {
    if (!sdk::cdr_decode(data, size, mag_) || mag_.device_id().size() == 0) return false;
    auto& v = d_.devices[mag_.device_id().to_string()].mag;
    const bool streaming = mag_.radio_active() || mag_.audio_active();
    for (const auto& s : mag_.samples())
      v.push_back(MagSample{s.sample_time_ns(), {s.x_ut(), s.y_ut(), s.z_ut()}, streaming});
    return true;
  }

  bool imu(const uint8_t* data, size_t size) {
    if (!sdk::cdr_decode(data, size, imu_) || imu_.device_id().size() == 0) return false;
    auto& v = d_.devices[imu_.device_id().to_string()].imu;
    for (const auto& s : imu_.samples())
      v.push_back(ImuSample{s.sample_time_ns(),
                            {s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2()},
                            {s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps()}});
    return true;
  }

  RecordingData& d_;
  // Reused across messages: decoding into a fresh object per message would
  // allocate its sequences every time.
  msg::GroundTruth gt_;
  msg::HeadingBatch hb_;
  msg::Heading h_;
  msg::FusedHeadingBatch fb_;
  msg::FusedHeading f_;
  msg::Calibration c_;
  msg::CalibrationReference r_;
  msg::MagBatch mag_;
  msg::ImuBatch imu_;
};

}  // namespace

std::string user_of(const std::string& entity_id) { return entity_id.substr(0, entity_id.find('/')); }

Result<RecordingData> load_recording(const mcap::Reader& reader) {
  RecordingData d;
  d.name = reader.name();
  if (reader.damage()) d.damage = reader.damage()->message;

  // Channel id -> what it carries; channels eval does not use are absent.
  std::map<uint16_t, const TopicSpec*> used;
  std::map<uint16_t, std::string> wrong_type;  // known topic, unusable schema or encoding
  for (const auto& [id, ch] : reader.channels()) {
    const auto s = reader.schemas().find(ch.schema_id);
    const std::string schema = s == reader.schemas().end() ? std::string("(none)") : s->second.name;
    const TopicSpec* known = nullptr;  // the topic's first (today's) spec
    for (const TopicSpec& t : kTopics) {
      if (ch.topic != t.topic) continue;
      if (known == nullptr) known = &t;
      if (schema == t.type_name && ch.message_encoding == "cdr") {
        used[id] = &t;
        break;
      }
    }
    if (known != nullptr && used.count(id) == 0) {
      wrong_type[id] = known->topic;
      d.warnings.push_back("topic '" + ch.topic + "' carries " + schema + " (" + ch.message_encoding +
                           "), not " + known->type_name + " (cdr): its messages are not used");
    }
  }

  Decoder decoder(d);
  // Chunk by chunk: only the decoded fields are kept, never the recording.
  const Status read = reader.for_each(mcap::Reader::Order::kFile, [&](const mcap::MessageView& m) {
    ++d.messages;
    const auto it = used.find(m.channel_id);
    if (it == used.end()) {
      const auto w = wrong_type.find(m.channel_id);
      if (w != wrong_type.end()) ++d.undecodable[w->second];
      else ++d.ignored_messages;
      return true;
    }
    if (decoder.decode(it->second->kind, m.data, m.size)) ++d.decoded[it->second->topic];
    else ++d.undecodable[it->second->topic];
    return true;
  });
  if (!read) return read.error();

  for (auto& [id, v] : d.truth) sort_by_time(v);
  for (auto& [id, dev] : d.devices) {
    sort_by_time(dev.headings);
    sort_by_time(dev.mag);
    sort_by_time(dev.imu);
    sort_by_time(dev.calibrations);
    sort_by_time(dev.references);
  }
  for (auto& [id, u] : d.users) sort_by_time(u.fused);
  return d;
}

}  // namespace earmag::eval

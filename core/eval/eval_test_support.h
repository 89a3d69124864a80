// Synthetic recordings for the eval tests: every message written by hand with
// RecordingWriter, so the right metrics are known exactly.
//
//   SyntheticRecording r(temp_path("x.mcap"));
//   r.truth("u0/left", at(0.0), 30.0);
//   r.heading("u0/left", at(0.0), 32.0, true);
//   r.calibration("u0/left", at(0.0), msg::CALIBRATION_COMMITTED, 1);
//   ASSERT_TRUE(r.close());
//
// Times are seconds from kBase (a realistic UNIX time); log times equal sample
// times unless log_time is set (to test that eval orders by sample time).
#pragma once

#include "earmag/messages.hpp"
#include "recording/recording_writer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

namespace earmag::eval::testing {

constexpr int64_t kBase = 1'700'000'000'000'000'000;
inline int64_t at(double s) { return kBase + std::llround(s * 1e9); }

// A fresh path under /tmp, removed (with its .part) when the test program exits.
inline std::string temp_path(const std::string& name) {
  struct Cleanup {
    std::vector<std::string> paths;
    ~Cleanup() {
      for (const auto& p : paths) {
        std::remove(p.c_str());
        std::remove((p + ".part").c_str());
      }
    }
  };
  static Cleanup cleanup;
  const std::string p = "/tmp/earmag_eval_test_" + std::to_string(getpid()) + "_" + name;
  std::remove(p.c_str());
  std::remove((p + ".part").c_str());
  cleanup.paths.push_back(p);
  return p;
}

inline double wrap360(double d) {
  d = std::fmod(d, 360.0);
  return d < 0 ? d + 360.0 : d;
}

class SyntheticRecording {
 public:
  explicit SyntheticRecording(std::string path) : path_(std::move(path)) {
    auto w = recording::RecordingWriter::open(path_, "eval test");
    if (!w) ADD_FAILURE() << w.error().message;
    else writer_ = std::make_unique<recording::RecordingWriter>(std::move(*w));
  }

  // Maps a sample time to the log time written (default: the same).
  std::function<int64_t(int64_t)> log_time = [](int64_t t) { return t; };
  // heading() and fused() write single Headings and FusedHeadings, as
  // recordings before IDL 4 carry them.
  bool legacy_headings = false;

  void truth(const std::string& entity, int64_t t, double heading_deg, bool unscored = false) {
    msg::GroundTruth g;
    g.entity_id(entity);
    g.sample_time_ns(t);
    g.heading_deg(static_cast<float>(heading_deg));
    g.qw(1.0f);
    g.unscored(unscored);
    write("truth", g, t);
  }
  void truth_model(const std::string& entity, int64_t t, double heading_deg, const std::array<double, 3>& offset,
                   const std::array<double, 3>& scale) {
    msg::GroundTruth g;
    g.entity_id(entity);
    g.sample_time_ns(t);
    g.heading_deg(static_cast<float>(heading_deg));
    g.qw(1.0f);
    g.has_calibration(true);
    g.offset_x_ut(static_cast<float>(offset[0]));
    g.offset_y_ut(static_cast<float>(offset[1]));
    g.offset_z_ut(static_cast<float>(offset[2]));
    g.scale_x(static_cast<float>(scale[0]));
    g.scale_y(static_cast<float>(scale[1]));
    g.scale_z(static_cast<float>(scale[2]));
    write("truth", g, t);
  }
  void heading(const std::string& device, int64_t t, double deg, bool valid,
               msg::HeadingInvalidReason reason = msg::HEADING_OK) {
    msg::Heading h;
    h.device_id(device);
    h.user_id(device.substr(0, device.find('/')));
    h.sample_time_ns(t);
    h.receive_time_ns(t);
    h.heading_deg(static_cast<float>(std::isfinite(deg) ? wrap360(deg) : deg));
    h.valid(valid);
    h.invalid_reason(valid ? msg::HEADING_OK : reason);
    if (legacy_headings) {
      write("heading", h, t);  // one Heading per message, as recordings before IDL 4
      return;
    }
    msg::HeadingBatch b;
    b.device_id(h.device_id());
    b.user_id(h.user_id());
    b.receive_time_ns(t);
    b.headings().push_back(h);
    write("heading", b, t);
  }
  void fused(const std::string& user, int64_t t, double deg, bool valid) {
    msg::FusedHeading f;
    f.user_id(user);
    f.sample_time_ns(t);
    f.receive_time_ns(t);
    f.heading_deg(static_cast<float>(wrap360(deg)));
    f.valid(valid);
    if (legacy_headings) {
      write("heading/fused", f, t);
      return;
    }
    msg::FusedHeadingBatch b;
    b.user_id(user);
    b.receive_time_ns(t);
    b.headings().push_back(f);
    write("heading/fused", b, t);
  }
  void calibration(const std::string& device, int64_t t, msg::CalibrationState state, uint32_t version,
                   int64_t published = 0) {
    msg::Calibration c;
    c.device_id(device);
    c.sample_time_ns(t);
    c.receive_time_ns(published ? published : t);
    c.version(version);
    c.state(state);
    c.scale_ratio(1.0f);
    write("calibration", c, published ? published : t);
  }
  void reference(const std::string& device, int64_t t, uint64_t candidate, bool accepted,
                 msg::RejectReason reason = msg::REJECT_NONE) {
    msg::CalibrationReference r;
    r.device_id(device);
    r.user_id(device.substr(0, device.find('/')));
    r.candidate_id(candidate);
    r.sample_time_ns(t);
    r.receive_time_ns(t);
    r.accepted(accepted);
    r.reason(accepted ? msg::REJECT_NONE : reason);
    write("calibration/reference", r, t);
  }
  void mag(const std::string& device, int64_t t, const std::array<double, 3>& raw_ut) {
    msg::MagBatch b;
    b.device_id(device);
    b.user_id(device.substr(0, device.find('/')));
    b.receive_time_ns(t);
    msg::MagSample s;
    s.sample_time_ns(t);
    s.x_ut(static_cast<float>(raw_ut[0]));
    s.y_ut(static_cast<float>(raw_ut[1]));
    s.z_ut(static_cast<float>(raw_ut[2]));
    b.samples().push_back(s);
    write("raw/mag", b, t);
  }
  void imu(const std::string& device, int64_t t, const std::array<double, 3>& accel,
           const std::array<double, 3>& gyro) {
    msg::ImuBatch b;
    b.device_id(device);
    b.user_id(device.substr(0, device.find('/')));
    b.receive_time_ns(t);
    msg::ImuSample s;
    s.sample_time_ns(t);
    s.accel_x_mps2(static_cast<float>(accel[0]));
    s.accel_y_mps2(static_cast<float>(accel[1]));
    s.accel_z_mps2(static_cast<float>(accel[2]));
    s.gyro_x_radps(static_cast<float>(gyro[0]));
    s.gyro_y_radps(static_cast<float>(gyro[1]));
    s.gyro_z_radps(static_cast<float>(gyro[2]));
    b.samples().push_back(s);
    write("raw/imu", b, t);
  }
  // When set, messages are written at close() in a shuffled file order (a
  // recorder's queue does not keep sample order across topics).
  bool scramble = false;

  // Arbitrary bytes on a topic of a given type (undecodable messages).
  void bytes(const std::string& topic, const std::string& type, int64_t t, const std::vector<uint8_t>& data) {
    if (scramble) pending_.push_back({topic, type, log_time(t), data});
    else if (writer_) expect_ok(writer_->write(topic, type, static_cast<uint64_t>(log_time(t)), 0, data));
  }
  template <typename T>
  void write(const std::string& topic, const T& m, int64_t t) {
    bytes(topic, sdk::MsgTraits<T>::type_name, t, sdk::cdr_encode(m));
  }

  bool close() {
    if (!writer_) return false;
    std::mt19937 rng(7);
    std::shuffle(pending_.begin(), pending_.end(), rng);
    for (const Pending& p : pending_)
      expect_ok(writer_->write(p.topic, p.type, static_cast<uint64_t>(p.log_time), 0, p.data));
    pending_.clear();
    Status s = writer_->close();
    if (!s) ADD_FAILURE() << s.message();
    writer_.reset();
    return s.ok();
  }
  const std::string& path() const { return path_; }

 private:
  static void expect_ok(const Status& s) {
    if (!s) ADD_FAILURE() << s.message();
  }
  struct Pending {
    std::string topic, type;
    int64_t log_time;
    std::vector<uint8_t> data;
  };
  std::string path_;
  std::unique_ptr<recording::RecordingWriter> writer_;
  std::vector<Pending> pending_;
};

// Truth at 20 Hz over [t0, t1] for an entity whose heading is f(t seconds).
inline void truth_track(SyntheticRecording& r, const std::string& entity, double t0, double t1,
                        const std::function<double(double)>& heading,
                        const std::function<bool(double)>& unscored = [](double) { return false; }) {
  for (int i = 0;; ++i) {
    const double t = t0 + 0.05 * i;
    if (t > t1 + 1e-9) break;
    r.truth(entity, at(t), wrap360(heading(t)), unscored(t));
  }
}

// Times of 80 Hz samples over [t0, t1).
inline std::vector<double> times_80hz(double t0, double t1) {
  std::vector<double> v;
  for (int i = 0;; ++i) {
    const double t = t0 + 0.0125 * i;
    if (t >= t1 - 1e-9) break;
    v.push_back(t);
  }
  return v;
}

}  // namespace earmag::eval::testing

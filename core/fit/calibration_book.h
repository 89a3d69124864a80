// Per-device publication bookkeeping of a fitter: versions, the calibration in
// force, drift-monitor verdicts, and persistence across restarts.
//
// Why one class for all fitters: every fitter publishes on the same topic
// (calibration, keep-last-1, transient-local) and the heading stage trusts
// three rules about it — versions only grow per device (an older version is a
// late duplicate and is ignored), a DROPPED calibration stays dropped, and a
// COMMITTED one survives a gateway restart (architecture: "the fitter persists
// each device's committed calibration and republishes it on start"). Getting
// any of these wrong in one fitter would make headings silently wrong, so they
// are implemented once.
//
// How persistence works: the device's state is written on every publication,
// not only on commits, because a restart must neither resurrect a calibration
// that was dropped nor reuse version numbers the heading stage has already
// seen. Each device has one JSON file <state_dir>/<escaped device id>.json
// holding the last published calibration and whatever the fitter adds
// ("extra": offset_fit keeps its references there, so fitting resumes where it
// stopped). A fitter whose state changes without a publication (a reference
// accepted that moves nothing) writes it with persist_state(): a crash must
// not lose an accepted reference, even one taken before the device's first
// calibration (then the file holds the device id and the extra alone). Writes are atomic: a temporary file in the same directory, fsync,
// rename over the old file, fsync of the directory — a crash leaves the old
// file or the new one, never a torn one. Reading never throws and never
// aborts: a file that does not parse, has the wrong format, another fitter's
// name, a device id that does not match its name or an implausible value is
// skipped, logged and counted ("state_file_corrupt"), and the others load.
// An empty state_dir disables persistence.
//
// On restart the stored versions continue; a stored COMMITTED calibration is
// republished unchanged (same version: it is the same sample, re-offered the
// way transient-local durability would have).
#pragma once

#include "util/state_files.h"

#include "earmag/messages.hpp"
#include "fit_reference.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::fit {

using RejectFn = std::function<void(const char* reason)>;
using LogFn = std::function<void(const std::string& message)>;

// JSON form of a calibration (every field, state by name) and back. from_json
// returns nullopt with *error set for a missing or implausible field.
nlohmann::json calibration_to_json(const msg::Calibration& c);
std::optional<msg::Calibration> calibration_from_json(const nlohmann::json& j, std::string* error);

// JSON form of a reference (the raw numbers a fit needs).
nlohmann::json reference_to_json(const Reference& r);
std::optional<Reference> reference_from_json(const nlohmann::json& j, std::string* error);

// File names and atomic writes: util/state_files.h (shared with every stage that keeps state).
using util::atomic_write_file;
using util::state_file_name;

class CalibrationBook {
 public:
  struct Options {
    std::string fitter;     // "offset_fit", ...: written into every calibration and state file
    std::string state_dir;  // empty: no persistence
  };

  struct Loaded {
    std::optional<msg::Calibration> calibration;  // none: state written before the first publication
    nlohmann::json extra;                         // null when the file had none
  };

  CalibrationBook(Options options, RejectFn reject, LogFn warn);

  // Reads every state file of this fitter. Returns what was restored, by
  // device; the book itself now knows each device's calibration and version.
  std::map<std::string, Loaded> load();
  // load(), for a fitter that keeps nothing of its own across a restart: a
  // (default) slot in devices for every stored device; how many.
  template <typename Devices>
  size_t load_into(Devices& devices) {
    const auto loaded = load();
    for (const auto& entry : loaded) devices[entry.first];
    return loaded.size();
  }

  // Publishes c for its device: sets version (the device's next), fitter and
  // receive time, makes it the device's calibration in force and persists it
  // with extra. Returns the message to write.
  msg::Calibration publish(msg::Calibration c, int64_t now_ns, const nlohmann::json& extra = nullptr);
  // The same without writing the state file: what is on disk stays the
  // fitted calibration (offset_fit's prior at start is derived from it, and a
  // start must not cost one fsync'd write per device).
  msg::Calibration publish_unpersisted(msg::Calibration c, int64_t now_ns);

  // Persists the fitter's own state with the device's calibration in force
  // (or with none yet), for a change that publishes nothing.
  void persist_state(const std::string& device_id, const nlohmann::json& extra);

  const msg::Calibration* current(const std::string& device_id) const;
  bool committed(const std::string& device_id) const;
  // Every device's calibration in force that headings may use (COMMITTED, or
  // PROVISIONAL with usable set): what on_activate republishes.
  std::vector<msg::Calibration> usable_calibrations() const;

  // Whether a health verdict makes the device's calibration in force invalid:
  // INVALID, for a calibration that is not already dropped, judging this
  // version or a newer one. Counts the verdicts it cannot use.
  bool invalidates(const msg::CalibrationHealth& h) const;

  // Forgets a device entirely (its file stays until the next publication).
  void erase(const std::string& device_id) { devices_.erase(device_id); }

  uint64_t write_failures() const { return write_failures_; }

 private:
  struct Device {
    uint32_t version = 0;
    std::optional<msg::Calibration> current;
  };
  void persist(const std::string& device_id, const msg::Calibration* c, const nlohmann::json& extra);

  Options options_;
  RejectFn reject_;
  LogFn warn_;
  std::map<std::string, Device> devices_;
  uint64_t write_failures_ = 0;
};

// The DROPPED form of a calibration: same numbers (so an operator sees what
// was withdrawn), state DROPPED, the given reason and time.
msg::Calibration dropped_from(const msg::Calibration& in_force, int64_t sample_time_ns,
                              const std::string& reason);

}  // namespace earmag::fit

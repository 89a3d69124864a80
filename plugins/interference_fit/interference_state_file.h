// The interference models across restarts: one JSON file per device in
// state_dir (util/state_files.h), written at every publication, read at start
// so a restarted gateway compensates at once. A file that is not a model
// (corrupt, another format, a device id that does not match its name, an
// implausible number) is skipped, logged and counted (state_file_corrupt).
#pragma once

#include "earmag/messages.hpp"

#include <functional>
#include <string>
#include <vector>

namespace earmag::interference {

class StateFiles {
 public:
  using Reject = std::function<void(const char*)>;
  using Warn = std::function<void(const std::string&)>;
  // An empty dir keeps nothing.
  StateFiles(std::string dir, Reject reject, Warn warn)
      : dir_(std::move(dir)), reject_(std::move(reject)), warn_(std::move(warn)) {}

  std::vector<msg::InterferenceModel> load_all();
  void save(const msg::InterferenceModel& m);

 private:
  std::string dir_;
  Reject reject_;
  Warn warn_;
};

}  // namespace earmag::interference

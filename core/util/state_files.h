// Files a stage keeps its state in across restarts: one JSON file per device
// in a state directory, written atomically, read with bounds.
//
// Why one place: every stage that persists (the fitters' calibrations, the
// interference models) needs the same three things done right: a file name
// no device id can turn into another path, a write a power cut cannot leave
// half done, and a read that a FIFO, a device node or a huge file cannot
// block or exhaust.
#pragma once

#include "util/regular_file.h"

#include <cstddef>
#include <string>
#include <vector>

namespace earmag::util {

// File name of a device's state: characters outside [A-Za-z0-9._-] become
// %XX, so "u0/left" is "u0%2Fleft.json" and no id can name another path.
std::string state_file_name(const std::string& device_id);

// Writes text to dir/file_name atomically (temp + fsync + rename + directory
// fsync), creating the directory if needed; mode: the file's (0600 for a private key).
// Returns an error message, empty on success.
std::string atomic_write_file(const std::string& dir, const std::string& file_name, const std::string& text,
                              unsigned mode = 0644);

// Reading one: util::read_regular_file (util/regular_file.h), bounded, never blocking on a FIFO.

// The names of dir's *.json files, sorted. A missing directory is empty and
// no error; anything else unreadable returns the error in *error.
std::vector<std::string> list_json_files(const std::string& dir, std::string* error);

}  // namespace earmag::util

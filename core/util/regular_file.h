// Input files opened the way a long-running service must: only a regular file
// (a FIFO would block the open or the read forever, a device such as
// /dev/zero would never end), opened without waiting for a writer, and, where
// the caller says, read no further than a bound.
//
// Used for every file a command is given to read: host configs, scenario
// files, recordings, and the stages' state files (util/state_files.h).
#pragma once

#include <cstddef>
#include <string>

namespace earmag::util {

// Opens path for reading if it is a regular file: the descriptor in *fd (the
// caller closes it), or the reason it cannot ("not a regular file (a FIFO)",
// "cannot open: No such file or directory") with *fd = -1.
std::string open_regular_file(const std::string& path, int* fd);

// Reads a regular file of at most max_bytes into *text. Returns an error
// message, empty on success.
std::string read_regular_file(const std::string& path, size_t max_bytes, std::string* text);

}  // namespace earmag::util

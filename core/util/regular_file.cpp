#include "util/regular_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace earmag::util {
namespace {

const char* kind_of(mode_t m) {
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m) || S_ISBLK(m)) return "a device";
  if (S_ISDIR(m)) return "a directory";
  if (S_ISSOCK(m)) return "a socket";
  return "not a plain file";
}

}  // namespace

std::string open_regular_file(const std::string& path, int* fd) {
  // O_NONBLOCK: opening a FIFO returns at once instead of waiting for a
  // writer; on a regular file it changes nothing.
  *fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (*fd < 0) return std::string("cannot open: ") + std::strerror(errno);
  struct stat st {};
  if (::fstat(*fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const std::string why = std::string("not a regular file (") + kind_of(st.st_mode) + ")";
    ::close(*fd);
    *fd = -1;
    return why;
  }
  return std::string();
}

std::string read_regular_file(const std::string& path, size_t max_bytes, std::string* text) {
  int fd = -1;
  if (std::string why = open_regular_file(path, &fd); !why.empty()) return why;
  struct stat st {};
  if (::fstat(fd, &st) == 0 && static_cast<size_t>(st.st_size) > max_bytes) {
    ::close(fd);
    return "larger than " + std::to_string(max_bytes) + " bytes";
  }
  text->clear();
  char buf[8192];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string e = std::string("cannot read: ") + std::strerror(errno);
      ::close(fd);
      return e;
    }
    if (n == 0) break;
    text->append(buf, static_cast<size_t>(n));
    if (text->size() > max_bytes) {  // it grew while being read
      ::close(fd);
      return "larger than " + std::to_string(max_bytes) + " bytes";
    }
  }
  ::close(fd);
  return std::string();
}

}  // namespace earmag::util

#include "util/state_files.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace earmag::util {

std::string state_file_name(const std::string& id) {
  static const char* hex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char ch : id) {
    const bool plain = (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
                       ch == '_' || ch == '-' || (ch == '.' && !out.empty());
    if (plain) {
      out += static_cast<char>(ch);
    } else {
      out += '%';
      out += hex[ch >> 4];
      out += hex[ch & 15];
    }
  }
  return out + ".json";
}

std::string atomic_write_file(const std::string& dir, const std::string& file_name, const std::string& text,
                              unsigned mode) {
  // mkdir -p, one level at a time; EEXIST is fine.
  for (size_t pos = 1; pos <= dir.size(); ++pos) {
    if (pos == dir.size() || dir[pos] == '/') {
      const std::string part = dir.substr(0, pos);
      if (::mkdir(part.c_str(), 0755) != 0 && errno != EEXIST)
        return "cannot create " + part + ": " + std::strerror(errno);
    }
  }
  const std::string path = dir + "/" + file_name;
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
  // A stale temp file keeps its old mode through O_CREAT: set it.
  if (fd >= 0) (void)::fchmod(fd, mode);
  if (fd < 0) return "cannot open " + tmp + ": " + std::strerror(errno);
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string e = "cannot write " + tmp + ": " + std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      return e;
    }
    done += static_cast<size_t>(n);
  }
  // Data on disk before the rename makes it visible: otherwise a power cut
  // can leave the new name pointing at an empty file.
  if (::fsync(fd) != 0) {
    const std::string e = "cannot fsync " + tmp + ": " + std::strerror(errno);
    ::close(fd);
    ::unlink(tmp.c_str());
    return e;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string e = "cannot rename " + tmp + ": " + std::strerror(errno);
    ::unlink(tmp.c_str());
    return e;
  }
  // The rename itself lives in the directory; sync it too.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return std::string();
}

std::vector<std::string> list_json_files(const std::string& dir, std::string* error) {
  std::vector<std::string> names;
  error->clear();
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    // No directory yet is the normal first start.
    if (errno != ENOENT) *error = "cannot read state directory " + dir + ": " + std::strerror(errno);
    return names;
  }
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0) names.push_back(name);
  }
  ::closedir(d);
  std::sort(names.begin(), names.end());  // deterministic order of logs and republication
  return names;
}

}  // namespace earmag::util

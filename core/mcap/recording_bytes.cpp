#include "mcap/recording_bytes.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "mcap/crc32.h"
#include "util/regular_file.h"

namespace earmag::mcap {

Result<RecordingBytes> RecordingBytes::open_file(const std::string& path) {
  RecordingBytes b;
  b.name_ = path;
  if (const std::string why = util::open_regular_file(path, &b.fd_); !why.empty()) {
    std::string msg = path + ": " + (why.rfind("cannot open", 0) == 0 ? why : why + ": a recording is an MCAP file");
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0 && errno == ENOENT && ::stat((path + ".part").c_str(), &st) == 0)
      msg += " (but " + path +
             ".part exists: an interrupted recording; read it with "
             "ReadOptions::recovering())";
    return make_error(msg);
  }
  struct stat st {};
  if (::fstat(b.fd_, &st) != 0) return make_error(path + ": cannot stat: " + std::strerror(errno));
  b.size_ = static_cast<std::uint64_t>(st.st_size);
  return b;
}

RecordingBytes RecordingBytes::from_memory(std::vector<std::uint8_t> image, std::string name) {
  RecordingBytes b;
  b.name_ = std::move(name);
  b.image_ = std::move(image);
  b.size_ = b.image_.size();
  return b;
}

RecordingBytes::RecordingBytes(RecordingBytes&& o) noexcept
    : name_(std::move(o.name_)), fd_(o.fd_), image_(std::move(o.image_)), size_(o.size_) {
  o.fd_ = -1;
}

RecordingBytes& RecordingBytes::operator=(RecordingBytes&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    name_ = std::move(o.name_);
    fd_ = o.fd_;
    image_ = std::move(o.image_);
    size_ = o.size_;
    o.fd_ = -1;
  }
  return *this;
}

RecordingBytes::~RecordingBytes() {
  if (fd_ >= 0) ::close(fd_);
}

Status RecordingBytes::read_into(std::uint64_t pos, std::uint64_t len, std::uint8_t* out) const {
  if (pos > size_ || len > size_ - pos) std::abort();  // callers check ranges against size()
  if (fd_ < 0) {
    std::memcpy(out, image_.data() + pos, static_cast<std::size_t>(len));
    return Status::Ok();
  }
  for (std::uint64_t done = 0; done < len;) {
    const ssize_t n = ::pread(fd_, out + done, static_cast<std::size_t>(len - done),
                              static_cast<off_t>(pos + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      return make_error(name_ + ": read failed at byte " + std::to_string(pos + done) + ": " +
                        std::strerror(errno));
    if (n == 0)
      return make_error(name_ + ": the file ends at byte " + std::to_string(pos + done) +
                        ", but it had " + std::to_string(size_) +
                        " bytes when opened (it was truncated while being read)");
    done += static_cast<std::uint64_t>(n);
  }
  return Status::Ok();
}

Status RecordingBytes::read(std::uint64_t pos, std::uint64_t len, std::vector<std::uint8_t>* out) const {
  out->resize(static_cast<std::size_t>(len));
  return read_into(pos, len, out->data());
}

Status RecordingBytes::update_crc(Crc32* crc, std::uint64_t begin, std::uint64_t end) const {
  if (fd_ < 0) {
    crc->update(image_.data() + begin, static_cast<std::size_t>(end - begin));
    return Status::Ok();
  }
  std::vector<std::uint8_t> block(static_cast<std::size_t>(std::min<std::uint64_t>(end - begin, std::uint64_t{1} << 20)));
  for (std::uint64_t p = begin; p < end;) {
    const std::uint64_t n = std::min<std::uint64_t>(end - p, block.size());
    if (Status s = read_into(p, n, block.data()); !s) return s;
    crc->update(block.data(), static_cast<std::size_t>(n));
    p += n;
  }
  return Status::Ok();
}

Result<std::uint32_t> RecordingBytes::crc(std::uint64_t begin, std::uint64_t end) const {
  Crc32 c;
  if (Status s = update_crc(&c, begin, end); !s) return s.error();
  return c.value();
}

Result<const std::uint8_t*> Window::view(std::uint64_t pos, std::uint64_t len) {
  if (const std::uint8_t* m = bytes_.memory(); m != nullptr) return m + pos;
  if (pos >= buffer_pos_ && pos - buffer_pos_ <= buffer_.size() && len <= buffer_.size() - (pos - buffer_pos_))
    return buffer_.data() + (pos - buffer_pos_);
  const std::uint64_t want = std::min(bytes_.size() - pos, std::max(len, read_ahead_));
  if (Status s = bytes_.read(pos, want, &buffer_); !s) {
    buffer_.clear();
    return s.error();
  }
  buffer_pos_ = pos;
  return buffer_.data() + 0;
}

}  // namespace earmag::mcap

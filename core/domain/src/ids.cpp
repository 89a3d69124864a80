#include "earmag/domain/ids.h"

namespace earmag::domain {
namespace {

constexpr size_t kMaxIdLength = 64;  // idl/common.idl: typedef string<64> Id

std::optional<size_t> side_slash(const std::string& id) {
  const auto slash = id.find('/');
  if (slash == std::string::npos || id.size() > kMaxIdLength) return std::nullopt;
  const std::string side = id.substr(slash + 1);
  if (side != "left" && side != "right") return std::nullopt;
  if (!is_valid_user_id(id.substr(0, slash))) return std::nullopt;
  return slash;
}

}  // namespace

bool is_valid_user_id(const std::string& id) {
  if (id.empty() || id.size() > kMaxIdLength) return false;
  for (const char ch : id) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '/' || c < 0x21 || c == 0x7f) return false;  // UTF-8 beyond ASCII is allowed
  }
  return true;
}

bool is_valid_device_id(const std::string& id) { return side_slash(id).has_value(); }

std::optional<std::string> user_of_device(const std::string& device_id) {
  const auto slash = side_slash(device_id);
  if (!slash) return std::nullopt;
  return device_id.substr(0, *slash);
}

std::optional<Side> side_of_device(const std::string& device_id) {
  const auto slash = side_slash(device_id);
  if (!slash) return std::nullopt;
  return device_id.compare(*slash + 1, std::string::npos, "left") == 0 ? Side::kLeft : Side::kRight;
}

bool user_matches_device(const std::string& device_id, const std::string& user_id) {
  return user_id.empty() || device_id.compare(0, user_id.size() + 1, user_id + "/") == 0;
}

}  // namespace earmag::domain

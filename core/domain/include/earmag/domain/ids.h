// Users and devices: the one definition of a well-formed id, for every stage,
// the CLI and partners' plugins.
//
// A user id is 1..64 bytes without space, control characters or '/' (the
// IDL's Id bound is 64: idl/common.idl). A device id is "<user id>/<side>",
// side "left" or "right": the earbuds. Other entities of the same user
// ("<user>/head" in ground truth, "<user>/phone") are not devices.
#pragma once

#include <optional>
#include <string>

namespace earmag::domain {

enum class Side { kLeft, kRight };

bool is_valid_user_id(const std::string& id);
bool is_valid_device_id(const std::string& id);

// The user part of a well-formed device id; nullopt when it is not one.
std::optional<std::string> user_of_device(const std::string& device_id);
// The side of a well-formed device id; nullopt when it is not one.
std::optional<Side> side_of_device(const std::string& device_id);

// Whether a message's user_id field agrees with its device id: an empty
// user_id (not filled in by the bridge) agrees with every device.
bool user_matches_device(const std::string& device_id, const std::string& user_id);

}  // namespace earmag::domain

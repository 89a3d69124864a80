// The IDL source of earmag's message types, compiled into the binary.
//
// Recordings (MCAP) store each type's schema as IDL text with the "omgidl"
// encoding, so a reader such as Foxglove can decode messages without earmag.
#pragma once

#include <string>

namespace earmag::idl {

// Text of one IDL file by its base name ("sensors", "calibration", ...), or
// nullptr if there is no such file. The returned text is static.
const char* file_text(const std::string& base_name);

// The IDL files in dependency order (common first), as base names.
const char* const* file_names(int* count);

}  // namespace earmag::idl

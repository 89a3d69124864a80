// Text for XML and SVG documents: &, <, >, " and ' as entities, so any text
// (a label, a certificate subject) can go into an element or an attribute.
#pragma once

#include <string>

namespace earmag::util {

inline std::string xml_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace earmag::util

#include "config/yaml_check.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

namespace earmag::config {

std::string YamlChecker::where(const YAML::Node& node) const {
  const YAML::Mark m = node.Mark();
  // yaml-cpp marks are 0-based; a node built in code has line -1.
  return file_ + ":" + std::to_string(m.line >= 0 ? m.line + 1 : 1);
}

Error YamlChecker::error_at(const YAML::Node& node, const std::string& message) const {
  return Error{where(node) + ": " + message};
}

Status YamlChecker::only_keys(const YAML::Node& map, const std::string& label,
                              std::initializer_list<const char*> allowed) const {
  return only_keys(map, label, std::vector<std::string>(allowed.begin(), allowed.end()));
}

Status YamlChecker::only_keys(const YAML::Node& map, const std::string& label,
                              const std::vector<std::string>& allowed) const {
  std::set<std::string> seen;
  for (const auto& kv : map) {
    if (!kv.first.IsScalar()) return error_at(kv.first, label + ": keys must be plain names");
    const std::string key = kv.first.Scalar();
    bool ok = false;
    std::string list;
    for (const auto& a : allowed) {
      ok = ok || key == a;
      list += (list.empty() ? "" : ", ") + a;
    }
    if (!ok) return error_at(kv.first, "unknown key '" + key + "' in " + label + " (allowed: " + list + ")");
    if (!seen.insert(key).second) return error_at(kv.first, "duplicate key '" + key + "' in " + label);
  }
  return Status::Ok();
}

Result<std::string> YamlChecker::string_value(const YAML::Node& n, const std::string& label) const {
  if (!n.IsScalar()) return error_at(n, label + " must be a string");
  return n.Scalar();
}

Result<int64_t> YamlChecker::int_value(const YAML::Node& n, const std::string& label, int64_t min,
                                       int64_t max) const {
  if (!n.IsScalar()) return error_at(n, label + " must be an integer");
  const std::string& s = n.Scalar();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || end == s.c_str() || *end != '\0' || errno == ERANGE)
    return error_at(n, label + " must be an integer, got '" + s + "'");
  if (v < min || v > max)
    return error_at(n, label + " = " + s + " is out of range [" + std::to_string(min) + ", " +
                           std::to_string(max) + "]");
  return static_cast<int64_t>(v);
}

Result<double> YamlChecker::double_value(const YAML::Node& n, const std::string& label, double min,
                                         double max) const {
  if (!n.IsScalar()) return error_at(n, label + " must be a number");
  const std::string& s = n.Scalar();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end == s.c_str() || *end != '\0' || errno == ERANGE)
    return error_at(n, label + " must be a number, got '" + s + "'");
  if (!std::isfinite(v)) return error_at(n, label + " must be finite, got '" + s + "'");
  if (v < min || v > max) {
    std::ostringstream os;
    os << label << " = " << s << " is out of range [" << min << ", " << max << "]";
    return error_at(n, os.str());
  }
  return v;
}

Result<bool> YamlChecker::bool_value(const YAML::Node& n, const std::string& label) const {
  if (n.IsScalar()) {
    const std::string& s = n.Scalar();
    if (s == "true") return true;
    if (s == "false") return false;
  }
  return error_at(n, label + " must be true or false");
}

Result<std::vector<std::string>> YamlChecker::string_list(const YAML::Node& n,
                                                          const std::string& label) const {
  if (!n.IsSequence()) return error_at(n, label + " must be a list of strings");
  std::vector<std::string> out;
  for (const auto& item : n) {
    auto s = string_value(item, label + " entry");
    if (!s) return s.error();
    out.push_back(*s);
  }
  return out;
}

Result<std::map<std::string, std::string>> YamlChecker::string_map(const YAML::Node& n,
                                                                   const std::string& label) const {
  if (!n.IsMap()) return error_at(n, label + " must be a map of name: name");
  std::map<std::string, std::string> out;
  for (const auto& kv : n) {
    auto k = string_value(kv.first, label + " key");
    if (!k) return k.error();
    auto v = string_value(kv.second, label + "." + *k);
    if (!v) return v.error();
    if (v->empty()) return error_at(kv.second, label + "." + *k + " must not be empty");
    if (!out.emplace(*k, *v).second) return error_at(kv.first, "duplicate key '" + *k + "' in " + label);
  }
  return out;
}

}  // namespace earmag::config

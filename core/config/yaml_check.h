// Strict readers for YAML values that report "file:line: what is wrong".
#pragma once

#include "util/result.h"

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <initializer_list>
#include <map>
#include <string>
#include <vector>

namespace earmag::config {

class YamlChecker {
 public:
  explicit YamlChecker(std::string file) : file_(std::move(file)) {}

  std::string where(const YAML::Node& node) const;
  Error error_at(const YAML::Node& node, const std::string& message) const;

  // Every key of map is in allowed and appears once.
  Status only_keys(const YAML::Node& map, const std::string& label,
                   std::initializer_list<const char*> allowed) const;
  Status only_keys(const YAML::Node& map, const std::string& label, const std::vector<std::string>& allowed) const;

  Result<std::string> string_value(const YAML::Node& n, const std::string& label) const;
  Result<int64_t> int_value(const YAML::Node& n, const std::string& label, int64_t min,
                            int64_t max) const;
  Result<double> double_value(const YAML::Node& n, const std::string& label, double min,
                              double max) const;
  Result<bool> bool_value(const YAML::Node& n, const std::string& label) const;
  Result<std::vector<std::string>> string_list(const YAML::Node& n, const std::string& label) const;
  Result<std::map<std::string, std::string>> string_map(const YAML::Node& n,
                                                        const std::string& label) const;

 private:
  std::string file_;
};

}  // namespace earmag::config

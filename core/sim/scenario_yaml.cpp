// Scenario YAML: a strict reader and a writer, both driven by the schema.
//
// A file is a map with the same keys as scenario_schema.h plus `base:` (a
// preset to start from; without it the defaults of scenario.h). Every key
// given replaces that value of the base; lists (audio.sessions, drift,
// unlocks.times_s) are replaced as a whole. Any key the schema does not know
// is an error naming file:line, as is a value of the wrong type or range.
#include "util/regular_file.h"
#include "sim/scenario.h"

#include "earmag/number_text.hpp"

#include "config/yaml_check.h"
#include "sim/scenario_schema.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

namespace earmag::sim {
namespace {

// Reads values from a YAML tree into a Scenario, following the schema. The
// first error stops all further reading.
class Reader {
 public:
  Reader(const std::string& file, const YAML::Node& root) : check_(file) { stack_.push_back({root, "", {}}); }

  // Registers key for the current map; the child node, or an undefined node.
  YAML::Node child(const char* key) {
    Frame& f = stack_.back();
    f.keys.emplace_back(key);
    const YAML::Node& map = f.node;
    return map[key];
  }

  template <class F>
  void section(const char* key, F&& body) {
    if (!status_) return;
    YAML::Node n = child(key);
    if (!n) return;
    if (!n.IsMap()) return fail(n, label(key) + " must be a map");
    stack_.push_back({n, label(key), {}});
    body();
    finish_map();
    stack_.pop_back();
  }

  void number(const char* key, double& out, double min, double max) {
    if (YAML::Node n = present(key)) set(check_.double_value(n, label(key), min, max), out);
  }
  // An optional number: null (or ~) clears it.
  void number(const char* key, std::optional<double>& out, double min, double max) {
    YAML::Node n = present(key);
    if (!n) return;
    if (n.IsNull()) {
      out.reset();
      return;
    }
    auto r = check_.double_value(n, label(key), min, max);
    if (!r) return fail(r.error());
    out = *r;
  }
  void integer(const char* key, int& out, int min, int max) {
    if (YAML::Node n = present(key)) {
      auto r = check_.int_value(n, label(key), min, max);
      if (!r) return fail(r.error());
      out = static_cast<int>(*r);
    }
  }
  void boolean(const char* key, bool& out) {
    if (YAML::Node n = present(key)) set(check_.bool_value(n, label(key)), out);
  }
  void text(const char* key, std::string& out) {
    if (YAML::Node n = present(key)) set(check_.string_value(n, label(key)), out);
  }
  // A range is a number (a constant) or a list [min, max].
  void range(const char* key, Range& out, double min, double max) {
    YAML::Node n = present(key);
    if (!n) return;
    if (n.IsScalar()) {
      auto v = check_.double_value(n, label(key), min, max);
      if (!v) return fail(v.error());
      out = Range{*v, *v};
      return;
    }
    if (!n.IsSequence() || n.size() != 2) return fail(n, label(key) + " must be a number or a list [min, max]");
    auto lo = check_.double_value(n[0], label(key) + " min", min, max);
    if (!lo) return fail(lo.error());
    auto hi = check_.double_value(n[1], label(key) + " max", min, max);
    if (!hi) return fail(hi.error());
    if (*lo > *hi) return fail(n, label(key) + ": min must not exceed max");
    out = Range{*lo, *hi};
  }
  // A vector is [x, y, z]; null means "not fixed" (drawn at random).
  void vec3(const char* key, std::optional<Vec3>& out, double min, double max) {
    YAML::Node n = present(key);
    if (!n) return;
    if (n.IsNull()) {
      out.reset();
      return;
    }
    if (!n.IsSequence() || n.size() != 3) return fail(n, label(key) + " must be a list [x, y, z] or null");
    Vec3 v{};
    for (size_t i = 0; i < 3; ++i) {
      auto x = check_.double_value(n[i], label(key) + "[" + std::to_string(i) + "]", min, max);
      if (!x) return fail(x.error());
      v[i] = *x;
    }
    out = v;
  }
  void numbers(const char* key, std::vector<double>& out, double min, double max) {
    YAML::Node n = present(key);
    if (!n) return;
    if (!n.IsSequence()) return fail(n, label(key) + " must be a list of numbers");
    std::vector<double> values;
    for (size_t i = 0; i < n.size(); ++i) {
      auto x = check_.double_value(n[i], label(key) + "[" + std::to_string(i) + "]", min, max);
      if (!x) return fail(x.error());
      values.push_back(*x);
    }
    out = std::move(values);
  }
  template <class E>
  void choice(const char* key, E& out, std::initializer_list<std::pair<const char*, E>> options) {
    YAML::Node n = present(key);
    if (!n) return;
    std::string names;
    for (const auto& [name, value] : options) {
      if (n.IsScalar() && n.Scalar() == name) {
        out = value;
        return;
      }
      names += (names.empty() ? "" : ", ") + std::string(name);
    }
    fail(n, label(key) + " must be one of: " + names);
  }
  template <class T, class F>
  void list(const char* key, std::vector<T>& out, F&& item) {
    YAML::Node n = present(key);
    if (!n) return;
    if (!n.IsSequence()) return fail(n, label(key) + " must be a list");
    std::vector<T> items(n.size());
    for (size_t i = 0; i < n.size() && status_; ++i) {
      const std::string where = label(key) + "[" + std::to_string(i) + "]";
      if (!n[i].IsMap()) return fail(n[i], where + " must be a map");
      stack_.push_back({n[i], where, {}});
      item(items[i]);
      finish_map();
      stack_.pop_back();
    }
    if (status_) out = std::move(items);
  }
  void check(bool ok, const std::string& message) {
    if (status_ && !ok) fail(stack_.back().node, stack_.back().path + ": " + message);
  }

  // Unknown keys of the root map (call after the whole schema was visited).
  void finish_root() { finish_map(); }
  void allow_root_key(const char* key) { stack_.front().keys.emplace_back(key); }
  const Status& status() const { return status_; }

 private:
  struct Frame {
    YAML::Node node;
    std::string path;
    std::vector<std::string> keys;  // the keys the schema knows here
  };

  YAML::Node present(const char* key) {
    if (!status_) return YAML::Node(YAML::NodeType::Undefined);
    return child(key);
  }
  std::string label(const char* key) const {
    const std::string& p = stack_.back().path;
    return p.empty() ? key : p + "." + key;
  }
  template <class T>
  void set(const Result<T>& r, T& out) {
    if (!r) return fail(r.error());
    out = *r;
  }
  void fail(const Error& e) {
    if (status_) status_ = e;
  }
  void fail(const YAML::Node& n, const std::string& message) { fail(check_.error_at(n, message)); }

  void finish_map() {
    if (!status_) return;
    const Frame& f = stack_.back();
    std::set<std::string> seen;
    for (const auto& kv : f.node) {
      const std::string where = f.path.empty() ? "the scenario" : f.path;
      if (!kv.first.IsScalar()) return fail(kv.first, where + ": keys must be plain names");
      const std::string& key = kv.first.Scalar();
      bool known = false;
      for (const auto& k : f.keys) known = known || k == key;
      if (!known) {
        std::string allowed;
        for (const auto& k : f.keys) allowed += (allowed.empty() ? "" : ", ") + k;
        return fail(kv.first, "unknown key '" + key + "' in " + where + " (allowed: " + allowed + ")");
      }
      if (!seen.insert(key).second) return fail(kv.first, "duplicate key '" + key + "' in " + where);
    }
  }

  config::YamlChecker check_;
  std::vector<Frame> stack_;
  Status status_;
};

// The shortest decimal that reads back to the same double (earmag/number_text.hpp).
std::string shortest(double v) { return sdk::shortest_text(v); }

// Writes every field of a Scenario, following the schema.
class Writer {
 public:
  Writer() { out_ << YAML::BeginMap; }

  template <class F>
  void section(const char* key, F&& body) {
    out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    body();
    out_ << YAML::EndMap;
  }
  void number(const char* key, double v, double, double) { out_ << YAML::Key << key << YAML::Value << shortest(v); }
  void number(const char* key, const std::optional<double>& v, double, double) {
    out_ << YAML::Key << key << YAML::Value;
    if (v)
      out_ << shortest(*v);
    else
      out_ << YAML::Null;
  }
  void integer(const char* key, int v, int, int) { out_ << YAML::Key << key << YAML::Value << v; }
  void boolean(const char* key, bool v) { out_ << YAML::Key << key << YAML::Value << v; }
  void text(const char* key, const std::string& v) {
    out_ << YAML::Key << key << YAML::Value << YAML::DoubleQuoted << v;
  }
  void range(const char* key, const Range& r, double, double) {
    out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << shortest(r.min) << shortest(r.max)
         << YAML::EndSeq;
  }
  void vec3(const char* key, const std::optional<Vec3>& v, double, double) {
    out_ << YAML::Key << key << YAML::Value;
    if (!v) {
      out_ << YAML::Null;
      return;
    }
    out_ << YAML::Flow << YAML::BeginSeq;
    for (double x : *v) out_ << shortest(x);
    out_ << YAML::EndSeq;
  }
  void numbers(const char* key, const std::vector<double>& v, double, double) {
    out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
    for (double x : v) out_ << shortest(x);
    out_ << YAML::EndSeq;
  }
  template <class E>
  void choice(const char* key, const E& v, std::initializer_list<std::pair<const char*, E>> options) {
    for (const auto& [name, value] : options)
      if (value == v) out_ << YAML::Key << key << YAML::Value << name;
  }
  template <class T, class F>
  void list(const char* key, const std::vector<T>& items, F&& item) {
    out_ << YAML::Key << key << YAML::Value;
    if (items.empty()) {
      out_ << YAML::Flow << YAML::BeginSeq << YAML::EndSeq;
      return;
    }
    out_ << YAML::BeginSeq;
    for (const T& t : items) {
      out_ << YAML::BeginMap;
      item(t);
      out_ << YAML::EndMap;
    }
    out_ << YAML::EndSeq;
  }
  void check(bool, const std::string&) {}

  std::string finish() {
    out_ << YAML::EndMap;
    return std::string(out_.c_str()) + "\n";
  }

 private:
  YAML::Emitter out_;
};

std::string stem_of(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = base.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? base : base.substr(0, dot);
}

}  // namespace

Result<Scenario> parse_scenario_yaml(const std::string& text, const std::string& source_name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Error{source_name + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg};
  }
  config::YamlChecker check(source_name);
  if (!root.IsMap()) return check.error_at(root, "a scenario file must be a map of parameters");

  Scenario s;
  if (const YAML::Node base = root["base"]) {
    auto name = check.string_value(base, "base");
    if (!name) return name.error();
    auto p = preset(*name);
    if (!p) return check.error_at(base, p.error().message);
    s = std::move(*p);
  }
  // A file is its own scenario: named after the file unless it says otherwise.
  s.name = stem_of(source_name);
  Reader reader(source_name, root);
  reader.allow_root_key("base");
  describe(reader, s);
  reader.finish_root();
  if (!reader.status()) return reader.status().error();
  if (Status st = validate(s); !st) return Error{source_name + ": " + st.message()};
  return s;
}

Result<Scenario> load_scenario_file(const std::string& path) {
  // A scenario is a few kB; a FIFO or a device is refused at once, not waited on.
  constexpr size_t kMaxScenarioBytes = 1 << 20;
  std::string text;
  if (const std::string why = util::read_regular_file(path, kMaxScenarioBytes, &text); !why.empty())
    return Error{path + ": cannot read scenario file: " + why};
  return parse_scenario_yaml(text, path);
}

std::string scenario_to_yaml(const Scenario& scenario) {
  Writer w;
  describe(w, scenario);
  return w.finish();
}

}  // namespace earmag::sim

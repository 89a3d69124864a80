// A plugin's parameters, declared once: each one bound to the field of the
// plugin's options struct that it sets.
//
// Why: a parameter used to be written three times (the ABI declaration with
// its textual default, the options struct with its own default, and a hand
// copy in on_configure), and the three could disagree. A ParamSchema is the
// one declaration: the ABI table (what the host validates a config against,
// and `earmag plugins -v` and docs/parameters.md show) is generated from it,
// with every default taken from a default-constructed options struct, and
// read() fills the typed options from the resolved values, then checks what
// the host cannot: choices among names, and rules across fields.
//
//   struct Options { double gain = 1; int taps = 4; Mode mode = Mode::kFast; };
//   const earmag::sdk::ParamSchema<Options> kSchema = earmag::sdk::ParamSchema<Options>()
//       .number("gain", EARMAG_FIELD(gain), 0, 10, "", "Output gain.")
//       .integer("taps", EARMAG_FIELD(taps), 1, 64, "", "Filter taps.")
//       .choice("mode", EARMAG_FIELD(mode), {{"fast", Mode::kFast}, {"exact", Mode::kExact}},
//               "Speed or accuracy.")
//       .rule("taps must be even in exact mode", [](const Options& o) { return ... ; });
//   EARMAG_PLUGIN(MyPlugin, "my_plugin", "1.0.0", "...", kSchema, kInputs, kOutputs)
//   // in on_configure:  const Options o = kSchema.read(params);
//
// group() adds another schema's parameters under a prefix ("filter."): the
// config writes them nested (`filter: { tau_s: 2 }`) or dotted.
//
// host_group() binds a schema of host-wide settings (the site, the common
// input limits: earmag/domain/host_settings.h) that the plugin reads but does
// not declare: they are set once, in the host config's block of that name
// (`site: { latitude_deg: 52.2 }`), and reach the plugin through its context
// (earmag_host_api.host_setting), the sub-schema's defaults where the config
// is silent. They are not in the plugin's parameter table; the table's
// host_settings names the blocks.
//
// Errors: read() throws ConfigError naming the parameter (a choice not
// among the names, a rule that does not hold); declaring the same name twice
// is a programming error (std::logic_error at static initialisation).
#pragma once

#include "earmag/number_text.hpp"
#include "earmag/plugin.hpp"

#include <algorithm>
#include <deque>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

// The accessor of a field (or a nested field) of the options, for ParamSchema:
//   .number("gyro_window_s", EARMAG_FIELD(yaw.window_s), 1, 20, "s", "...")
#define EARMAG_FIELD(member) [](auto& earmag_options_) -> auto& { return earmag_options_.member; }
// The options themselves, for a group whose fields are the options' own:
//   .host_group("limits", EARMAG_WHOLE, domain::clock_limit_params<Options>())
#define EARMAG_WHOLE [](auto& earmag_options_) -> auto& { return earmag_options_; }

namespace earmag::sdk {

template <typename Options>
class ParamSchema {
 public:
  explicit ParamSchema(Options defaults = Options{}) : defaults_(std::move(defaults)) {}
  // Copies rebuild the ABI table over their own strings.
  ParamSchema(const ParamSchema& o)
      : defaults_(o.defaults_),
        entries_(o.entries_),
        rules_(o.rules_),
        host_blocks_(o.host_blocks_),
        host_blocks_text_(o.host_blocks_text_) {
    rebuild();
  }
  ParamSchema(ParamSchema&& o) noexcept(false)
      : defaults_(std::move(o.defaults_)),
        entries_(std::move(o.entries_)),
        rules_(std::move(o.rules_)),
        host_blocks_(std::move(o.host_blocks_)),
        host_blocks_text_(std::move(o.host_blocks_text_)) {
    rebuild();
  }
  ParamSchema& operator=(const ParamSchema&) = delete;
  ParamSchema& operator=(ParamSchema&&) = delete;

  // A real number in [min, max] (min > max: unbounded).
  template <typename Get>
  ParamSchema& number(const char* name, Get field, double min, double max, const char* unit,
                      const char* description) {
    return add(name, EARMAG_PARAM_DOUBLE, min, max, unit, description,
               [field](Options& o) { return shortest_text(field(o)); },
               [field](Options& o, const Params& p, const std::string& n) {
                 field(o) = static_cast<std::remove_reference_t<decltype(field(o))>>(p.get_double(n));
               });
  }

  // An integer in [min, max] (any integral field: int, uint32_t, int64_t, ...).
  template <typename Get>
  ParamSchema& integer(const char* name, Get field, double min, double max, const char* unit,
                       const char* description) {
    return add(name, EARMAG_PARAM_INT, min, max, unit, description,
               [field](Options& o) { return std::to_string(static_cast<long long>(field(o))); },
               [field](Options& o, const Params& p, const std::string& n) {
                 field(o) = static_cast<std::remove_reference_t<decltype(field(o))>>(p.get_int(n));
               });
  }

  template <typename Get>
  ParamSchema& flag(const char* name, Get field, const char* description) {
    return add(name, EARMAG_PARAM_BOOL, 1, 0, "", description,
               [field](Options& o) { return std::string(field(o) ? "true" : "false"); },
               [field](Options& o, const Params& p, const std::string& n) { field(o) = p.get_bool(n); });
  }

  template <typename Get>
  ParamSchema& text(const char* name, Get field, const char* description) {
    return add(name, EARMAG_PARAM_STRING, 1, 0, "", description, [field](Options& o) { return field(o); },
               [field](Options& o, const Params& p, const std::string& n) { field(o) = p.get_string(n); });
  }

  // One of a set of names, each standing for a value of the field (an enum).
  // Declared to the host as a string whose description lists the names.
  template <typename Get, typename Value = std::remove_reference_t<std::invoke_result_t<Get, Options&>>>
  ParamSchema& choice(const char* name, Get field, std::vector<std::pair<std::string, Value>> names,
                      const char* description) {
    std::string listed = std::string(description) + " One of:";
    for (size_t i = 0; i < names.size(); ++i) listed += (i ? ", " : " ") + names[i].first;
    listed += ".";
    return add(
        name, EARMAG_PARAM_STRING, 1, 0, "", listed,
        [field, names](Options& o) {
          for (const auto& [n, v] : names)
            if (v == field(o)) return n;
          throw std::logic_error("ParamSchema: a choice's default is none of its names");
        },
        [field, names](Options& o, const Params& p, const std::string& n) {
          const std::string given = p.get_string(n);
          for (const auto& [label, v] : names)
            if (label == given) {
              field(o) = v;
              return;
            }
          std::string all;
          for (const auto& [label, v] : names) all += (all.empty() ? "" : ", ") + label;
          throw ConfigError(n + ": '" + given + "' is not one of " + all);
        });
  }

  // A rule across fields that read() checks after every value is set; message
  // says what must hold ("unflag_threshold_deg must not exceed flag_threshold_deg").
  ParamSchema& rule(std::string message, std::function<bool(const Options&)> holds) {
    rules_.push_back({std::move(message), std::move(holds)});
    return *this;
  }

  // Every parameter (and rule) of sub, under prefix ("filter."), bound through
  // sub_of, which returns the sub-struct of Options the group sets.
  template <typename Sub, typename SubOf>
  ParamSchema& group(const std::string& prefix, SubOf sub_of, const ParamSchema<Sub>& sub) {
    return bind(prefix, false, sub_of, sub);
  }

  // Every parameter of sub as the host-wide settings of block ("site"), bound
  // through sub_of; read() takes "block.name" from the host, not the config.
  template <typename Sub, typename SubOf>
  ParamSchema& host_group(const std::string& block, SubOf sub_of, const ParamSchema<Sub>& sub) {
    if (block.empty() || block.find_first_of(".,") != std::string::npos)
      throw std::logic_error("ParamSchema: a host block is a plain name ('site')");
    note_host_block(block);
    return bind(block + ".", true, sub_of, sub);
  }

  // --- What the ABI needs: the declarations, defaults written out.
  const earmag_param_decl* decls() const { return decls_.empty() ? nullptr : decls_.data(); }
  uint32_t count() const { return static_cast<uint32_t>(decls_.size()); }
  // The host blocks read ("site,limits"), or null for none.
  const char* host_settings() const { return host_blocks_.empty() ? nullptr : host_blocks_text_.c_str(); }

  // --- What on_configure needs.
  // The options: the defaults, every declared value and host setting over
  // them, then the rules.
  Options read(const Params& p) const {
    Options o = defaults_;
    for (const auto& e : entries_) {
      if (!e.from_host) {
        e.read(o, p, e.name);
        continue;
      }
      std::string v;
      if (!p.host_setting(e.name, &v)) continue;  // not set in the config: the default
      // The host checked it against the same declaration; a value out of it
      // would come from another host's, so say so rather than run with it.
      const Params one(std::map<std::string, std::string>{{e.name, v}});
      if (e.type == EARMAG_PARAM_DOUBLE || e.type == EARMAG_PARAM_INT) {
        const double x = one.get_double(e.name);
        if (e.min <= e.max && !(x >= e.min && x <= e.max))
          throw ConfigError("host setting " + e.name + " = " + v + " is out of range [" + shortest_text(e.min) +
                            ", " + shortest_text(e.max) + "]");
      }
      e.read(o, one, e.name);
    }
    for (const auto& r : rules_)
      if (!r.holds(o)) throw ConfigError(r.message);
    return o;
  }

 private:
  template <typename>
  friend class ParamSchema;

  template <typename Sub, typename SubOf>
  ParamSchema& bind(const std::string& prefix, bool from_host, SubOf sub_of, const ParamSchema<Sub>& sub) {
    for (const auto& e : sub.entries_) {
      auto def = e.default_text;
      auto rd = e.read;
      // A host setting keeps its host-wide name in whatever group it sits.
      add((e.from_host ? e.name : prefix + e.name).c_str(), e.type, e.min, e.max, e.unit.c_str(), e.description,
          [sub_of, def](Options& o) { return def(sub_of(o)); },
          [sub_of, rd](Options& o, const Params& p, const std::string& n) { rd(sub_of(o), p, n); },
          from_host || e.from_host);
    }
    for (const auto& block : sub.host_blocks_) note_host_block(block);  // the sub-schema's are this one's too
    const std::string group_name = !prefix.empty() && prefix.back() == '.' ? prefix.substr(0, prefix.size() - 1) : prefix;
    for (const auto& r : sub.rules_) {
      auto holds = r.holds;
      rules_.push_back({group_name.empty() ? r.message : group_name + ": " + r.message,
                        [sub_of, holds](const Options& o) {
                          Options copy = o;
                          return holds(sub_of(copy));
                        }});
    }
    return *this;
  }

  struct Entry {
    std::string name;
    uint32_t type;
    double min, max;
    std::string unit;
    std::string description;
    std::function<std::string(Options&)> default_text;
    std::function<void(Options&, const Params&, const std::string&)> read;
    std::string default_value;  // default_text of the defaults, kept for the ABI table
    bool from_host = false;     // a host-wide setting: not in the ABI table
  };
  struct Rule {
    std::string message;
    std::function<bool(const Options&)> holds;
  };

  ParamSchema& add(const char* name, uint32_t type, double min, double max, const char* unit,
                   std::string description, std::function<std::string(Options&)> default_text,
                   std::function<void(Options&, const Params&, const std::string&)> read,
                   bool from_host = false) {
    for (const auto& e : entries_)
      if (e.name == name) throw std::logic_error(std::string("ParamSchema: '") + name + "' declared twice");
    Options copy = defaults_;  // the accessors take a mutable struct
    Entry e{name, type, min, max, unit, std::move(description), std::move(default_text), std::move(read), "",
            from_host};
    e.default_value = e.default_text(copy);
    entries_.push_back(std::move(e));
    // The deque never moves the strings the table points into.
    if (!from_host) decls_.push_back(decl_of(entries_.back()));
    return *this;
  }

  void note_host_block(const std::string& block) {
    if (std::find(host_blocks_.begin(), host_blocks_.end(), block) != host_blocks_.end()) return;
    host_blocks_.push_back(block);
    host_blocks_text_ += (host_blocks_text_.empty() ? "" : ",") + block;  // what the ABI table points at
  }

  static earmag_param_decl decl_of(const Entry& x) {
    return {x.name.c_str(), x.type, x.default_value.c_str(), x.min, x.max, x.unit.c_str(), x.description.c_str()};
  }
  // A copy's table points into the copy's own strings.
  void rebuild() {
    decls_.clear();
    for (const auto& x : entries_)
      if (!x.from_host) decls_.push_back(decl_of(x));
  }

  Options defaults_;
  std::deque<Entry> entries_;
  std::vector<earmag_param_decl> decls_;
  std::vector<Rule> rules_;
  std::vector<std::string> host_blocks_;  // {"site", "limits"}
  std::string host_blocks_text_;          // "site,limits"
};

namespace detail {
template <typename Options>
const earmag_param_decl* data_of(const ParamSchema<Options>& s) { return s.decls(); }
template <typename Options>
uint32_t count_of(const ParamSchema<Options>& s) { return s.count(); }
template <typename Options>
const char* host_settings_of(const ParamSchema<Options>& s) { return s.host_settings(); }
}  // namespace detail

}  // namespace earmag::sdk

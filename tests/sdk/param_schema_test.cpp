// ParamSchema (earmag/params.hpp): the ABI table it generates (names, types,
// defaults from the options struct, ranges), what read() fills in, and what it
// refuses (a choice not among its names, a rule that does not hold).
#include "earmag/params.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <string>

namespace earmag::sdk {
namespace {

enum class Mode { kFast, kExact };
struct Inner {
  double tau_s = 0.0125;
  float gain = 0.1f;
};
struct Options {
  double threshold_deg = 15;
  uint32_t max_users = 1024;
  bool learn = true;
  std::string label = "x";
  Mode mode = Mode::kExact;
  Inner inner;
  double low_deg = 5;
};

ParamSchema<Inner> inner_schema() {
  return ParamSchema<Inner>()
      .number("tau_s", [](Inner& i) -> double& { return i.tau_s; }, 0, 10, "s", "Time constant.")
      .number("gain", [](Inner& i) -> float& { return i.gain; }, 0, 1, "", "Gain.")
      .rule("tau_s must be positive", [](const Inner& i) { return i.tau_s > 0; });
}

const ParamSchema<Options> kSchema =
    ParamSchema<Options>()
        .number("threshold_deg", [](Options& o) -> double& { return o.threshold_deg; }, 1, 180, "deg", "T.")
        .integer("max_users", [](Options& o) -> uint32_t& { return o.max_users; }, 1, 1e6, "", "U.")
        .flag("learn", [](Options& o) -> bool& { return o.learn; }, "L.")
        .text("label", [](Options& o) -> std::string& { return o.label; }, "Label.")
        .choice("mode", [](Options& o) -> Mode& { return o.mode; }, {{"fast", Mode::kFast}, {"exact", Mode::kExact}},
                "Speed or accuracy.")
        .number("low_deg", [](Options& o) -> double& { return o.low_deg; }, 0, 180, "deg", "Low.")
        .group("inner.", [](Options& o) -> Inner& { return o.inner; }, inner_schema())
        .rule("low_deg must not exceed threshold_deg",
              [](const Options& o) { return o.low_deg <= o.threshold_deg; });

const earmag_param_decl* find(const char* name) {
  for (uint32_t i = 0; i < kSchema.count(); ++i)
    if (std::strcmp(kSchema.decls()[i].name, name) == 0) return &kSchema.decls()[i];
  return nullptr;
}

// What the host passes: every declared parameter, its default unless given.
Options read(std::map<std::string, std::string> given) {
  std::vector<std::string> keep;
  std::vector<earmag_param> ps;
  for (uint32_t i = 0; i < kSchema.count(); ++i) {
    const auto& d = kSchema.decls()[i];
    auto it = given.find(d.name);
    keep.push_back(it != given.end() ? it->second : d.default_value);
  }
  for (uint32_t i = 0; i < kSchema.count(); ++i) ps.push_back({kSchema.decls()[i].name, keep[i].c_str()});
  return kSchema.read(Params(ps.data(), static_cast<uint32_t>(ps.size())));
}

TEST(ParamSchema, TheAbiTableComesFromTheDeclarationsAndTheDefaults) {
  ASSERT_EQ(kSchema.count(), 8u);
  EXPECT_STREQ(find("threshold_deg")->default_value, "15");
  EXPECT_EQ(find("threshold_deg")->type, EARMAG_PARAM_DOUBLE);
  EXPECT_EQ(find("threshold_deg")->min_value, 1);
  EXPECT_STREQ(find("threshold_deg")->unit, "deg");
  EXPECT_STREQ(find("max_users")->default_value, "1024");
  EXPECT_EQ(find("max_users")->type, EARMAG_PARAM_INT);
  EXPECT_STREQ(find("learn")->default_value, "true");
  EXPECT_STREQ(find("label")->default_value, "x");
  EXPECT_STREQ(find("mode")->default_value, "exact");
  EXPECT_STREQ(find("mode")->description, "Speed or accuracy. One of: fast, exact.");
  EXPECT_STREQ(find("inner.tau_s")->default_value, "0.0125");  // shortest round trip
  EXPECT_STREQ(find("inner.gain")->default_value, "0.1");      // in the field's own precision
}

TEST(ParamSchema, CopiesKeepTheirOwnTable) {
  const ParamSchema<Options> copy = kSchema;
  EXPECT_NE(copy.decls(), kSchema.decls());
  EXPECT_STREQ(copy.decls()[0].name, "threshold_deg");
  EXPECT_STREQ(copy.decls()[7].default_value, "0.1");
}

TEST(ParamSchema, ReadFillsTheTypedOptions) {
  const Options d = read({});
  EXPECT_EQ(d.threshold_deg, 15);
  EXPECT_EQ(d.inner.gain, 0.1f);
  const Options o = read({{"threshold_deg", "20"}, {"max_users", "7"}, {"learn", "false"}, {"label", "y"},
                          {"mode", "fast"}, {"inner.tau_s", "2"}});
  EXPECT_EQ(o.threshold_deg, 20);
  EXPECT_EQ(o.max_users, 7u);
  EXPECT_FALSE(o.learn);
  EXPECT_EQ(o.label, "y");
  EXPECT_EQ(o.mode, Mode::kFast);
  EXPECT_EQ(o.inner.tau_s, 2);
}

TEST(ParamSchema, RefusesBadChoicesAndBrokenRules) {
  try {
    read({{"mode", "slow"}});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "mode: 'slow' is not one of fast, exact");
  }
  try {
    read({{"low_deg", "30"}});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "low_deg must not exceed threshold_deg");
  }
  try {
    read({{"inner.tau_s", "0"}});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "inner: tau_s must be positive");
  }
}

TEST(ParamSchema, ANameDeclaredTwiceIsAProgrammingError) {
  EXPECT_THROW(ParamSchema<Options>()
                   .number("a", [](Options& o) -> double& { return o.low_deg; }, 0, 1, "", "")
                   .number("a", [](Options& o) -> double& { return o.low_deg; }, 0, 1, "", ""),
               std::logic_error);
}

// --- Host-wide settings (host_group): read through the context, not declared.

struct Sited {
  Inner site;
  double max_skew_s = 600;
  double own = 1;
};
struct SkewOnly {
  double max_skew_s = 600;
};
ParamSchema<SkewOnly> skew_schema() {
  return ParamSchema<SkewOnly>().number("max_skew_s", [](SkewOnly& o) -> double& { return o.max_skew_s; }, 1, 1e9,
                                        "s", "Skew.");
}
struct Wrapped {
  Sited sited;
};

const ParamSchema<Sited> kSited =
    ParamSchema<Sited>()
        .host_group("site", [](Sited& o) -> Inner& { return o.site; }, inner_schema())
        .host_group("limits", EARMAG_WHOLE, ParamSchema<Sited>().number(
                                                "max_skew_s", EARMAG_FIELD(max_skew_s), 1, 1e9, "s", "Skew."))
        .number("own", EARMAG_FIELD(own), 0, 10, "", "Own.");

// A host answering host_setting from a map, as earmag_host_api does.
struct FakeHost {
  std::map<std::string, std::string> settings;
  earmag_host_api api{};
  FakeHost() {
    api.ctx = this;
    api.host_setting = [](void* c, const char* n) -> const char* {
      auto& m = static_cast<FakeHost*>(c)->settings;
      auto it = m.find(n);
      return it == m.end() ? nullptr : it->second.c_str();
    };
  }
};

Sited read_sited(std::map<std::string, std::string> host) {
  FakeHost h;
  h.settings = std::move(host);
  const earmag_param own{"own", "2"};
  return kSited.read(Params(&own, 1, &h.api));
}

TEST(ParamSchema, HostSettingsAreNotInTheTableButNamedAsBlocks) {
  ASSERT_EQ(kSited.count(), 1u);
  const earmag_param_decl* own = kSited.decls();
  ASSERT_NE(own, nullptr);
  EXPECT_STREQ(own[0].name, "own");
  EXPECT_STREQ(kSited.host_settings(), "site,limits");
  // A group that holds host settings passes them (and their blocks) on, under their host names.
  const auto wrapped = ParamSchema<Wrapped>().group("inner.", EARMAG_FIELD(sited), kSited);
  ASSERT_EQ(wrapped.count(), 1u);
  const earmag_param_decl* decls = wrapped.decls();
  ASSERT_NE(decls, nullptr);
  EXPECT_STREQ(decls[0].name, "inner.own");
  EXPECT_STREQ(wrapped.host_settings(), "site,limits");
  EXPECT_EQ(ParamSchema<SkewOnly>().host_settings(), nullptr);
  EXPECT_EQ(skew_schema().host_settings(), nullptr);
}

TEST(ParamSchema, HostSettingsComeFromTheContextOrStayDefaults) {
  const Sited d = read_sited({});
  EXPECT_EQ(d.site.tau_s, 0.0125);  // unset: the struct's default
  EXPECT_EQ(d.max_skew_s, 600);
  EXPECT_EQ(d.own, 2);
  const Sited s = read_sited({{"site.tau_s", "2.5"}, {"limits.max_skew_s", "30"}});
  EXPECT_EQ(s.site.tau_s, 2.5);
  EXPECT_EQ(s.max_skew_s, 30);
}

TEST(ParamSchema, HostSettingsAreCheckedOnArrival) {
  try {
    read_sited({{"site.tau_s", "11"}});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "host setting site.tau_s = 11 is out of range [0, 10]");
  }
  try {
    read_sited({{"site.tau_s", "0"}});  // in range, but the group's rule fails
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "site: tau_s must be positive");
  }
  EXPECT_THROW(read_sited({{"limits.max_skew_s", "soon"}}), ConfigError);
  EXPECT_THROW(ParamSchema<Sited>().host_group("si.te", EARMAG_FIELD(site), inner_schema()), std::logic_error);
}

}  // namespace
}  // namespace earmag::sdk

// `earmag security`: a DDS Security authority and its identities by role
// (security/identity_store.h; docs/security.md says which files go where and
// how to rotate them).
#include "cli/commands.h"
#include "cli/exit_codes.h"
#include "security/identity_store.h"
#include "security/roles.h"

#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>

namespace earmag::cli {
namespace {

struct AddOptions {
  security::IdentityOptions identity;
  std::string not_before;  // YYYY-MM-DD, UTC; empty: now
};

// "2026-12-24" as a UTC time.
bool parse_date(const std::string& s, std::time_t* out) {
  std::tm tm{};
  const char* end = strptime(s.c_str(), "%Y-%m-%d", &tm);
  if (end == nullptr || *end != '\0') return false;
  *out = timegm(&tm);
  return true;
}

int add(AddOptions o) {
  if (!o.not_before.empty() && !parse_date(o.not_before, &o.identity.not_before)) {
    std::cerr << "earmag security add: --not-before '" << o.not_before << "' is not YYYY-MM-DD\n";
    return kExitUsage;
  }
  auto dir = security::add_identity(o.identity);
  if (!dir) {
    std::cerr << "earmag security add: " << dir.error().message << "\n";
    return kExitFailure;
  }
  auto loaded = security::load_identity(*dir, std::time(nullptr));
  std::printf("earmag security add: %s in %s\n", loaded ? loaded->summary.c_str() : o.identity.identity.c_str(),
              dir->c_str());
  if (!loaded) std::printf("  note: %s\n", loaded.error().message.c_str());
  return kExitOk;
}

int check(const std::string& dir) {
  auto loaded = security::load_identity(dir, std::time(nullptr));
  if (!loaded) {
    std::cerr << "earmag security check: " << loaded.error().message << "\n";
    return kExitFailure;
  }
  std::printf("%s: %s\n", dir.c_str(), loaded->summary.c_str());
  return kExitOk;
}

void roles() {
  for (const auto& r : security::roles()) {
    std::printf("%s: %s\n", r.name.c_str(), r.description.c_str());
    for (const auto* list : {&r.publish, &r.subscribe}) {
      std::printf("  %s:", list == &r.publish ? "publishes" : "subscribes");
      if (list->empty()) std::printf(" nothing");
      for (const auto& t : *list) std::printf(" %s", t.c_str());
      std::printf("\n");
    }
  }
}

}  // namespace

void add_security_command(CLI::App& app, int* exit_code) {
  CLI::App* cmd = app.add_subcommand("security", "DDS Security: a CA and identities by role (docs/security.md)");
  cmd->require_subcommand(1);

  auto init = std::make_shared<security::AuthorityOptions>();
  CLI::App* i = cmd->add_subcommand("init", "Make a CA and the signed governance in DIR");
  i->add_option("dir", init->dir, "directory of the new authority")->required();
  i->add_option("--days", init->days, "the CA's validity in days")->check(CLI::Range(1, 36500))->capture_default_str();
  i->callback([init, exit_code] {
    if (auto s = security::init_authority(*init); !s) {
      std::cerr << "earmag security init: " << s.message() << "\n";
      *exit_code = kExitFailure;
      return;
    }
    std::printf("earmag security init: a CA and governance in %s (keep %s/ca/ca.key offline)\n", init->dir.c_str(),
                init->dir.c_str());
    *exit_code = kExitOk;
  });

  auto a = std::make_shared<AddOptions>();
  CLI::App* ad = cmd->add_subcommand("add", "Issue an identity with its role's permissions");
  ad->add_option("identity", a->identity.identity, "the identity's name (its certificate's CN)")->required();
  ad->add_option("--role", a->identity.role, "one of: " + security::role_names())->required();
  ad->add_option("--dir", a->identity.dir, "the authority's directory (earmag security init)")->required();
  ad->add_option("--days", a->identity.days, "validity in days")->check(CLI::Range(1, 36500))->capture_default_str();
  ad->add_option("--not-before", a->not_before, "valid from this UTC date, YYYY-MM-DD (default: now)");
  ad->add_flag("--replace", a->identity.replace, "re-issue an existing identity (rotation)");
  ad->callback([a, exit_code] { *exit_code = add(*a); });

  auto dir = std::make_shared<std::string>();
  CLI::App* c = cmd->add_subcommand("check", "Check an identity directory as a participant would load it");
  c->add_option("identity_dir", *dir, "DIR/identities/NAME")->required();
  c->callback([dir, exit_code] { *exit_code = check(*dir); });

  CLI::App* r = cmd->add_subcommand("roles", "List the roles and the topics each may publish and subscribe");
  r->callback([exit_code] {
    roles();
    *exit_code = kExitOk;
  });
}

}  // namespace earmag::cli

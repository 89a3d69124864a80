// The files of an earmag security domain, and how a participant is secured
// from them.
//
// `earmag security init DIR` makes the authority; `earmag security add`
// issues identities into it. Each identity directory is self-contained: it is
// what is copied to the machine that runs the participant (`--security` on
// every command that joins DDS, `host.security` in a host config), and it
// holds no key but its own. The CA key stays in DIR/ca.
//
//   DIR/ca/ca.pem, ca.key              the CA (identity and permissions CA alike); ca.key 0600
//   DIR/governance.xml, governance.p7s the domain's rules, and the same signed by the CA
//   DIR/identities/NAME/
//     identity_ca.pem                  copy of DIR/ca/ca.pem
//     governance.p7s                   copy of DIR/governance.p7s
//     cert.pem, key.pem                NAME's certificate "CN=NAME,O=earmag" and its key (0600)
//     permissions.xml, permissions.p7s NAME's role's grants, and the same signed by the CA
//     role                             the role's name, for people
//
// docs/security.md says how to rotate each of them.
#pragma once

#include "util/result.h"

#include <ctime>
#include <string>
#include <utility>
#include <vector>

namespace earmag::security {

struct AuthorityOptions {
  std::string dir;
  int days = 3650;  // the CA's validity
};
// Makes DIR's CA and governance; refuses a DIR that already has a CA.
Status init_authority(const AuthorityOptions& options);

struct IdentityOptions {
  std::string dir;       // made by init_authority
  std::string identity;  // [A-Za-z0-9._-], 1..64 characters
  std::string role;      // roles.h
  int days = 365;
  std::time_t not_before = 0;  // 0: now
  bool replace = false;        // re-issue an existing identity (rotation)
};
// Issues the identity; returns its directory.
Result<std::string> add_identity(const IdentityOptions& options);

// What a participant needs to join a secured domain as the identity in dir:
// the Fast DDS properties that load the built-in PKI-DH, access-control and
// AES-GCM-GMAC plugins with its files, after checking those files at `now`
// (each failure says which file and why).
struct ParticipantSecurity {
  std::vector<std::pair<std::string, std::string>> properties;
  std::string identity;  // the certificate's CN (the name `security add` gave it)
  std::string role;
  std::string summary;   // "identity gw1 (role gateway, valid until 2027-12-24T10:00:00 UTC)"
};
Result<ParticipantSecurity> load_identity(const std::string& identity_dir, std::time_t now);

}  // namespace earmag::security

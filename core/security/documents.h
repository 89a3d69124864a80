// The DDS Security governance and permissions documents earmag issues, as
// XML text (OMG DDS Security 1.1, §9.4.1.2–9.4.1.3); pki.h signs them.
//
// One governance for every earmag domain (0..232): unauthenticated
// participants are refused, joining needs permissions, discovery, liveliness
// and every topic's metadata and payload are encrypted, and reading and
// writing every topic is access-controlled. Permissions grant one identity
// (by its certificate's subject) its role's topics (roles.h), for the
// certificate's validity, and deny everything else.
#pragma once

#include "security/roles.h"

#include <string>

namespace earmag::security {

std::string governance_xml();

// subject: the certificate's subject as DDS Security compares it ("CN=gw1,O=earmag");
// not_before/not_after: UTC, "YYYY-MM-DDTHH:MM:SS".
std::string permissions_xml(const std::string& subject, const Role& role, const std::string& not_before,
                            const std::string& not_after);

}  // namespace earmag::security

// The roles a DDS Security identity can hold, and what each may publish and
// subscribe: the one table permissions documents, `earmag security add` and
// docs/security.md are made from.
//
// Why roles and not per-topic grants: the parties on a gateway's domain are
// few and fixed (bridges, the gateway host, apps, recorders, operators), and
// an operator issuing an identity should pick what the party is, not list
// topics. Topic patterns match any namespace (`*/raw/mag` is the raw
// magnetometer topic of every deployment on the domain), as host.namespace
// and tools' --namespace choose it per deployment.
#pragma once

#include <string>
#include <vector>

namespace earmag::security {

struct Role {
  std::string name;
  std::string description;
  std::vector<std::string> publish;    // DDS topic name patterns (fnmatch, as DDS Security permissions)
  std::vector<std::string> subscribe;
};

// Every role, in the order docs list them.
const std::vector<Role>& roles();
// The role named NAME, or null.
const Role* find_role(const std::string& name);
// "bridge, simulator, gateway, viewer, recorder, operator"
std::string role_names();

}  // namespace earmag::security

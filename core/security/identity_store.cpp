#include "security/identity_store.h"

#include "security/documents.h"
#include "security/pki.h"
#include "security/roles.h"
#include "util/regular_file.h"
#include "util/state_files.h"
#include "util/xml_escape.h"

#include <filesystem>

namespace earmag::security {

namespace fs = std::filesystem;

namespace {

constexpr size_t kMaxFileBytes = 1 << 20;  // PEM and XML documents are a few kB

Result<std::string> read(const fs::path& path) {
  std::string text;
  if (auto e = util::read_regular_file(path.string(), kMaxFileBytes, &text); !e.empty())
    return make_error(path.filename().string() + ": " + e);
  return text;
}

Status write(const fs::path& dir, const std::string& name, const std::string& text, unsigned mode = 0644) {
  if (auto e = util::atomic_write_file(dir.string(), name, text, mode); !e.empty()) return make_error(e);
  return Status::Ok();
}

bool valid_identity_name(const std::string& s) {
  if (s.empty() || s.size() > 64 || s == "." || s == "..") return false;
  for (char c : s) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string file_uri(const fs::path& p) { return "file://" + fs::absolute(p).lexically_normal().string(); }

}  // namespace

Status init_authority(const AuthorityOptions& o) {
  const fs::path dir(o.dir);
  std::error_code ec;
  if (fs::exists(dir / "ca" / "ca.pem", ec))
    return make_error(o.dir + " already has a CA (" + (dir / "ca" / "ca.pem").string() +
                      "); a new authority needs a new directory");
  if (o.days < 1 || o.days > 36500) return make_error("--days must be 1..36500");
  Validity v;
  v.not_before = std::time(nullptr) - 60;  // a minute's slack for clocks a little behind
  v.days = o.days;
  auto ca = make_certificate_authority("earmag CA " + iso_utc(v.not_before), v);
  if (!ca) return ca.error();
  const std::string governance = governance_xml();
  auto signed_governance = sign_document(*ca, governance);
  if (!signed_governance) return signed_governance.error();
  if (auto s = write(dir / "ca", "ca.key", ca->key_pem, 0600); !s) return s;
  if (auto s = write(dir / "ca", "ca.pem", ca->certificate_pem); !s) return s;
  if (auto s = write(dir, "governance.xml", governance); !s) return s;
  return write(dir, "governance.p7s", *signed_governance);
}

Result<std::string> add_identity(const IdentityOptions& o) {
  if (!valid_identity_name(o.identity))
    return make_error("identity name '" + o.identity + "' must be 1..64 of A-Z a-z 0-9 . _ -");
  const Role* role = find_role(o.role);
  if (role == nullptr) return make_error("unknown role '" + o.role + "' (roles: " + role_names() + ")");
  if (o.days < 1 || o.days > 36500) return make_error("--days must be 1..36500");
  const fs::path dir(o.dir);
  const fs::path out = dir / "identities" / o.identity;
  std::error_code ec;
  if (fs::exists(out / "cert.pem", ec) && !o.replace)
    return make_error("identity " + o.identity + " exists (" + out.string() + "); --replace re-issues it");
  auto ca_pem = read(dir / "ca" / "ca.pem");
  if (!ca_pem) return make_error("no CA in " + o.dir + " (earmag security init " + o.dir + "): " + ca_pem.error().message);
  auto ca_key = read(dir / "ca" / "ca.key");
  if (!ca_key) return make_error("cannot read the CA key: " + ca_key.error().message);
  auto governance = read(dir / "governance.p7s");
  if (!governance) return make_error("cannot read the signed governance: " + governance.error().message);
  const KeyAndCertificate ca{*ca_key, *ca_pem};

  Validity v;
  v.not_before = o.not_before != 0 ? o.not_before : std::time(nullptr) - 60;
  v.days = o.days;
  auto issued = issue_identity(ca, o.identity, v);
  if (!issued) return issued.error();
  auto info = certificate_info(issued->certificate_pem);
  if (!info) return info.error();
  const std::string permissions = permissions_xml(info->subject, *role, info->not_before, info->not_after);
  auto signed_permissions = sign_document(ca, permissions);
  if (!signed_permissions) return signed_permissions.error();

  struct File {
    const char* name;
    const std::string* text;
    unsigned mode;
  };
  const File files[] = {{"key.pem", &issued->key_pem, 0600},
                        {"cert.pem", &issued->certificate_pem, 0644},
                        {"identity_ca.pem", &*ca_pem, 0644},
                        {"governance.p7s", &*governance, 0644},
                        {"permissions.xml", &permissions, 0644},
                        {"permissions.p7s", &*signed_permissions, 0644}};
  for (const File& f : files)
    if (auto s = write(out, f.name, *f.text, f.mode); !s) return s.error();
  if (auto s = write(out, "role", role->name + "\n"); !s) return s.error();
  return out.string();
}

Result<ParticipantSecurity> load_identity(const std::string& identity_dir, std::time_t now) {
  const fs::path dir(identity_dir);
  const std::string where = "security identity " + identity_dir + ": ";
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return make_error(where + "not a directory (made by `earmag security add NAME --role ROLE --dir DIR`, "
                              "as DIR/identities/NAME)");
  auto ca = read(dir / "identity_ca.pem");
  auto cert = read(dir / "cert.pem");
  auto key = read(dir / "key.pem");
  auto governance = read(dir / "governance.p7s");
  auto permissions = read(dir / "permissions.p7s");
  for (const auto* r : {&ca, &cert, &key, &governance, &permissions})
    if (!*r) return make_error(where + r->error().message);

  if (auto s = verify_certificate(*ca, *cert, now); !s) return make_error(where + "cert.pem: " + s.message());
  if (auto s = verify_key_pair(*cert, *key); !s) return make_error(where + "key.pem: " + s.message());
  if (auto s = verify_document(*ca, *governance, nullptr); !s)
    return make_error(where + "governance.p7s: " + s.message());
  std::string permissions_text;
  if (auto s = verify_document(*ca, *permissions, &permissions_text); !s)
    return make_error(where + "permissions.p7s: " + s.message());
  auto info = certificate_info(*cert);
  if (!info) return make_error(where + "cert.pem: " + info.error().message);
  if (permissions_text.find("<subject_name>" + util::xml_escape(info->subject) + "</subject_name>") == std::string::npos)
    return make_error(where + "permissions.p7s grants another subject than cert.pem's " + info->subject +
                      " (re-issue with `earmag security add --replace`)");

  ParticipantSecurity out;
  // Its name is the certificate's CN: the directory may be called anything
  // (systemd's credentials directory is the unit's name).
  const auto cn = info->subject.find("CN=");
  out.identity = cn == std::string::npos ? dir.filename().string()
                                         : info->subject.substr(cn + 3, info->subject.find(',', cn) - cn - 3);
  std::string role;
  if (auto r = read(dir / "role")) role = *r;
  while (!role.empty() && (role.back() == '\n' || role.back() == ' ')) role.pop_back();
  out.role = role.empty() ? "?" : role;
  out.summary = "identity " + out.identity + " (role " + out.role + ", valid until " + info->not_after + " UTC)";
  const std::string auth = "dds.sec.auth.builtin.PKI-DH.";
  const std::string access = "dds.sec.access.builtin.Access-Permissions.";
  out.properties = {
      {"dds.sec.auth.plugin", "builtin.PKI-DH"},
      {auth + "identity_ca", file_uri(dir / "identity_ca.pem")},
      {auth + "identity_certificate", file_uri(dir / "cert.pem")},
      {auth + "private_key", file_uri(dir / "key.pem")},
      {"dds.sec.access.plugin", "builtin.Access-Permissions"},
      {access + "permissions_ca", file_uri(dir / "identity_ca.pem")},
      {access + "governance", file_uri(dir / "governance.p7s")},
      {access + "permissions", file_uri(dir / "permissions.p7s")},
      {"dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC"},
  };
  return out;
}

}  // namespace earmag::security

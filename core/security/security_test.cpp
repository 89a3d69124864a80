// The security library without DDS: what each role is granted, the CA's
// signatures, and every way an identity directory can be wrong.
#include "security/documents.h"
#include "security/identity_store.h"
#include "security/pki.h"
#include "security/roles.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace earmag::security {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

class ScratchDir {
 public:
  ScratchDir() {
    std::string t = (fs::temp_directory_path() / "earmag-security-XXXXXX").string();
    path_ = mkdtemp(t.data());
  }
  ~ScratchDir() { fs::remove_all(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

TEST(Roles, EachRoleIsGrantedItsTopicsAndNothingElse) {
  const Role* viewer = find_role("viewer");
  ASSERT_NE(viewer, nullptr);
  const std::string p = permissions_xml("CN=v,O=earmag", *viewer, "2026-01-01T00:00:00", "2027-01-01T00:00:00");
  EXPECT_NE(p.find("<topic>*/heading</topic>"), std::string::npos);
  EXPECT_NE(p.find("<topic>*/heading/fused</topic>"), std::string::npos);
  EXPECT_EQ(p.find("raw/"), std::string::npos) << p;
  EXPECT_EQ(p.find("<publish>"), std::string::npos) << "a viewer publishes nothing";
  EXPECT_NE(p.find("<default>DENY</default>"), std::string::npos);

  const Role* bridge = find_role("bridge");
  ASSERT_NE(bridge, nullptr);
  EXPECT_TRUE(bridge->subscribe.empty());
  for (const auto& t : bridge->publish) EXPECT_EQ(t.find("calibration"), std::string::npos) << t;
  const Role* gateway = find_role("gateway");
  ASSERT_NE(gateway, nullptr);
  for (const auto& t : gateway->publish) EXPECT_EQ(t.find("raw/"), std::string::npos) << t;
  EXPECT_EQ(find_role("admin"), nullptr);
  EXPECT_EQ(role_names(), "bridge, simulator, gateway, viewer, recorder, operator");
}

TEST(Documents, GovernanceRefusesTheUnauthenticatedAndEncryptsDiscoveryMetadataAndPayload) {
  const std::string g = governance_xml();
  for (const char* must : {"<allow_unauthenticated_participants>false", "<enable_join_access_control>true",
                           "<discovery_protection_kind>ENCRYPT", "<liveliness_protection_kind>ENCRYPT",
                           "<enable_read_access_control>true", "<enable_write_access_control>true",
                           "<metadata_protection_kind>ENCRYPT", "<data_protection_kind>ENCRYPT"})
    EXPECT_NE(g.find(must), std::string::npos) << must;
}

TEST(Documents, SubjectsAreEscaped) {
  const std::string p = permissions_xml("CN=a<b>&\"c\",O=earmag", *find_role("operator"), "x", "y");
  EXPECT_NE(p.find("CN=a&lt;b&gt;&amp;&quot;c&quot;,O=earmag"), std::string::npos) << p;
}

class Pki : public ::testing::Test {
 protected:
  void SetUp() override {
    Validity v;
    v.not_before = std::time(nullptr) - 60;
    auto a = make_certificate_authority("test CA", v);
    ASSERT_TRUE(a) << a.error().message;
    ca_ = *a;
    auto b = make_certificate_authority("other CA", v);
    ASSERT_TRUE(b) << b.error().message;
    other_ = *b;
  }
  KeyAndCertificate ca_, other_;
};

TEST_F(Pki, AnIssuedIdentityVerifiesAgainstItsCaOnlyAndWithinItsValidity) {
  Validity v;
  v.not_before = std::time(nullptr) - 60;
  v.days = 10;
  auto id = issue_identity(ca_, "gw1", v);
  ASSERT_TRUE(id) << id.error().message;
  const std::time_t now = std::time(nullptr);
  EXPECT_TRUE(verify_certificate(ca_.certificate_pem, id->certificate_pem, now));
  EXPECT_TRUE(verify_key_pair(id->certificate_pem, id->key_pem));

  const auto foreign = verify_certificate(other_.certificate_pem, id->certificate_pem, now);
  ASSERT_FALSE(foreign);
  EXPECT_NE(foreign.message().find("not issued by this CA"), std::string::npos) << foreign.message();
  const auto late = verify_certificate(ca_.certificate_pem, id->certificate_pem, now + 11 * 86400);
  ASSERT_FALSE(late);
  EXPECT_NE(late.message().find("expired on"), std::string::npos) << late.message();
  const auto early = verify_certificate(ca_.certificate_pem, id->certificate_pem, now - 86400);
  ASSERT_FALSE(early);
  EXPECT_NE(early.message().find("not valid before"), std::string::npos) << early.message();

  auto another = issue_identity(ca_, "gw2", v);
  ASSERT_TRUE(another);
  EXPECT_FALSE(verify_key_pair(id->certificate_pem, another->key_pem));
  auto info = certificate_info(id->certificate_pem);
  ASSERT_TRUE(info);
  EXPECT_EQ(info->subject, "O=earmag,CN=gw1");
}

TEST_F(Pki, ASignedDocumentVerifiesUnchangedAndOnlyAgainstItsSigner) {
  auto signed_doc = sign_document(ca_, "<dds>granted</dds>\n");
  ASSERT_TRUE(signed_doc) << signed_doc.error().message;
  std::string text;
  EXPECT_TRUE(verify_document(ca_.certificate_pem, *signed_doc, &text));
  EXPECT_NE(text.find("<dds>granted</dds>"), std::string::npos);
  EXPECT_FALSE(verify_document(other_.certificate_pem, *signed_doc, nullptr));
  std::string tampered = *signed_doc;
  tampered.replace(tampered.find("granted"), 7, "GRANTED");
  EXPECT_FALSE(verify_document(ca_.certificate_pem, tampered, nullptr));
  EXPECT_FALSE(verify_document(ca_.certificate_pem, "not smime", nullptr));
}

TEST(IdentityStore, InitOnceAddByRoleAndLoadWhatAParticipantNeeds) {
  ScratchDir d;
  const std::string dir = d.path() + "/auth";
  ASSERT_TRUE(init_authority({dir}));
  const auto again = init_authority({dir});
  ASSERT_FALSE(again);
  EXPECT_NE(again.message().find("already has a CA"), std::string::npos);
  EXPECT_EQ(fs::status(dir + "/ca/ca.key").permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);

  IdentityOptions o{dir, "gw1", "gateway"};
  auto out = add_identity(o);
  ASSERT_TRUE(out) << out.error().message;
  EXPECT_EQ(fs::status(*out + "/key.pem").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write);
  EXPECT_FALSE(fs::exists(*out + "/ca.key")) << "an identity directory holds no CA key";
  auto loaded = load_identity(*out, std::time(nullptr));
  ASSERT_TRUE(loaded) << loaded.error().message;
  EXPECT_EQ(loaded->role, "gateway");
  EXPECT_EQ(loaded->identity, "gw1");
  // Copied elsewhere (systemd's credentials directory), it is still gw1.
  fs::copy(*out, d.path() + "/earmag.service");
  auto moved = load_identity(d.path() + "/earmag.service", std::time(nullptr));
  ASSERT_TRUE(moved) << moved.error().message;
  EXPECT_EQ(moved->identity, "gw1");
  std::map<std::string, std::string> props(loaded->properties.begin(), loaded->properties.end());
  EXPECT_EQ(props["dds.sec.auth.plugin"], "builtin.PKI-DH");
  EXPECT_EQ(props["dds.sec.access.plugin"], "builtin.Access-Permissions");
  EXPECT_EQ(props["dds.sec.crypto.plugin"], "builtin.AES-GCM-GMAC");
  EXPECT_EQ(props["dds.sec.auth.builtin.PKI-DH.private_key"], "file://" + *out + "/key.pem");

  const std::string cert_before = slurp(*out + "/cert.pem");
  const auto exists = add_identity(o);
  ASSERT_FALSE(exists);
  EXPECT_NE(exists.error().message.find("--replace"), std::string::npos);
  o.replace = true;
  ASSERT_TRUE(add_identity(o));
  EXPECT_NE(slurp(*out + "/cert.pem"), cert_before) << "--replace re-issues";
}

TEST(IdentityStore, BadRequestsAreRefusedWithWhatIsAllowed) {
  ScratchDir d;
  const std::string dir = d.path() + "/auth";
  const auto no_ca = add_identity({dir, "x", "viewer"});
  ASSERT_FALSE(no_ca);
  EXPECT_NE(no_ca.error().message.find("no CA in"), std::string::npos);
  ASSERT_TRUE(init_authority({dir}));
  const auto role = add_identity({dir, "x", "root"});
  ASSERT_FALSE(role);
  EXPECT_NE(role.error().message.find("roles: bridge, simulator"), std::string::npos);
  for (const char* name : {"", "../x", "a/b", ".."}) EXPECT_FALSE(add_identity({dir, name, "viewer"})) << name;
}

TEST(IdentityStore, ADirectoryThatWasTamperedWithSaysWhichFileAndWhy) {
  ScratchDir d;
  const std::string dir = d.path() + "/auth";
  ASSERT_TRUE(init_authority({dir}));
  auto a = add_identity({dir, "a", "viewer"});
  auto b = add_identity({dir, "b", "gateway"});
  ASSERT_TRUE(a && b);
  // b's permissions in a's directory: signed by the CA, but for another subject.
  fs::copy_file(*b + "/permissions.p7s", *a + "/permissions.p7s", fs::copy_options::overwrite_existing);
  auto swapped = load_identity(*a, std::time(nullptr));
  ASSERT_FALSE(swapped);
  EXPECT_NE(swapped.error().message.find("grants another subject"), std::string::npos) << swapped.error().message;
  // A key that is not the certificate's.
  fs::copy_file(*b + "/key.pem", *a + "/key.pem", fs::copy_options::overwrite_existing);
  auto key = load_identity(*a, std::time(nullptr));
  ASSERT_FALSE(key);
  EXPECT_NE(key.error().message.find("key.pem: the key is not the certificate's"), std::string::npos);
  // A missing file, and no directory at all.
  fs::remove(*b + "/governance.p7s");
  auto missing = load_identity(*b, std::time(nullptr));
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("governance.p7s"), std::string::npos) << missing.error().message;
  EXPECT_FALSE(load_identity(d.path() + "/nowhere", std::time(nullptr)));
}

}  // namespace
}  // namespace earmag::security

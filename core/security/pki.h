// The public-key pieces of DDS Security, made with OpenSSL's libcrypto: a
// certificate authority, identity certificates it issues, and S/MIME
// signatures over the governance and permissions documents. Also the checks
// a participant's files must pass before Fast DDS sees them, so that an
// expired or foreign identity fails with a sentence rather than a refused
// handshake somewhere in Fast DDS's log.
//
// Keys are ECDSA P-256 (what Fast DDS's PKI-DH accepts besides RSA 2048, and
// fast to handshake); certificates X.509 v3 signed with SHA-256; everything
// is PEM text. Inputs and outputs are strings: identity_store.h owns files.
#pragma once

#include "util/result.h"

#include <ctime>
#include <string>

namespace earmag::security {

struct KeyAndCertificate {
  std::string key_pem;          // the private key, unencrypted PKCS#8: keep it 0600
  std::string certificate_pem;
};

// Validity of a certificate: from not_before for days days.
struct Validity {
  std::time_t not_before = 0;
  int days = 365;
};

// A self-signed CA certificate "CN=<common_name>,O=earmag" that may sign certificates and documents.
Result<KeyAndCertificate> make_certificate_authority(const std::string& common_name, const Validity& validity);

// A participant's certificate "CN=<common_name>,O=earmag", signed by the CA.
Result<KeyAndCertificate> issue_identity(const KeyAndCertificate& ca, const std::string& common_name,
                                         const Validity& validity);

// The document signed by the CA as S/MIME (detached, text), as `openssl smime -sign -text` makes it.
Result<std::string> sign_document(const KeyAndCertificate& ca, const std::string& text);

// What a certificate says about itself.
struct CertificateInfo {
  std::string subject;     // as DDS Security permissions name it: "CN=gw1,O=earmag"
  std::string not_before;  // UTC, "YYYY-MM-DDTHH:MM:SS"
  std::string not_after;
};
Result<CertificateInfo> certificate_info(const std::string& certificate_pem);

// Checks, each an error that says what is wrong:
// the certificate was issued by this CA and is valid at `at`;
Status verify_certificate(const std::string& ca_pem, const std::string& certificate_pem, std::time_t at);
// the key is the certificate's;
Status verify_key_pair(const std::string& certificate_pem, const std::string& key_pem);
// the S/MIME document was signed by this CA; its text in *text.
Status verify_document(const std::string& ca_pem, const std::string& smime, std::string* text);

// "YYYY-MM-DDTHH:MM:SS" of a UTC time.
std::string iso_utc(std::time_t t);

}  // namespace earmag::security

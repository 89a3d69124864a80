#include "security/pki.h"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/rand.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <memory>

namespace earmag::security {

namespace {

template <typename T, void (*F)(T*)>
struct Deleter {
  void operator()(T* p) const { F(p); }
};
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Store = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;
using StoreCtx = std::unique_ptr<X509_STORE_CTX, Deleter<X509_STORE_CTX, X509_STORE_CTX_free>>;
using Pkcs7 = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;

// The newest OpenSSL error as text, cleared.
std::string openssl_error() {
  const unsigned long e = ERR_get_error();
  ERR_clear_error();
  if (e == 0) return "unknown OpenSSL error";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof buf);
  return buf;
}

Error ssl_error(const std::string& what) { return make_error(what + ": " + openssl_error()); }

Bio memory_of(const std::string& s) { return Bio(BIO_new_mem_buf(s.data(), static_cast<int>(s.size()))); }

std::string text_of(BIO* b) {
  char* data = nullptr;
  const long n = BIO_get_mem_data(b, &data);
  return n > 0 ? std::string(data, static_cast<size_t>(n)) : std::string();
}

Result<Cert> read_certificate(const std::string& pem) {
  Bio b = memory_of(pem);
  Cert c(PEM_read_bio_X509(b.get(), nullptr, nullptr, nullptr));
  if (!c) return ssl_error("not a PEM certificate");
  return c;
}

Result<Key> read_key(const std::string& pem) {
  Bio b = memory_of(pem);
  Key k(PEM_read_bio_PrivateKey(b.get(), nullptr, nullptr, nullptr));
  if (!k) return ssl_error("not a PEM private key");
  return k;
}

std::string asn1_time_iso(const ASN1_TIME* t) {
  struct tm tm {};
  if (ASN1_TIME_to_tm(t, &tm) != 1) return "?";
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

Status add_extension(X509* cert, X509* issuer, int nid, const char* value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
  if (ext == nullptr) return ssl_error(std::string("cannot make the extension ") + value);
  const int ok = X509_add_ext(cert, ext, -1);
  X509_EXTENSION_free(ext);
  if (ok != 1) return ssl_error("cannot add a certificate extension");
  return Status::Ok();
}

// A certificate for a fresh P-256 key, signed by signer_key (itself when issuer is null).
Result<KeyAndCertificate> make_certificate(const std::string& common_name, const Validity& validity, bool is_ca,
                                           X509* issuer, EVP_PKEY* issuer_key) {
  Key key(EVP_EC_gen("P-256"));
  if (!key) return ssl_error("cannot make an EC P-256 key");
  Cert cert(X509_new());
  if (!cert || X509_set_version(cert.get(), 2) != 1) return ssl_error("cannot make a certificate");
  uint64_t serial = 0;
  if (RAND_bytes(reinterpret_cast<unsigned char*>(&serial), sizeof serial) != 1) return ssl_error("no randomness");
  ASN1_INTEGER_set_uint64(X509_get_serialNumber(cert.get()), serial >> 1);  // positive
  std::time_t start = validity.not_before;
  if (X509_time_adj_ex(X509_getm_notBefore(cert.get()), 0, 0, &start) == nullptr ||
      X509_time_adj_ex(X509_getm_notAfter(cert.get()), validity.days, 0, &start) == nullptr)
    return ssl_error("cannot set the validity");
  X509_NAME* name = X509_get_subject_name(cert.get());
  const auto* cn = reinterpret_cast<const unsigned char*>(common_name.c_str());
  if (X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8, cn, -1, -1, 0) != 1 ||
      X509_NAME_add_entry_by_txt(name, "O", MBSTRING_ASC, reinterpret_cast<const unsigned char*>("earmag"), -1,
                                 -1, 0) != 1)
    return ssl_error("cannot set the subject");
  X509* signer = issuer != nullptr ? issuer : cert.get();
  if (X509_set_issuer_name(cert.get(), X509_get_subject_name(signer)) != 1 ||
      X509_set_pubkey(cert.get(), key.get()) != 1)
    return ssl_error("cannot set the issuer or key");
  const char* constraints = is_ca ? "critical,CA:TRUE" : "critical,CA:FALSE";
  const char* usage = is_ca ? "critical,keyCertSign,cRLSign,digitalSignature" : "critical,digitalSignature,keyAgreement";
  for (auto [nid, value] : {std::pair{NID_basic_constraints, constraints}, std::pair{NID_key_usage, usage},
                            std::pair{NID_subject_key_identifier, "hash"}}) {
    if (auto s = add_extension(cert.get(), signer, nid, value); !s) return s.error();
  }
  if (X509_sign(cert.get(), issuer_key != nullptr ? issuer_key : key.get(), EVP_sha256()) == 0)
    return ssl_error("cannot sign the certificate");

  Bio key_out(BIO_new(BIO_s_mem()));
  Bio cert_out(BIO_new(BIO_s_mem()));
  if (PEM_write_bio_PrivateKey(key_out.get(), key.get(), nullptr, nullptr, 0, nullptr, nullptr) != 1 ||
      PEM_write_bio_X509(cert_out.get(), cert.get()) != 1)
    return ssl_error("cannot write PEM");
  return KeyAndCertificate{text_of(key_out.get()), text_of(cert_out.get())};
}

Result<Store> store_of(const std::string& ca_pem) {
  auto ca = read_certificate(ca_pem);
  if (!ca) return make_error("the CA certificate is " + ca.error().message);
  Store store(X509_STORE_new());
  if (!store || X509_STORE_add_cert(store.get(), ca->get()) != 1) return ssl_error("cannot load the CA");
  return store;
}

}  // namespace

std::string iso_utc(std::time_t t) {
  struct tm tm {};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

Result<KeyAndCertificate> make_certificate_authority(const std::string& common_name, const Validity& validity) {
  return make_certificate(common_name, validity, true, nullptr, nullptr);
}

Result<KeyAndCertificate> issue_identity(const KeyAndCertificate& ca, const std::string& common_name,
                                         const Validity& validity) {
  auto ca_cert = read_certificate(ca.certificate_pem);
  if (!ca_cert) return make_error("the CA certificate is " + ca_cert.error().message);
  auto ca_key = read_key(ca.key_pem);
  if (!ca_key) return make_error("the CA key is " + ca_key.error().message);
  return make_certificate(common_name, validity, false, ca_cert->get(), ca_key->get());
}

Result<std::string> sign_document(const KeyAndCertificate& ca, const std::string& text) {
  auto cert = read_certificate(ca.certificate_pem);
  if (!cert) return make_error("the CA certificate is " + cert.error().message);
  auto key = read_key(ca.key_pem);
  if (!key) return make_error("the CA key is " + key.error().message);
  const int flags = PKCS7_DETACHED | PKCS7_TEXT;
  Bio in = memory_of(text);
  Pkcs7 p7(PKCS7_sign(cert->get(), key->get(), nullptr, in.get(), flags));
  if (!p7) return ssl_error("cannot sign the document");
  Bio again = memory_of(text);
  Bio out(BIO_new(BIO_s_mem()));
  if (SMIME_write_PKCS7(out.get(), p7.get(), again.get(), flags) != 1) return ssl_error("cannot write S/MIME");
  return text_of(out.get());
}

Result<CertificateInfo> certificate_info(const std::string& certificate_pem) {
  auto cert = read_certificate(certificate_pem);
  if (!cert) return cert.error();
  CertificateInfo info;
  Bio out(BIO_new(BIO_s_mem()));
  // RFC 2253 order is most specific first ("CN=...,O=earmag"), as DDS Security's subject_name.
  X509_NAME_print_ex(out.get(), X509_get_subject_name(cert->get()), 0, XN_FLAG_RFC2253 & ~ASN1_STRFLGS_ESC_MSB);
  info.subject = text_of(out.get());
  info.not_before = asn1_time_iso(X509_get0_notBefore(cert->get()));
  info.not_after = asn1_time_iso(X509_get0_notAfter(cert->get()));
  return info;
}

Status verify_certificate(const std::string& ca_pem, const std::string& certificate_pem, std::time_t at) {
  auto store = store_of(ca_pem);
  if (!store) return store.error();
  auto cert = read_certificate(certificate_pem);
  if (!cert) return make_error("the certificate is " + cert.error().message);
  StoreCtx ctx(X509_STORE_CTX_new());
  if (!ctx || X509_STORE_CTX_init(ctx.get(), store->get(), cert->get(), nullptr) != 1)
    return ssl_error("cannot verify");
  X509_STORE_CTX_set_time(ctx.get(), 0, at);
  if (X509_verify_cert(ctx.get()) == 1) return Status::Ok();
  const int err = X509_STORE_CTX_get_error(ctx.get());
  switch (err) {
    case X509_V_ERR_CERT_HAS_EXPIRED:
      return make_error("the certificate expired on " + asn1_time_iso(X509_get0_notAfter(cert->get())) + " UTC");
    case X509_V_ERR_CERT_NOT_YET_VALID:
      return make_error("the certificate is not valid before " + asn1_time_iso(X509_get0_notBefore(cert->get())) +
                        " UTC");
    case X509_V_ERR_UNABLE_TO_GET_ISSUER_CERT_LOCALLY:
    case X509_V_ERR_UNABLE_TO_GET_ISSUER_CERT:
    case X509_V_ERR_CERT_SIGNATURE_FAILURE:
      return make_error("the certificate was not issued by this CA (another `earmag security init`?)");
    default:
      return make_error(std::string("the certificate does not verify: ") + X509_verify_cert_error_string(err));
  }
}

Status verify_key_pair(const std::string& certificate_pem, const std::string& key_pem) {
  auto cert = read_certificate(certificate_pem);
  if (!cert) return make_error("the certificate is " + cert.error().message);
  auto key = read_key(key_pem);
  if (!key) return make_error("the key is " + key.error().message);
  if (X509_check_private_key(cert->get(), key->get()) != 1) {
    ERR_clear_error();
    return make_error("the key is not the certificate's");
  }
  return Status::Ok();
}

Status verify_document(const std::string& ca_pem, const std::string& smime, std::string* text) {
  auto store = store_of(ca_pem);
  if (!store) return store.error();
  Bio in = memory_of(smime);
  BIO* content = nullptr;
  Pkcs7 p7(SMIME_read_PKCS7(in.get(), &content));
  Bio content_owner(content);
  if (!p7) return ssl_error("not an S/MIME document");
  Bio out(BIO_new(BIO_s_mem()));
  if (PKCS7_verify(p7.get(), nullptr, store->get(), content, out.get(), PKCS7_TEXT) != 1)
    return ssl_error("not signed by this CA");
  if (text != nullptr) *text = text_of(out.get());
  return Status::Ok();
}

}  // namespace earmag::security

// A TLS client for the tests of relayrig_web's TLS mode, on OpenSSL directly (the
// server under test uses Beast's ssl_stream), and a self-signed certificate made at
// test time with the OpenSSL API (an EC P-256 key, CN and subjectAltName
// 127.0.0.1 and localhost, valid for a day). Loopback only; every wait is bounded.
#pragma once

#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "web/socket_client.hpp"

namespace relayrig::web::test {

inline std::string openssl_error() {
  char buf[256];
  ERR_error_string_n(ERR_get_error(), buf, sizeof buf);
  return buf;
}

// Writes a self-signed certificate and its key (PEM) to the two files.
inline void make_self_signed_certificate(const std::string& cert_file, const std::string& key_file) {
  EVP_PKEY* key = EVP_PKEY_Q_keygen(nullptr, nullptr, "EC", "P-256");
  if (!key) throw std::runtime_error("EC key generation failed: " + openssl_error());
  X509* cert = X509_new();
  X509_set_version(cert, 2);
  ASN1_INTEGER_set(X509_get_serialNumber(cert), 1);
  X509_gmtime_adj(X509_getm_notBefore(cert), -60);
  X509_gmtime_adj(X509_getm_notAfter(cert), 24 * 3600);
  X509_set_pubkey(cert, key);
  X509_NAME* name = X509_get_subject_name(cert);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC, reinterpret_cast<const unsigned char*>("127.0.0.1"), -1, -1, 0);
  X509_set_issuer_name(cert, name);
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, cert, cert, nullptr, nullptr, 0);
  X509_EXTENSION* san = X509V3_EXT_conf_nid(nullptr, &ctx, NID_subject_alt_name, "IP:127.0.0.1,DNS:localhost");
  X509_add_ext(cert, san, -1);
  X509_EXTENSION_free(san);
  if (X509_sign(cert, key, EVP_sha256()) == 0) throw std::runtime_error("X509_sign failed: " + openssl_error());
  FILE* c = std::fopen(cert_file.c_str(), "w");
  FILE* k = std::fopen(key_file.c_str(), "w");
  if (!c || !k) throw std::runtime_error("cannot write the certificate files");
  PEM_write_X509(c, cert);
  PEM_write_PrivateKey(k, key, nullptr, nullptr, 0, nullptr, nullptr);
  std::fclose(c);
  std::fclose(k);
  X509_free(cert);
  EVP_PKEY_free(key);
}

// One TLS connection to 127.0.0.1:port that trusts only `ca_file` and checks that
// the certificate names 127.0.0.1.
class tls_client {
 public:
  tls_client(unsigned short port, const std::string& ca_file) : tcp_(port) {
    ctx_ = SSL_CTX_new(TLS_client_method());
    SSL_CTX_set_min_proto_version(ctx_, TLS1_2_VERSION);
    if (SSL_CTX_load_verify_locations(ctx_, ca_file.c_str(), nullptr) != 1)
      throw std::runtime_error("cannot load " + ca_file + ": " + openssl_error());
    SSL_CTX_set_verify(ctx_, SSL_VERIFY_PEER, nullptr);
    ssl_ = SSL_new(ctx_);
    X509_VERIFY_PARAM_set1_ip_asc(SSL_get0_param(ssl_), "127.0.0.1");
    SSL_set_fd(ssl_, tcp_.fd());
    if (SSL_connect(ssl_) != 1) throw std::runtime_error("TLS handshake failed: " + openssl_error());
  }
  ~tls_client() {
    if (ssl_) SSL_free(ssl_);
    if (ctx_) SSL_CTX_free(ctx_);
  }
  tls_client(const tls_client&) = delete;
  tls_client& operator=(const tls_client&) = delete;

  std::string protocol() const { return SSL_get_version(ssl_); }
  void send_all(const std::string& bytes) {
    if (SSL_write(ssl_, bytes.data(), static_cast<int>(bytes.size())) != static_cast<int>(bytes.size()))
      throw std::runtime_error("SSL_write failed");
  }
  // Reads until `marker` is in the buffer (or `count` bytes are), at most `timeout`.
  bool fill_until(const std::string& marker, std::size_t count, std::chrono::milliseconds timeout) {
    if (marker.empty() && count == 0) return true;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while ((marker.empty() || buffer_.find(marker) == std::string::npos) && (count == 0 || buffer_.size() < count)) {
      if (SSL_pending(ssl_) == 0) {
        pollfd p{tcp_.fd(), POLLIN, 0};
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
        if (left <= 0ms || ::poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
      }
      char chunk[16384];
      const int n = SSL_read(ssl_, chunk, sizeof chunk);
      if (n <= 0) return false;
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
    return true;
  }
  // One response (Content-Length framed).
  http_response read_response() {
    if (!fill_until("\r\n\r\n", 0, 5000ms)) throw std::runtime_error("no complete response header over TLS");
    const std::size_t end = buffer_.find("\r\n\r\n");
    const std::string head = buffer_.substr(0, end + 4);
    buffer_.erase(0, end + 4);
    http_response out;
    out.status = std::stoi(head.substr(9, 3));
    for (std::size_t line = head.find("\r\n") + 2; line < end;) {
      const std::size_t next = head.find("\r\n", line);
      const std::string h = head.substr(line, next - line);
      if (const std::size_t colon = h.find(':'); colon != std::string::npos)
        out.headers[lower(h.substr(0, colon))] = h.substr(h.find_first_not_of(' ', colon + 1));
      line = next + 2;
    }
    const std::size_t length = out.headers.count("content-length") ? std::stoul(out.headers["content-length"]) : 0;
    if (!fill_until("", length, 5000ms)) throw std::runtime_error("incomplete response body over TLS");
    out.body = buffer_.substr(0, length);
    buffer_.erase(0, length);
    return out;
  }
  std::string& buffer() { return buffer_; }

 private:
  tcp_client tcp_;
  SSL_CTX* ctx_ = nullptr;
  SSL* ssl_ = nullptr;
  std::string buffer_;
};

}  // namespace relayrig::web::test

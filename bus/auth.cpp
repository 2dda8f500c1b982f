#include "bus/auth.hpp"

#include "secrets/private_file.hpp"

#include <openssl/core_names.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <utility>

namespace relayrig::bus {
namespace {

void put_be(std::uint8_t* p, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) p[i] = static_cast<std::uint8_t>(v & 0xff), v >>= 8;
}
std::uint64_t get_be(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

// The trailer's fields within the last kBusAuthBytes of a message.
constexpr std::size_t kKeyIdAt = 0, kSenderAt = 4, kCounterAt = 12, kMacAt = 20;

std::mutex process_key_mutex;
std::shared_ptr<const bus_key> process_key;

struct refusal_totals {
  std::atomic<std::int64_t> unauthenticated{0}, wrong_key{0}, bad_mac{0}, replayed{0}, stale{0};
};
refusal_totals totals;

}  // namespace

bus_key::bus_key(std::vector<std::uint8_t> bytes, std::string path) : bytes_(std::move(bytes)), path_(std::move(path)) {
  if (bytes_.size() < kMinBusKeyBytes)
    throw bus_key_error("bus key: expected at least " + std::to_string(kMinBusKeyBytes) + " bytes, got " +
                        std::to_string(bytes_.size()));
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(bytes_.data(), bytes_.size(), digest, &n, EVP_sha256(), nullptr) != 1)
    throw bus_key_error("bus key: SHA-256 failed (OpenSSL)");
  id_ = static_cast<std::int32_t>(get_be(digest, 4));
  if (id_ == 0) id_ = 1;  // 0 says "unauthenticated"
}

bus_key::~bus_key() { OPENSSL_cleanse(bytes_.data(), bytes_.size()); }

std::shared_ptr<const bus_key> bus_key::load(const std::string& path) {
  const std::string where = "'" + path + "'";
  std::string s;
  try {
    s = secrets::read_private_file(path);
  } catch (const secrets::private_file_error& e) {
    throw bus_key_error(where + ": " + e.what());
  }
  std::vector<std::uint8_t> bytes;
  bytes.reserve(s.size() / 2 + 1);  // filled in place: no copy of the key is left behind by a reallocation
  // The key's digits and bytes are wiped on every way out.
  struct wipe {
    std::string& text;
    std::vector<std::uint8_t>& bytes;
    ~wipe() { OPENSSL_cleanse(text.data(), text.size()), OPENSSL_cleanse(bytes.data(), bytes.size()); }
  } wiped{s, bytes};
  const std::size_t first = std::min(s.find_first_not_of(" \t\r\n"), s.size());
  const std::size_t end = s.find_last_not_of(" \t\r\n") + 1;  // 0 when all blank
  const std::size_t digits = end > first ? end - first : 0;
  const std::string expected = "expected at least " + std::to_string(2 * kMinBusKeyBytes) +
                               " hex digits (openssl rand -hex " + std::to_string(kMinBusKeyBytes) + ")";
  if (digits % 2 != 0) throw bus_key_error(where + ": " + expected + ", got an odd number (" + std::to_string(digits) + ")");
  const auto hex = [&](std::size_t at) -> int {
    const auto c = static_cast<unsigned char>(s[at]);
    if (!std::isxdigit(c))
      throw bus_key_error(where + ": " + expected + ", got a character that is not a hex digit at offset " +
                          std::to_string(at - first));
    return std::isdigit(c) ? c - '0' : std::tolower(c) - 'a' + 10;
  };
  for (std::size_t i = first; i < first + digits; i += 2) bytes.push_back(static_cast<std::uint8_t>(hex(i) * 16 + hex(i + 1)));
  if (bytes.size() < kMinBusKeyBytes) throw bus_key_error(where + ": " + expected + ", got " + std::to_string(digits));
  return std::make_shared<const bus_key>(bytes, path);
}

std::optional<std::array<std::uint8_t, kBusAuthMacBytes>> bus_auth_mac(const bus_key& key, const char* channel,
                                                                      const void* data, std::size_t size) {
  std::array<std::uint8_t, kBusAuthMacBytes> mac{};
  EVP_MAC* hmac = EVP_MAC_fetch(nullptr, "HMAC", nullptr);
  EVP_MAC_CTX* ctx = hmac ? EVP_MAC_CTX_new(hmac) : nullptr;
  char digest[] = "SHA256";
  const OSSL_PARAM params[] = {OSSL_PARAM_construct_utf8_string(OSSL_MAC_PARAM_DIGEST, digest, 0), OSSL_PARAM_END};
  const unsigned char zero = 0;
  std::size_t n = 0;
  const bool ok = ctx && EVP_MAC_init(ctx, key.bytes().data(), key.bytes().size(), params) == 1 &&
                  EVP_MAC_update(ctx, reinterpret_cast<const unsigned char*>(channel), std::strlen(channel)) == 1 &&
                  EVP_MAC_update(ctx, &zero, 1) == 1 &&
                  EVP_MAC_update(ctx, static_cast<const unsigned char*>(data), size) == 1 &&
                  EVP_MAC_final(ctx, mac.data(), &n, mac.size()) == 1 && n == mac.size();
  EVP_MAC_CTX_free(ctx);
  EVP_MAC_free(hmac);
  if (!ok) return std::nullopt;  // never a usable MAC on failure
  return mac;
}

auth_signer::auth_signer(std::shared_ptr<const bus_key> key) : key_(std::move(key)) {
  while (sender_id_ == 0) {
    std::uint8_t r[8];
    if (RAND_bytes(r, sizeof r) != 1) throw std::runtime_error("bus key: RAND_bytes failed (OpenSSL)");
    sender_id_ = static_cast<std::int64_t>(get_be(r, 8) & 0x7fffffffffffffffULL);
  }
}

bool auth_signer::sign(const char* channel, std::uint8_t* data, std::size_t size, std::int64_t now_utime) {
  if (size < 8 + kBusAuthBytes || last_counter_ == std::numeric_limits<std::int64_t>::max()) return false;
  const std::int64_t counter = std::max(now_utime, last_counter_ + 1);
  std::uint8_t* t = data + size - kBusAuthBytes;
  put_be(t + kKeyIdAt, static_cast<std::uint32_t>(key_->id()), 4);
  put_be(t + kSenderAt, static_cast<std::uint64_t>(sender_id_), 8);
  put_be(t + kCounterAt, static_cast<std::uint64_t>(counter), 8);
  const auto mac = bus_auth_mac(*key_, channel, data, size - kBusAuthMacBytes);
  if (!mac) return false;
  std::memcpy(t + kMacAt, mac->data(), mac->size());
  last_counter_ = counter;
  return true;
}

const char* to_string(auth_verdict v) {
  switch (v) {
    case auth_verdict::ok: return "ok";
    case auth_verdict::unauthenticated: return "unauthenticated";
    case auth_verdict::wrong_key: return "wrong bus key";
    case auth_verdict::bad_mac: return "bad MAC";
    case auth_verdict::replayed: return "replayed";
    case auth_verdict::stale: return "stale";
  }
  return "?";
}

void auth_refusals::count(auth_verdict v) {
  switch (v) {
    case auth_verdict::ok: break;
    case auth_verdict::unauthenticated: ++unauthenticated, ++totals.unauthenticated; break;
    case auth_verdict::wrong_key: ++wrong_key, ++totals.wrong_key; break;
    case auth_verdict::bad_mac: ++bad_mac, ++totals.bad_mac; break;
    case auth_verdict::replayed: ++replayed, ++totals.replayed; break;
    case auth_verdict::stale: ++stale, ++totals.stale; break;
  }
}

std::string auth_refusal_text(const auth_refusals& r) {
  std::string kinds;
  const std::pair<std::int64_t, auth_verdict> counted[] = {{r.unauthenticated, auth_verdict::unauthenticated},
                                                           {r.wrong_key, auth_verdict::wrong_key},
                                                           {r.bad_mac, auth_verdict::bad_mac},
                                                           {r.replayed, auth_verdict::replayed},
                                                           {r.stale, auth_verdict::stale}};
  for (const auto& [n, kind] : counted)
    if (n > 0) kinds += (kinds.empty() ? "" : ", ") + std::to_string(n) + " " + to_string(kind);
  return "bus key refused " + std::to_string(r.total()) + (kinds.empty() ? "" : ": " + kinds);
}

std::string auth_refusals_json(const auth_refusals& r) {
  return "{\"unauthenticated\":" + std::to_string(r.unauthenticated) + ",\"wrong_key\":" + std::to_string(r.wrong_key) +
         ",\"bad_mac\":" + std::to_string(r.bad_mac) + ",\"replayed\":" + std::to_string(r.replayed) +
         ",\"stale\":" + std::to_string(r.stale) + "}";
}

auth_verdict auth_verifier::check(const char* channel, const std::uint8_t* data, std::size_t size,
                                  std::int64_t now_utime) {
  const auth_verdict v = [&] {
    if (size < 8 + kBusAuthBytes) return auth_verdict::unauthenticated;
    const std::uint8_t* t = data + size - kBusAuthBytes;
    const auto key_id = static_cast<std::int32_t>(get_be(t + kKeyIdAt, 4));
    if (key_id == 0) return auth_verdict::unauthenticated;
    if (key_id != key_->id()) return auth_verdict::wrong_key;
    const auto mac = bus_auth_mac(*key_, channel, data, size - kBusAuthMacBytes);
    if (!mac || CRYPTO_memcmp(mac->data(), t + kMacAt, mac->size()) != 0) return auth_verdict::bad_mac;
    // Authentic from here: the sender holds the key. Is it fresh, and new?
    const auto sender_id = static_cast<std::int64_t>(get_be(t + kSenderAt, 8));
    const auto counter = static_cast<std::int64_t>(get_be(t + kCounterAt, 8));
    if (counter <= 0 || sender_id <= 0) return auth_verdict::replayed;  // no signer sends these
    // Compared as differences of int64 that cannot overflow: both are > 0.
    if (counter < now_utime - kBusAuthWindowUs || counter - kBusAuthWindowUs > now_utime) return auth_verdict::stale;
    sender* known = nullptr;
    sender* free_place = nullptr;
    for (auto& s : senders_) {
      if (s.id == sender_id) known = &s;
      else if (!free_place && (s.id == 0 || s.last_counter < now_utime - kBusAuthWindowUs)) free_place = &s;
    }
    if (known) {
      if (counter <= known->last_counter) return auth_verdict::replayed;
      known->last_counter = counter;
      return auth_verdict::ok;
    }
    if (!free_place) return auth_verdict::replayed;
    *free_place = {sender_id, counter};
    return auth_verdict::ok;
  }();
  refusals_.count(v);
  return v;
}

void set_process_bus_key(std::shared_ptr<const bus_key> key) {
  std::lock_guard<std::mutex> lock(process_key_mutex);
  process_key = std::move(key);
}

std::shared_ptr<const bus_key> process_bus_key() {
  std::lock_guard<std::mutex> lock(process_key_mutex);
  return process_key;
}

auth_refusals process_auth_refusals() {
  auth_refusals r;
  r.unauthenticated = totals.unauthenticated.load(), r.wrong_key = totals.wrong_key.load();
  r.bad_mac = totals.bad_mac.load(), r.replayed = totals.replayed.load(), r.stale = totals.stale.load();
  return r;
}

}  // namespace relayrig::bus

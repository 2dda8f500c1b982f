#include "web/tokens.hpp"

#include "secrets/private_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>

#include "web/utc.hpp"

namespace relayrig::web {
namespace {

using json = nlohmann::json;
constexpr const char* kFormat = "relayrig-tokens 1";

std::invalid_argument file_error(const std::string& path, const std::string& what) {
  return std::invalid_argument("tokens file '" + path + "': " + what);
}

std::string hex(const unsigned char* bytes, std::size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  out.reserve(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    out += digits[bytes[i] >> 4];
    out += digits[bytes[i] & 0x0f];
  }
  return out;
}

bool is_hex64(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

std::vector<token_record> parse(const std::string& path, const std::string& text) {
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw file_error(path, "expected a JSON object (made by rig token add)");
  if (j.value("format", "") != kFormat)
    throw file_error(path, std::string("format: expected \"") + kFormat + "\", got " + (j.contains("format") ? j["format"].dump() : "none"));
  if (!j.contains("tokens") || !j["tokens"].is_array()) throw file_error(path, "tokens: expected an array");
  std::vector<token_record> out;
  for (const auto& t : j["tokens"]) {
    const std::string at = "tokens[" + std::to_string(out.size()) + "]";
    if (!t.is_object()) throw file_error(path, at + ": expected an object");
    token_record r;
    r.id = t.value("id", "");
    const auto level = role_of_name(t.value("role", ""));
    if (r.id.empty()) throw file_error(path, at + ".id: expected a token id");
    if (!level) throw file_error(path, at + ".role: expected viewer, operator or admin, got " + t.value("role", "none"));
    r.level = *level;
    r.created_utc = t.value("created_utc", "");
    r.sha256_hex = t.value("sha256", "");
    if (!is_hex64(r.sha256_hex)) throw file_error(path, at + ".sha256: expected 64 lower-case hex digits");
    if (t.contains("revoked_utc") && t["revoked_utc"].is_string()) r.revoked_utc = t["revoked_utc"].get<std::string>();
    out.push_back(std::move(r));
  }
  return out;
}

std::string serialise(const std::vector<token_record>& records) {
  json tokens = json::array();
  for (const auto& r : records)
    tokens.push_back({{"id", r.id},
                      {"role", role_name(r.level)},
                      {"created_utc", r.created_utc},
                      {"sha256", r.sha256_hex},
                      {"revoked_utc", r.revoked_utc.empty() ? json(nullptr) : json(r.revoked_utc)}});
  return json{{"format", kFormat}, {"tokens", tokens}}.dump(2) + "\n";
}

// The file's text, after checking that only its owner may read it (secrets/private_file.hpp).
std::string read_private_file(const std::string& path) {
  try {
    return secrets::read_private_file(path);
  } catch (const secrets::private_file_error& e) {
    throw file_error(path, e.what());
  }
}

// Replaces the file atomically with `text`, mode 0600.
void write_private_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) throw file_error(path, "cannot write '" + tmp + "': " + std::strerror(errno));
  ::fchmod(fd, 0600);  // whatever the umask
  std::size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n <= 0) {
      const int e = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw file_error(path, std::string("cannot write: ") + std::strerror(e));
    }
    written += static_cast<std::size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!synced || ::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw file_error(path, std::string("cannot replace: ") + std::strerror(e));
  }
}

// Holds an exclusive lock on FILE.lock, so that two `rig token` commands on one
// file do not lose each other's change.
class file_lock {
 public:
  explicit file_lock(const std::string& path) {
    fd_ = ::open((path + ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
    if (fd_ < 0) throw file_error(path, "cannot open its lock file '" + path + ".lock': " + std::strerror(errno));
    if (::flock(fd_, LOCK_EX) != 0) {
      ::close(fd_);
      throw file_error(path, std::string("cannot lock: ") + std::strerror(errno));
    }
  }
  ~file_lock() { ::close(fd_); }
  file_lock(const file_lock&) = delete;
  file_lock& operator=(const file_lock&) = delete;

 private:
  int fd_ = -1;
};

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

}  // namespace

std::string utc_text(std::chrono::system_clock::time_point t) {
  const std::time_t s = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

const char* role_name(role r) {
  switch (r) {
    case role::none: return "none";
    case role::viewer: return "viewer";
    case role::operator_: return "operator";
    case role::admin: return "admin";
  }
  return "none";
}

std::optional<role> role_of_name(std::string_view name) {
  if (name == "viewer") return role::viewer;
  if (name == "operator") return role::operator_;
  if (name == "admin") return role::admin;
  return std::nullopt;
}

std::string random_base64url(std::size_t bytes) {
  std::vector<unsigned char> raw(bytes);
  if (RAND_bytes(raw.data(), static_cast<int>(raw.size())) != 1)
    throw std::runtime_error("tokens: OpenSSL's random generator (RAND_bytes) failed");
  std::string b64(4 * ((bytes + 2) / 3) + 1, '\0');
  const int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(b64.data()), raw.data(), static_cast<int>(raw.size()));
  OPENSSL_cleanse(raw.data(), raw.size());
  b64.resize(static_cast<std::size_t>(n));
  // RFC 4648 section 5: '+' → '-', '/' → '_', no padding.
  while (!b64.empty() && b64.back() == '=') b64.pop_back();
  for (char& c : b64) c = c == '+' ? '-' : c == '/' ? '_' : c;
  return b64;
}

std::string sha256_hex(std::string_view text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(text.data(), text.size(), digest, &n, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("tokens: OpenSSL's SHA-256 (EVP_Digest) failed");
  return hex(digest, n);
}

bool equal_in_constant_time(std::string_view a, std::string_view b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

std::vector<token_record> read_tokens_file(const std::string& path) { return parse(path, read_private_file(path)); }

added_token add_token(const std::string& path, role level) {
  if (level == role::none) throw std::invalid_argument("--role: expected viewer, operator or admin, got none");
  file_lock lock(path);
  std::vector<token_record> records = file_exists(path) ? read_tokens_file(path) : std::vector<token_record>{};
  added_token out;
  for (bool unique = false; !unique;) {  // 2^32 ids: a collision is rare, and retried
    unsigned char id[4];
    if (RAND_bytes(id, sizeof id) != 1) throw std::runtime_error("tokens: OpenSSL's random generator failed");
    out.id = "t-" + hex(id, sizeof id);
    unique = true;
    for (const auto& r : records) unique = unique && r.id != out.id;
  }
  out.token = random_base64url(32);
  records.push_back({out.id, level, utc_text(), sha256_hex(out.token), ""});
  write_private_file(path, serialise(records));
  return out;
}

bool revoke_token(const std::string& path, const std::string& id) {
  file_lock lock(path);
  std::vector<token_record> records = read_tokens_file(path);
  bool found = false;
  for (auto& r : records) {
    if (r.id != id) continue;
    found = true;
    if (r.revoked_utc.empty()) r.revoked_utc = utc_text();
  }
  if (found) write_private_file(path, serialise(records));
  return found;
}

token_store::token_store(std::string path) : path_(std::move(path)) {
  std::lock_guard lock(mutex_);
  records_ = read_tokens_file(path_);  // throws: a server does not start on a bad file
  struct stat st {};
  if (::stat(path_.c_str(), &st) == 0) {
    mtime_ns_ = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    size_ = st.st_size;
    inode_ = static_cast<std::int64_t>(st.st_ino);
  }
  checked_ = std::chrono::steady_clock::now();
}

void token_store::refresh() {
  const auto now = std::chrono::steady_clock::now();
  if (now - checked_ < std::chrono::milliseconds(500)) return;
  checked_ = now;
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0) {
    records_.clear();  // fail closed: a tokens file that went away signs nobody in
    mtime_ns_ = size_ = inode_ = 0;
    return;
  }
  const std::int64_t mtime = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  if (mtime == mtime_ns_ && st.st_size == size_ && static_cast<std::int64_t>(st.st_ino) == inode_) return;
  try {
    records_ = read_tokens_file(path_);
  } catch (const std::invalid_argument&) {
    records_.clear();  // fail closed, as above (a file made readable by others, say)
  }
  mtime_ns_ = mtime;
  size_ = st.st_size;
  inode_ = static_cast<std::int64_t>(st.st_ino);
}

std::optional<token_record> token_store::verify(std::string_view token) {
  const std::string digest = sha256_hex(token);
  std::lock_guard lock(mutex_);
  refresh();
  std::optional<token_record> found;
  for (const auto& r : records_) {  // every record compared: the time does not tell which matched
    const bool match = equal_in_constant_time(digest, r.sha256_hex);
    if (match && r.revoked_utc.empty() && !found) found = r;
  }
  return found;
}

bool token_store::valid(const std::string& id) {
  std::lock_guard lock(mutex_);
  refresh();
  for (const auto& r : records_)
    if (r.id == id) return r.revoked_utc.empty();
  return false;
}

}  // namespace relayrig::web

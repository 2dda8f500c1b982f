#pragma once
// Bus authentication (contract 6; docs/security.md, "The bus"): with a bus key,
// the messages that can move a drive or decide a design — ctrl_command_t,
// scenario_t, test_record_t — carry a bus_auth_t trailer, an HMAC-SHA256 under
// the key over the channel name and the encoded message, and a counter that
// only grows, so that a forged, altered or replayed message is refused and
// counted. The real-time channels (sensors, actuation) stay unauthenticated for
// latency; network isolation protects them.
//
// The trailer is the message's last field, so it is the last kBusAuthBytes of
// the encoding: signing and checking work on the encoded bytes, never on a
// decoded copy. Both run on the threads that publish and receive the bus's own
// port (the controller's housekeeping thread signs the record its real-time
// thread encoded), not in a real-time step.
#include <array>
#include <optional>
#include <atomic>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "relayrig/bus_auth_t.hpp"

namespace relayrig::bus {

// key_id (4), sender_id (8), counter (8), hmac (32): the encoded bus_auth_t.
inline constexpr std::size_t kBusAuthBytes = 52;
inline constexpr std::size_t kBusAuthMacBytes = 32;
// A key file holds at least this many bytes of key (256 bits), as hex.
inline constexpr std::size_t kMinBusKeyBytes = 32;
// [us] The window of freshness: a message whose counter (its sender's clock at
// signing) is further than this from the receiver's clock is refused as stale
// (or, ahead, as from a clock that is off); clocks of a rig's hosts must agree
// to well within it (NTP). A replay is refused by the counter alone (not
// greater than the sender's last); the window bounds what a receiver that has
// just started, and so knows no sender yet, can be made to take again.
inline constexpr std::int64_t kBusAuthWindowUs = 10'000'000;
// Senders a receiver remembers. A new sender takes a free place or one whose
// last counter is older than the window (its messages are stale by then, so
// forgetting it lets no replay in); when every place holds a fresh sender the
// new one is refused (counted as replayed) until one ages.
inline constexpr std::size_t kBusAuthSenders = 64;

// The message types that carry the trailer.
template <class Msg>
concept authenticated_message = requires(Msg m) {
  { m.auth } -> std::same_as<bus_auth_t&>;
};

// A key file that cannot be used: the message names the flag, the file and why.
struct bus_key_error : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// The bus key of a rig: the same file on every process (docs/security.md).
class bus_key {
 public:
  // Reads `path`: hex digits (at least 2 x kMinBusKeyBytes; whitespace around
  // them ignored), in a regular file that neither group nor others may read or
  // write (chmod 600). Throws bus_key_error naming the path and what was
  // expected, e.g. "'/etc/rig.key' is readable or writable by group or others
  // (mode 0644): expected mode 0600 (chmod 600 '/etc/rig.key')"; the flag's
  // name is the caller's to add (cli/bus_key_flag.hpp).
  static std::shared_ptr<const bus_key> load(const std::string& path);
  // A key from bytes, for tests (at least kMinBusKeyBytes; throws bus_key_error).
  explicit bus_key(std::vector<std::uint8_t> bytes, std::string path = {});
  ~bus_key();
  bus_key(const bus_key&) = delete;
  bus_key& operator=(const bus_key&) = delete;

  std::int32_t id() const { return id_; }        // bus_auth_t.key_id
  const std::string& path() const { return path_; }  // the file it came from ("" from bytes)
  const std::vector<std::uint8_t>& bytes() const { return bytes_; }

 private:
  std::vector<std::uint8_t> bytes_;
  std::int32_t id_ = 0;
  std::string path_;
};

// HMAC-SHA256 under `key` of `channel`, one 0 byte, and `size` bytes of `data`;
// nullopt when OpenSSL fails to compute it (then nothing is signed, nothing accepted).
std::optional<std::array<std::uint8_t, kBusAuthMacBytes>> bus_auth_mac(const bus_key& key, const char* channel,
                                                                      const void* data, std::size_t size);

// Signs encoded messages of one sender. Not for concurrent use (one per bus).
class auth_signer {
 public:
  explicit auth_signer(std::shared_ptr<const bus_key> key);  // draws sender_id with RAND_bytes
  // Writes key_id, sender_id, the next counter — max(now_utime, last + 1) — and
  // the HMAC into the last kBusAuthBytes of the encoded message `data` (`size`
  // bytes, the whole message) for `channel`. False, and nothing written, when
  // the message is shorter than a trailer or the counter cannot grow (it stands
  // at INT64_MAX: a counter never wraps).
  bool sign(const char* channel, std::uint8_t* data, std::size_t size, std::int64_t now_utime);
  std::int64_t sender_id() const { return sender_id_; }
  std::int64_t last_counter() const { return last_counter_; }
  // For tests: the next counter starts after `counter`.
  void set_last_counter(std::int64_t counter) { last_counter_ = counter; }

 private:
  std::shared_ptr<const bus_key> key_;
  std::int64_t sender_id_ = 0;
  std::int64_t last_counter_ = 0;
};

// Why a receiver with a key refused a message.
enum class auth_verdict {
  ok,
  unauthenticated,  // no trailer (key_id 0): a sender without --bus-key, or a forger without the key
  wrong_key,        // key_id of another key
  bad_mac,          // the HMAC does not match: forged or altered
  replayed,         // counter not greater than the sender's last, or no room for a new sender
  stale,            // counter outside kBusAuthWindowUs of the receiver's clock
};
const char* to_string(auth_verdict v);

// What receivers refused, by kind.
struct auth_refusals {
  std::int64_t unauthenticated = 0;
  std::int64_t wrong_key = 0;
  std::int64_t bad_mac = 0;
  std::int64_t replayed = 0;
  std::int64_t stale = 0;
  std::int64_t total() const { return unauthenticated + wrong_key + bad_mac + replayed + stale; }
  void count(auth_verdict v);
};
// "bus key refused 3: 1 unauthenticated, 2 bad MAC" (the kinds counted), for logs and heartbeats.
std::string auth_refusal_text(const auth_refusals& r);
// {"unauthenticated":1,"wrong_key":0,"bad_mac":2,"replayed":0,"stale":0}, for a command's JSON output.
std::string auth_refusals_json(const auth_refusals& r);

// Checks encoded messages for one receiver (a subscription): the MAC in
// constant time (CRYPTO_memcmp), then freshness and the counter per sender.
// Not for concurrent use, nor real-time safe (OpenSSL allocates for each MAC):
// it runs where the bus's own port is received, never in a real-time step.
class auth_verifier {
 public:
  explicit auth_verifier(std::shared_ptr<const bus_key> key) : key_(std::move(key)) {}
  // Only a message that is ok updates the sender's last counter.
  auth_verdict check(const char* channel, const std::uint8_t* data, std::size_t size, std::int64_t now_utime);
  const auth_refusals& refusals() const { return refusals_; }

 private:
  struct sender {
    std::int64_t id = 0;  // 0: a free place
    std::int64_t last_counter = 0;
  };
  std::shared_ptr<const bus_key> key_;
  std::array<sender, kBusAuthSenders> senders_{};
  auth_refusals refusals_{};
};

// The bus key of this process, set once at start-up from --bus-key before any
// bus is opened (cli flag parsing), then read by every lcm_bus this process
// opens; null: no key (messages go out unauthenticated, and are accepted so).
void set_process_bus_key(std::shared_ptr<const bus_key> key);
std::shared_ptr<const bus_key> process_bus_key();

// Refusals of every receiver of this process since it started, for a command's
// output ("bus_auth" in rig tune's JSON) and logs. Counted by auth_verifier.
auth_refusals process_auth_refusals();

}  // namespace relayrig::bus

// Bus authentication (bus/auth.hpp, contract 6): the HMAC over channel and
// message, the counter's replay and freshness rules, the key file's checks,
// and what a subscription does with a key (memq://, one process; the rig's
// processes over the real bus are tests/rig/test_bus_auth_over_bus.cpp).
#include <gtest/gtest.h>
#include <openssl/hmac.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "bus/auth.hpp"
#include "bus/codec.hpp"
#include "bus/lcm_bus.hpp"
#include "relayrig/ctrl_command_t.hpp"
#include "relayrig/heartbeat_t.hpp"
#include "relayrig/test_record_t.hpp"

namespace relayrig::bus {
namespace {

constexpr std::int64_t kNow = 1'800'000'000'000'000;  // [us] a wall-clock time (2027)
const char* const kChannel = "RIG.auth.CTRL_CMD";

std::shared_ptr<const bus_key> key_of(std::uint8_t fill) {
  return std::make_shared<const bus_key>(std::vector<std::uint8_t>(32, fill));
}

// A relay command, encoded with an all-zero trailer.
std::vector<std::uint8_t> relay_command() {
  ctrl_command_t c{};
  c.request_id = 7;
  c.mode = ctrl_command_t::MODE_RELAY;
  c.relay_amplitude = 50.0;
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(c.getEncodedSize()));
  EXPECT_EQ(c.encode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  return bytes;
}

std::vector<std::uint8_t> signed_command(auth_signer& signer, std::int64_t now = kNow, const char* channel = kChannel) {
  auto bytes = relay_command();
  EXPECT_TRUE(signer.sign(channel, bytes.data(), bytes.size(), now));
  return bytes;
}

TEST(BusAuth, TheTrailerIsTheLast52BytesOfEveryAuthenticatedType) {
  // The signer writes into the last kBusAuthBytes: that must be where bus_auth_t is encoded.
  ctrl_command_t c{};
  c.auth.key_id = 0x01020304;
  c.auth.counter = 0x1112131415161718;
  c.auth.hmac[31] = 0x55;
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(c.getEncodedSize()));
  c.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  const std::uint8_t* t = bytes.data() + bytes.size() - kBusAuthBytes;
  EXPECT_EQ(t[0], 0x01);
  EXPECT_EQ(t[3], 0x04);
  EXPECT_EQ(t[12], 0x11);
  EXPECT_EQ(t[19], 0x18);
  EXPECT_EQ(t[51], 0x55);
  EXPECT_EQ(bus_auth_t{}.getEncodedSize() - 8, static_cast<int>(kBusAuthBytes));  // nested: no fingerprint of its own
}

TEST(BusAuth, TheMacIsHmacSha256OfTheChannelAZeroByteAndTheMessage) {
  const auto key = key_of(0xaa);
  const std::string payload = "message bytes";
  std::string input = std::string(kChannel) + '\0' + payload;
  unsigned char expected[32];
  unsigned int n = 0;
  HMAC(EVP_sha256(), key->bytes().data(), static_cast<int>(key->bytes().size()),
       reinterpret_cast<const unsigned char*>(input.data()), input.size(), expected, &n);
  ASSERT_EQ(n, 32u);
  const auto mac = bus_auth_mac(*key, kChannel, payload.data(), payload.size());
  ASSERT_TRUE(mac);
  EXPECT_EQ(std::vector<std::uint8_t>(mac->begin(), mac->end()), std::vector<std::uint8_t>(expected, expected + 32));
}

TEST(BusAuth, ASignedCommandIsAcceptedAndStillDecodes) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  const auto bytes = signed_command(signer);
  EXPECT_EQ(verifier.check(kChannel, bytes.data(), bytes.size(), kNow), auth_verdict::ok);
  ctrl_command_t c{};
  ASSERT_EQ(decode(bytes.data(), bytes.size(), c), decode_status::ok);
  EXPECT_EQ(c.relay_amplitude, 50.0);
  EXPECT_EQ(c.auth.key_id, key_of(1)->id());
  EXPECT_EQ(c.auth.sender_id, signer.sender_id());
  EXPECT_EQ(c.auth.counter, kNow);
  EXPECT_EQ(verifier.refusals().total(), 0);
}

TEST(BusAuth, AnUnauthenticatedCommandIsRefusedAndCounted) {
  auth_verifier verifier(key_of(1));
  const auto bytes = relay_command();
  EXPECT_EQ(verifier.check(kChannel, bytes.data(), bytes.size(), kNow), auth_verdict::unauthenticated);
  EXPECT_EQ(verifier.refusals().unauthenticated, 1);
}

TEST(BusAuth, AForgedMacAnAlteredPayloadAndAnotherChannelAreRefused) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  // A forger who copies a genuine trailer onto its own command (the key id is public).
  auto forged = relay_command();
  const auto genuine = signed_command(signer);
  std::copy(genuine.end() - kBusAuthBytes, genuine.end(), forged.end() - kBusAuthBytes);
  forged[30] ^= 0x01;  // in the command's gains: another command under the genuine MAC
  EXPECT_EQ(verifier.check(kChannel, forged.data(), forged.size(), kNow), auth_verdict::bad_mac);
  auto bad_mac = signed_command(signer, kNow + 1);
  bad_mac.back() ^= 0x80;
  EXPECT_EQ(verifier.check(kChannel, bad_mac.data(), bad_mac.size(), kNow), auth_verdict::bad_mac);
  // A counter raised by the forger is covered by the MAC too.
  auto raised = signed_command(signer, kNow + 2);
  raised[raised.size() - kBusAuthBytes + 19] ^= 0x01;
  EXPECT_EQ(verifier.check(kChannel, raised.data(), raised.size(), kNow), auth_verdict::bad_mac);
  // Signed for another rig's channel: refused on this one.
  const auto other = signed_command(signer, kNow + 3, "RIG.other.CTRL_CMD");
  EXPECT_EQ(verifier.check(kChannel, other.data(), other.size(), kNow), auth_verdict::bad_mac);
  EXPECT_EQ(verifier.refusals().bad_mac, 4);
  // None of them moved the sender's counter: its next genuine message is taken.
  const auto next = signed_command(signer, kNow + 4);
  EXPECT_EQ(verifier.check(kChannel, next.data(), next.size(), kNow), auth_verdict::ok);
}

TEST(BusAuth, AMessageUnderAnotherKeyIsRefusedAsWrongKey) {
  auth_signer signer(key_of(2));
  auth_verifier verifier(key_of(1));
  ASSERT_NE(key_of(1)->id(), key_of(2)->id());
  const auto bytes = signed_command(signer);
  EXPECT_EQ(verifier.check(kChannel, bytes.data(), bytes.size(), kNow), auth_verdict::wrong_key);
  EXPECT_EQ(verifier.refusals().wrong_key, 1);
}

TEST(BusAuth, AReplayAndAnOlderMessageOfTheSameSenderAreRefused) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  const auto first = signed_command(signer, kNow);
  const auto second = signed_command(signer, kNow + 100);
  EXPECT_EQ(verifier.check(kChannel, second.data(), second.size(), kNow), auth_verdict::ok);
  EXPECT_EQ(verifier.check(kChannel, second.data(), second.size(), kNow), auth_verdict::replayed);
  // Reordered on the way (or held back by an attacker): older than the last, refused.
  EXPECT_EQ(verifier.check(kChannel, first.data(), first.size(), kNow), auth_verdict::replayed);
  EXPECT_EQ(verifier.refusals().replayed, 2);
}

TEST(BusAuth, TheCounterGrowsWhenTheClockStandsStillOrStepsBack) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  for (std::int64_t now : {kNow, kNow, kNow - 5'000'000}) {
    const auto bytes = signed_command(signer, now);
    EXPECT_EQ(verifier.check(kChannel, bytes.data(), bytes.size(), kNow), auth_verdict::ok) << now;
  }
  EXPECT_EQ(signer.last_counter(), kNow + 2);
}

TEST(BusAuth, MessagesOutsideTheWindowAreStale) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  const auto old = signed_command(signer, kNow - kBusAuthWindowUs - 1);
  EXPECT_EQ(verifier.check(kChannel, old.data(), old.size(), kNow), auth_verdict::stale);
  auth_signer ahead_signer(key_of(1));
  const auto ahead = signed_command(ahead_signer, kNow + kBusAuthWindowUs + 1);
  EXPECT_EQ(verifier.check(kChannel, ahead.data(), ahead.size(), kNow), auth_verdict::stale);
  EXPECT_EQ(verifier.refusals().stale, 2);
  // At the window's edges a message is still fresh.
  auth_signer edge(key_of(1));
  const auto at_edge = signed_command(edge, kNow - kBusAuthWindowUs);
  EXPECT_EQ(verifier.check(kChannel, at_edge.data(), at_edge.size(), kNow), auth_verdict::ok);
}

TEST(BusAuth, AReceiverThatRestartedTakesAReplayOnlyWithinTheWindow) {
  // The documented limit: a receiver that knows no sender yet cannot tell a
  // replay from the first message; the window bounds how old it may be.
  auth_signer signer(key_of(1));
  const auto captured = signed_command(signer, kNow);
  auth_verifier restarted(key_of(1));
  EXPECT_EQ(restarted.check(kChannel, captured.data(), captured.size(), kNow + kBusAuthWindowUs + 1),
            auth_verdict::stale);
  auth_verifier restarted_soon(key_of(1));
  EXPECT_EQ(restarted_soon.check(kChannel, captured.data(), captured.size(), kNow + 1), auth_verdict::ok);
}

TEST(BusAuth, TheCounterNeverWraps) {
  auth_signer signer(key_of(1));
  auth_verifier verifier(key_of(1));
  signer.set_last_counter(std::numeric_limits<std::int64_t>::max());
  auto bytes = relay_command();
  const auto before = bytes;
  EXPECT_FALSE(signer.sign(kChannel, bytes.data(), bytes.size(), kNow));
  EXPECT_EQ(bytes, before);  // nothing written: it goes out unsigned, or not at all
  // A key holder's message whose counter wrapped to a negative value, MAC and all, is refused.
  bytes[bytes.size() - kBusAuthBytes + 12] = 0x80;  // counter = INT64_MIN
  const auto key = key_of(1);
  std::uint8_t* t = bytes.data() + bytes.size() - kBusAuthBytes;
  for (int i = 0; i < 4; ++i) t[i] = static_cast<std::uint8_t>(static_cast<std::uint32_t>(key->id()) >> (24 - 8 * i));
  t[11] = 1;  // sender_id 1
  const auto mac = bus_auth_mac(*key, kChannel, bytes.data(), bytes.size() - kBusAuthMacBytes);
  ASSERT_TRUE(mac);
  std::copy(mac->begin(), mac->end(), bytes.end() - kBusAuthMacBytes);
  EXPECT_EQ(verifier.check(kChannel, bytes.data(), bytes.size(), kNow), auth_verdict::replayed);
}

TEST(BusAuth, AFullSenderTableRefusesNewSendersUntilOneIsStale) {
  auth_verifier verifier(key_of(1));
  for (std::size_t i = 0; i < kBusAuthSenders; ++i) {
    auth_signer s(key_of(1));
    const auto b = signed_command(s, kNow);
    ASSERT_EQ(verifier.check(kChannel, b.data(), b.size(), kNow), auth_verdict::ok) << i;
  }
  auth_signer late(key_of(1));
  const auto refused = signed_command(late, kNow + 1);
  EXPECT_EQ(verifier.check(kChannel, refused.data(), refused.size(), kNow), auth_verdict::replayed);
  // Once the others' last messages are older than the window, forgetting one lets no replay in.
  const std::int64_t later = kNow + kBusAuthWindowUs + 10;
  const auto taken = signed_command(late, later);
  EXPECT_EQ(verifier.check(kChannel, taken.data(), taken.size(), later), auth_verdict::ok);
}

class BusKeyFile : public ::testing::Test {
 protected:
  std::filesystem::path dir = std::filesystem::temp_directory_path() / ("bus-key-" + std::to_string(getpid()));
  void SetUp() override { std::filesystem::create_directories(dir); }
  void TearDown() override { std::filesystem::remove_all(dir); }
  std::string write(const std::string& name, const std::string& text, mode_t mode) {
    const auto p = (dir / name).string();
    std::ofstream(p) << text;
    chmod(p.c_str(), mode);
    return p;
  }
  static std::string refusal(const std::string& path) {
    try {
      bus_key::load(path);
    } catch (const bus_key_error& e) {
      return e.what();
    }
    return "";
  }
};

TEST_F(BusKeyFile, AGoodFileGivesTheSameKeyIdEveryTime) {
  const std::string hex(64, 'a');
  const auto a = bus_key::load(write("a.key", hex + "\n", 0600));
  const auto b = bus_key::load(write("b.key", "  " + hex, 0400));
  EXPECT_EQ(a->id(), b->id());
  EXPECT_NE(a->id(), 0);
  EXPECT_EQ(a->bytes(), std::vector<std::uint8_t>(32, 0xaa));
  EXPECT_EQ(a->path(), (dir / "a.key").string());
}

TEST_F(BusKeyFile, BadFilesAreRefusedNamingTheFileAndWhy) {
  const std::string hex(64, 'b');
  const auto missing = (dir / "missing.key").string();
  EXPECT_NE(refusal(missing).find("'" + missing + "': cannot read it"), std::string::npos) << refusal(missing);
  const auto world = write("world.key", hex, 0644);
  EXPECT_NE(refusal(world).find("(mode 0644): expected mode 0600"), std::string::npos) << refusal(world);
  const auto group = write("group.key", hex, 0640);
  EXPECT_NE(refusal(group).find("mode 0640"), std::string::npos) << refusal(group);
  const auto short_key = write("short.key", std::string(62, 'c'), 0600);
  EXPECT_NE(refusal(short_key).find("expected at least 64 hex digits"), std::string::npos) << refusal(short_key);
  EXPECT_NE(refusal(short_key).find("got 62"), std::string::npos) << refusal(short_key);
  const auto not_hex = write("text.key", std::string(63, 'd') + "g", 0600);
  EXPECT_NE(refusal(not_hex).find("not a hex digit at offset 63"), std::string::npos) << refusal(not_hex);
  EXPECT_NE(refusal(dir.string()).find("expected a regular file"), std::string::npos) << refusal(dir.string());
  // A FIFO in the key's place is refused, not waited on (the open does not block).
  const auto fifo = (dir / "fifo.key").string();
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(refusal(fifo).find("expected a regular file"), std::string::npos) << refusal(fifo);
  // Another user's key (as ssh, this user's or root's only): root can hand a file to uid 65534.
  if (geteuid() == 0) {
    const auto theirs = write("theirs.key", hex, 0600);
    ASSERT_EQ(chown(theirs.c_str(), 65534, 65534), 0);
    EXPECT_NE(refusal(theirs).find("owned by uid 65534"), std::string::npos) << refusal(theirs);
  }
}

// What a bus with a key does: sign what it publishes, deliver only what is authentic.
TEST(BusAuthOnABus, AKeyedSubscriberTakesSignedMessagesAndCountsTheOthers) {
  lcm_bus keyed_sender("memq://", key_of(1));
  int heard = 0, heartbeats = 0;
  keyed_sender.subscribe<ctrl_command_t>(kChannel, [&](const ctrl_command_t&, const message_info&) { ++heard; });
  keyed_sender.subscribe<heartbeat_t>("RIG.auth.HEARTBEAT", [&](const heartbeat_t&, const message_info&) { ++heartbeats; });
  ctrl_command_t c{};
  c.mode = ctrl_command_t::MODE_RELAY;
  ASSERT_TRUE(keyed_sender.publish(kChannel, c));  // signed: memq delivers it to its own subscriber
  keyed_sender.wait(std::chrono::milliseconds(10));
  EXPECT_EQ(heard, 1);
  // The same bytes without a trailer, and with one of another key.
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(c.getEncodedSize()));
  c.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  keyed_sender.publish_raw(kChannel, bytes.data(), static_cast<int>(bytes.size()));
  auth_signer other(key_of(2));
  other.sign(kChannel, bytes.data(), bytes.size(), realtime::wall_utime());
  keyed_sender.publish_raw(kChannel, bytes.data(), static_cast<int>(bytes.size()));
  // A type without a trailer is not authenticated (the real-time channels are not either).
  keyed_sender.publish("RIG.auth.HEARTBEAT", heartbeat_t{});
  keyed_sender.wait(std::chrono::milliseconds(10));
  EXPECT_EQ(heard, 1);
  EXPECT_EQ(heartbeats, 1);
  EXPECT_EQ(keyed_sender.auth_refused().unauthenticated, 1);
  EXPECT_EQ(keyed_sender.auth_refused().wrong_key, 1);
  EXPECT_EQ(keyed_sender.total_rejections().auth_refused, 2);
  std::string channel, kind;
  keyed_sender.take_rejections(&channel, &kind);
  EXPECT_EQ(channel, kChannel);
  EXPECT_EQ(kind, "wrong bus key");
}

TEST(BusAuthOnABus, WithoutAKeyNothingIsSignedAndEverythingIsTaken) {
  lcm_bus plain("memq://", nullptr);
  ctrl_command_t last{};
  int heard = 0;
  plain.subscribe<ctrl_command_t>(kChannel, [&](const ctrl_command_t& c, const message_info&) { last = c, ++heard; });
  ctrl_command_t c{};
  ASSERT_TRUE(plain.publish(kChannel, c));
  plain.wait(std::chrono::milliseconds(10));
  EXPECT_EQ(heard, 1);
  EXPECT_EQ(last.auth.key_id, 0);
  EXPECT_EQ(last.auth.counter, 0);
  EXPECT_EQ(plain.auth_refused().total(), 0);
}

TEST(BusAuthOnABus, ASignedTestRecordSurvivesTheRoundTrip) {
  lcm_bus bus("memq://", key_of(3));
  test_record_t got{};
  int heard = 0;
  bus.subscribe<test_record_t>("RIG.auth.RECORD", [&](const test_record_t& r, const message_info&) { got = r, ++heard; });
  test_record_t r{};
  r.request_id = 99;
  r.count = 64;
  r.loop_output[63] = 1.25;
  std::array<std::uint8_t, 4096> buf{};
  const int n = encode(r, buf);
  ASSERT_GT(n, 0);
  ASSERT_TRUE(bus.publish_encoded<test_record_t>("RIG.auth.RECORD", buf.data(), n));
  bus.wait(std::chrono::milliseconds(10));
  ASSERT_EQ(heard, 1);
  EXPECT_EQ(got.loop_output[63], 1.25);
  EXPECT_EQ(got.auth.key_id, key_of(3)->id());
}

}  // namespace
}  // namespace relayrig::bus

// Benchmark command: the physical limit of the bus on this machine
// (docs/realtime.md). A ping-pong between two processes (fork) over UDP
// multicast on loopback, ttl 0, in six ways:
//   raw_blocking       plain sockets, each side blocks in recv
//   raw_busy_poll      plain sockets, each side spins on a non-blocking recv
//   lcm_blocking       LCM udpm, each side blocks in lcm_handle_timeout
//   lcm_busy_poll      LCM udpm, each side spins on lcm_handle_timeout(0)
//   udp_bus_blocking   the real-time channels' transport (bus/udp_bus.hpp: LCM's
//                      datagrams, typed messages), each side blocks in wait()
//   udp_bus_busy_poll  the same, each side spins (udp_bus::spin), as rig ctrl --realtime
// each with one exchange in flight (round trip: median, p99, max) and two in
// flight (the request for k + 1 leaves before the answer to k is needed, as
// with the converter's one-period delay: exchanges per second).
// Run it in a private network namespace (scripts/bench.sh does):
//   bench_bus_floor [EXCHANGES [WAY,WAY...]]   (default 20000, every way)
// Prints one JSON object.
#include <arpa/inet.h>
#include <lcm/lcm.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "bus/udp_bus.hpp"
#include "relayrig/phase_actuation_t.hpp"
#include "relayrig/phase_sensors_t.hpp"

namespace {

using clock_type = std::chrono::steady_clock;
constexpr const char* kGroup = "239.255.76.67";
constexpr int kRawPort = 7671;
constexpr const char* kLcmUrl = "udpm://239.255.76.67:7672?ttl=0";
constexpr int kPayload = 120;  // about a phase_sensors_t

// ---- transports: one request/answer message of kPayload bytes, tagged ------

struct raw_socket {
  int fd = -1;
  sockaddr_in group{};
  raw_socket() {
    fd = socket(AF_INET, SOCK_DGRAM, 0);
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in any{};
    any.sin_family = AF_INET;
    any.sin_port = htons(kRawPort);
    any.sin_addr.s_addr = htonl(INADDR_ANY);
    if (bind(fd, reinterpret_cast<sockaddr*>(&any), sizeof any) != 0) std::perror("bind"), std::exit(1);
    ip_mreq m{};
    inet_pton(AF_INET, kGroup, &m.imr_multiaddr);
    m.imr_interface.s_addr = htonl(INADDR_ANY);
    if (setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &m, sizeof m) != 0) std::perror("IP_ADD_MEMBERSHIP"), std::exit(1);
    const unsigned char ttl = 0, loop = 1;
    setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl);
    setsockopt(fd, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop);
    group.sin_family = AF_INET;
    group.sin_port = htons(kRawPort);
    inet_pton(AF_INET, kGroup, &group.sin_addr);
  }
  ~raw_socket() { close(fd); }
  void send(char tag, std::int64_t seq) {
    char buf[kPayload] = {};
    buf[0] = tag;
    std::memcpy(buf + 8, &seq, sizeof seq);
    sendto(fd, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&group), sizeof group);
  }
  // Next message tagged `tag` (own transmissions come back too: skipped).
  std::int64_t receive(char tag, bool busy) {
    char buf[2048];
    for (;;) {
      const ssize_t n = recv(fd, buf, sizeof buf, busy ? MSG_DONTWAIT : 0);
      if (n < 0) continue;  // EAGAIN while spinning
      if (n >= 16 && buf[0] == tag) {
        std::int64_t seq;
        std::memcpy(&seq, buf + 8, sizeof seq);
        return seq;
      }
    }
  }
};

struct lcm_transport {
  lcm_t* lcm = nullptr;
  lcm_subscription_t* sub = nullptr;
  std::int64_t got = -1;
  std::string in, out;
  lcm_transport(const char* in_channel, const char* out_channel) : in(in_channel), out(out_channel) {
    lcm = lcm_create(kLcmUrl);
    if (!lcm) std::fprintf(stderr, "error: LCM could not open %s\n", kLcmUrl), std::exit(1);
    sub = lcm_subscribe(lcm, in.c_str(), &lcm_transport::on_message, this);
    lcm_subscription_set_queue_capacity(sub, 1024);
  }
  ~lcm_transport() { lcm_destroy(lcm); }
  static void on_message(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    std::memcpy(&static_cast<lcm_transport*>(user)->got, static_cast<const char*>(rbuf->data) + 8, 8);
  }
  void send(char, std::int64_t seq) {
    char buf[kPayload] = {};
    std::memcpy(buf + 8, &seq, sizeof seq);
    lcm_publish(lcm, out.c_str(), buf, sizeof buf);
  }
  std::int64_t receive(char, bool busy) {
    got = -1;
    while (got < 0) lcm_handle_timeout(lcm, busy ? 0 : 1000);
    return got;
  }
};

// The real-time channels' transport with the contract's messages: the pinger
// sends phase_sensors_t (step = sequence), the peer answers phase_actuation_t.
constexpr const char* kUdpBusUrl = "udpm://239.255.76.67:7673?ttl=0";
struct udp_bus_transport {
  relayrig::bus::udp_bus bus{kUdpBusUrl};
  bool pinger;
  // A poll dispatches every datagram queued (two in flight: two): kept in order.
  std::array<std::int64_t, 16> got{};
  std::size_t head = 0, tail = 0;
  std::array<std::uint8_t, 512> buf{};
  explicit udp_bus_transport(bool is_pinger) : pinger(is_pinger) {
    if (pinger)
      bus.subscribe<relayrig::phase_actuation_t>("FLOOR.ACTUATION", [this](const auto& a, const auto&) {
        got[tail++ % 16] = a.answers_step;
      });
    else
      bus.subscribe<relayrig::phase_sensors_t>(
          "FLOOR.SENSORS", [this](const relayrig::phase_sensors_t& s, const auto&) { got[tail++ % 16] = s.step; });
  }
  void send(char, std::int64_t seq) {
    int n;
    if (pinger) {
      relayrig::phase_sensors_t s{};
      s.step = seq;
      n = s.encode(buf.data(), 0, static_cast<int>(buf.size()));
      bus.publish_raw("FLOOR.SENSORS", buf.data(), n);
    } else {
      relayrig::phase_actuation_t a{};
      a.answers_step = seq;
      n = a.encode(buf.data(), 0, static_cast<int>(buf.size()));
      bus.publish_raw("FLOOR.ACTUATION", buf.data(), n);
    }
  }
  std::int64_t receive(char, bool busy) {
    while (head == tail) busy ? bus.spin(std::chrono::milliseconds(1)) : bus.wait(std::chrono::milliseconds(1));
    return got[head++ % 16];
  }
};

// ---- the two ends ------------------------------------------------------------

template <class Transport>
void echo(Transport& t, bool busy, int exchanges) {
  for (int k = 0; k < exchanges; ++k) t.send('A', t.receive('P', busy));
}

struct figures {
  double p50_us = 0, p99_us = 0, max_us = 0, exchanges_per_s = 0;
};

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

template <class Transport>
figures ping(Transport& t, bool busy, int exchanges, int in_flight) {
  std::vector<double> rtt_us;
  rtt_us.reserve(static_cast<std::size_t>(exchanges));
  std::vector<clock_type::time_point> sent(static_cast<std::size_t>(exchanges));
  const auto t0 = clock_type::now();
  int next = 0;
  for (; next < in_flight && next < exchanges; ++next) sent[next] = clock_type::now(), t.send('P', next);
  for (int k = 0; k < exchanges; ++k) {
    const std::int64_t seq = t.receive('A', busy);
    if (seq >= 0 && seq < exchanges)
      rtt_us.push_back(std::chrono::duration<double, std::micro>(clock_type::now() - sent[seq]).count());
    if (next < exchanges) sent[next] = clock_type::now(), t.send('P', next), ++next;
  }
  const double elapsed = std::chrono::duration<double>(clock_type::now() - t0).count();
  return {percentile(rtt_us, 0.5), percentile(rtt_us, 0.99), percentile(rtt_us, 1.0), exchanges / elapsed};
}

template <class MakeTransport>
std::string measure(const char* name, MakeTransport make, bool busy, int exchanges) {
  std::string json = std::string("\"") + name + "\":{";
  for (int in_flight : {1, 2}) {
    // The peer starts first and waits; the pinger gives it time to subscribe.
    const pid_t child = fork();
    if (child == 0) {
      auto t = make(false);
      echo(*t, busy, exchanges + 1);
      std::_Exit(0);
    }
    auto t = make(true);
    usleep(300000);
    t->send('P', exchanges);  // a first exchange to make sure the peer is up (not timed)
    t->receive('A', busy);
    const figures f = ping(*t, busy, exchanges, in_flight);
    int status = 0;
    waitpid(child, &status, 0);
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "\"%s\":{\"round_trip_us\":{\"p50\":%.1f,\"p99\":%.1f,\"max\":%.1f},\"exchanges_per_s\":%.0f}",
                  in_flight == 1 ? "one_in_flight" : "two_in_flight", f.p50_us, f.p99_us, f.max_us,
                  f.exchanges_per_s);
    json += buf;
    if (in_flight == 1) json += ",";
  }
  return json + "}";
}

}  // namespace

int main(int argc, char** argv) {
  const int exchanges = argc > 1 ? std::atoi(argv[1]) : 20000;
  if (exchanges < 100) {
    std::fprintf(stderr, "error: EXCHANGES: expected at least 100, got '%s'\n", argv[1]);
    return 2;
  }
  auto raw = [](bool) { return std::make_unique<raw_socket>(); };
  auto over_lcm = [](bool pinger) {
    return pinger ? std::make_unique<lcm_transport>("FLOOR.ANSWER", "FLOOR.REQUEST")
                  : std::make_unique<lcm_transport>("FLOOR.REQUEST", "FLOOR.ANSWER");
  };
  auto over_udp_bus = [](bool pinger) { return std::make_unique<udp_bus_transport>(pinger); };
  const std::string only = argc > 2 ? std::string(",") + argv[2] + "," : "";
  std::string json = "{\"exchanges\":" + std::to_string(exchanges) + ",\"payload_bytes\":" + std::to_string(kPayload);
  auto way = [&](const char* name, auto make, bool busy) {
    if (only.empty() || only.find(std::string(",") + name + ",") != std::string::npos)
      json += "," + measure(name, make, busy, exchanges);
  };
  way("raw_blocking", raw, false);
  way("raw_busy_poll", raw, true);
  way("lcm_blocking", over_lcm, false);
  way("lcm_busy_poll", over_lcm, true);
  way("udp_bus_blocking", over_udp_bus, false);
  way("udp_bus_busy_poll", over_udp_bus, true);
  std::printf("%s}\n", json.c_str());
  return 0;
}

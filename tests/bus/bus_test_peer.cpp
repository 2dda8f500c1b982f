// A second process for the bus tests (tests/bus/test_two_process.cpp):
//   bus_test_peer echo-controller URL RIG_ID STEPS
//       lockstep controller end on the single-channel messages answering
//       u = 2 y + 1; announces itself with a heartbeat; exits after STEPS steps
//       and 0.3 s of silence, printing its statistics as JSON.
//   bus_test_peer publish URL RIG_ID COUNT
//       publishes COUNT scalar_sensors_t with step 0..COUNT-1 on SENSORS1, then 3
//       truncated and 2 foreign-fingerprint messages on the same channel.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"

using namespace relayrig;

static int echo_controller(const std::string& url, const std::string& rig, long steps) {
  bus::lcm_bus lcm(url);
  auto step = [](const scalar_sensors_t& s, scalar_actuation_t& a) {
    a.utime = s.utime;
    a.u = 2.0 * s.y + 1.0;
    a.enable = 1;
  };
  bus::lockstep_controller_link<scalar_sensors_t, scalar_actuation_t, decltype(step)> link(
      lcm, bus::channel(rig, bus::channel_name::kScalarSensors), bus::channel(rig, bus::channel_name::kScalarActuation),
      step);
  bus::heartbeat_publisher hb(lcm, rig, "ctrl", std::chrono::milliseconds(50));
  auto last_traffic = std::chrono::steady_clock::now();
  const auto give_up = last_traffic + std::chrono::seconds(60);
  for (;;) {
    if (link.stats().steps == 0) hb.poll("ready");
    const int n = lcm.wait(std::chrono::milliseconds(20));
    const auto now = std::chrono::steady_clock::now();
    if (n > 0) last_traffic = now;
    if (link.stats().steps >= steps && now - last_traffic > std::chrono::milliseconds(300)) break;
    if (now > give_up) break;
  }
  const auto& st = link.stats();
  std::printf("{\"steps\":%lld,\"resent\":%lld,\"ahead\":%lld,\"stale\":%lld,\"sessions\":%lld}\n",
              static_cast<long long>(st.steps), static_cast<long long>(st.resent), static_cast<long long>(st.ahead),
              static_cast<long long>(st.stale), static_cast<long long>(st.sessions));
  return st.steps >= steps ? 0 : 1;
}

static int publish(const std::string& url, const std::string& rig, long count) {
  bus::lcm_bus lcm(url);
  const std::string ch = bus::channel(rig, bus::channel_name::kScalarSensors);
  for (long i = 0; i < count; ++i) {
    scalar_sensors_t s{};
    s.step = i;
    s.utime = i * 80;
    s.y = 0.5 * static_cast<double>(i);
    lcm.publish(ch, s);
    if (i % 10 == 9) std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  scalar_sensors_t good{};
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(good.getEncodedSize()));
  good.encode(buf.data(), 0, static_cast<int>(buf.size()));
  for (int i = 0; i < 3; ++i) lcm.publish_raw(ch.c_str(), buf.data(), static_cast<int>(buf.size()) - 5);
  scalar_actuation_t foreign{};
  for (int i = 0; i < 2; ++i) lcm.publish(ch, foreign);
  std::printf("{\"published\":%ld}\n", count);
  return 0;
}

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: bus_test_peer echo-controller|publish URL RIG_ID N\n");
    return 2;
  }
  const std::string mode = argv[1];
  const long n = std::strtol(argv[4], nullptr, 10);
  try {
    if (mode == "echo-controller") return echo_controller(argv[2], argv[3], n);
    if (mode == "publish") return publish(argv[2], argv[3], n);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr, "error: mode: expected echo-controller or publish, got '%s'\n", mode.c_str());
  return 2;
}

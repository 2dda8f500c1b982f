// Benchmark command: the lockstep round trip between two processes over the
// real LCM UDP multicast provider (run it through scripts/bench.sh, which puts
// it in a private network namespace). Prints one JSON object:
//   one_in_flight: per-exchange round trip (median, p99, max) and steps/s
//   two_in_flight: steps/s when sensors k+1 go out before the answer to k is needed
// Usage: bench_lockstep [STEPS]   (default 100000)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bus/contract.hpp"
#include "bus/heartbeat.hpp"
#include "bus/lcm_bus.hpp"
#include "bus/lockstep.hpp"
#include "relayrig/scalar_actuation_t.hpp"
#include "relayrig/scalar_sensors_t.hpp"
#include "support/child_process.hpp"

using namespace relayrig;
using clock_type = std::chrono::steady_clock;

static double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 100000;
  if (steps < 100) {
    std::fprintf(stderr, "error: STEPS: expected at least 100, got '%s'\n", argv[1]);
    return 2;
  }
  const std::string url = testing::test_lcm_url();
  std::string json = "{";
  for (int in_flight : {1, 2}) {
    const std::string rig = testing::unique_rig_id("bench" + std::to_string(in_flight));
    bus::lcm_bus lcm(url);
    bus::heartbeat_monitor monitor(lcm);
    bus::lockstep_plant_link<scalar_sensors_t, scalar_actuation_t> plant(
        lcm, bus::channel(rig, bus::channel_name::kScalarSensors),
        bus::channel(rig, bus::channel_name::kScalarActuation), bus::lockstep_config{std::chrono::milliseconds(50), 40});
    testing::child_process peer({RELAYRIG_BUS_TEST_PEER, "echo-controller", url, rig, std::to_string(steps)});
    const auto up_deadline = clock_type::now() + std::chrono::seconds(10);
    while (monitor.peers().empty() && clock_type::now() < up_deadline) lcm.wait(std::chrono::milliseconds(10));
    if (monitor.peers().empty()) {
      std::fprintf(stderr, "error: controller peer did not come up on %s\n", url.c_str());
      return 1;
    }
    std::vector<double> rtt_us;
    rtt_us.reserve(static_cast<std::size_t>(steps));
    std::vector<clock_type::time_point> sent(static_cast<std::size_t>(steps));
    const auto t0 = clock_type::now();
    for (int k = 0; k <= steps; ++k) {
      if (k < steps) {
        scalar_sensors_t s{};
        s.step = k;
        s.y = 1e-3 * k;
        sent[static_cast<std::size_t>(k)] = clock_type::now();
        plant.publish(s);
      }
      const int answer = in_flight == 1 ? k : k - 1;
      if (answer >= 0 && answer < steps) {
        scalar_actuation_t a{};
        if (plant.wait_for_answer(answer, a) != bus::wait_status::answered) {
          std::fprintf(stderr, "error: watchdog at step %d\n", answer);
          return 1;
        }
        rtt_us.push_back(std::chrono::duration<double, std::micro>(clock_type::now() - sent[static_cast<std::size_t>(answer)]).count());
      }
    }
    const double elapsed = std::chrono::duration<double>(clock_type::now() - t0).count();
    peer.wait(std::chrono::seconds(10));
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%s\"%s\":{\"steps\":%d,\"steps_per_s\":%.0f,\"round_trip_us\":{\"median\":%.1f,\"p99\":%.1f,\"max\":%.1f},"
                  "\"timeouts\":%lld,\"retransmits\":%lld}",
                  in_flight == 1 ? "" : ",", in_flight == 1 ? "one_in_flight" : "two_in_flight", steps, steps / elapsed,
                  percentile(rtt_us, 0.5), percentile(rtt_us, 0.99), percentile(rtt_us, 1.0),
                  static_cast<long long>(plant.stats().timeouts), static_cast<long long>(plant.stats().retransmits));
    json += buf;
  }
  json += ",\"lcm_url\":\"" + url + "\"}";
  std::printf("%s\n", json.c_str());
  return 0;
}

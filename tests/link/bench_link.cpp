// What the firmware link costs per 80 us control period on this host (docs/real-dsp.md, "Timing"):
// the decode and encode of lcm-gen's C code, the UDP datagram and serial framing, and a whole step
// of the link with a firmware that does nothing, so that the figure is the link's alone.
#include <benchmark/benchmark.h>

#include "link_test_support.hpp"

namespace {

using relayrig::testing::bytes;

relayrig_phase_sensors_t sample_sensors(std::int64_t step) {
  relayrig_phase_sensors_t s{};
  s.utime = step * 80;
  s.step = step;
  s.phase_current_a[0] = 1.25;
  s.phase_current_a[1] = -0.5;
  s.phase_current_a[2] = -0.75;
  s.rotor_angle_rad = 2.0943951023931953;
  s.dc_link_v = 270.0;
  return s;
}

bytes encoded_sensors(std::int64_t step) {
  const relayrig_phase_sensors_t s = sample_sensors(step);
  bytes b(69);
  relayrig_phase_sensors_t_encode(b.data(), 0, 69, &s);
  return b;
}

void BM_DecodePhaseSensors(benchmark::State& state) {
  const bytes b = encoded_sensors(1200);
  relayrig_phase_sensors_t s;
  for (auto _ : state) {
    benchmark::DoNotOptimize(relayrig_phase_sensors_t_decode(b.data(), 0, 69, &s));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_DecodePhaseSensors);

void BM_EncodePhaseActuation(benchmark::State& state) {
  relayrig_phase_actuation_t a{};
  a.answers_step = 1200;
  a.command_kind = 1;
  a.phase_voltage_v[0] = 12.5;
  std::uint8_t out[96];
  for (auto _ : state) {
    benchmark::DoNotOptimize(relayrig_phase_actuation_t_encode(out, 0, 96, &a));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_EncodePhaseActuation);

void BM_Crc16OfAnActuationFrame(benchmark::State& state) {
  const bytes b(78, 0x5A);
  for (auto _ : state) benchmark::DoNotOptimize(rrlink_crc16_genibus(b.data(), b.size()));
}
BENCHMARK(BM_Crc16OfAnActuationFrame);

int discard(void*, const std::uint8_t*, std::size_t) { return 0; }
void do_nothing(void*, const relayrig_phase_sensors_t* in, relayrig_phase_actuation_t* out) {
  out->utime = in->utime;
}

// One period over UDP: parse the datagram, check and decode the sensors, the lockstep rules, encode,
// cache and frame the answer.
void BM_LinkStepOverUdp(benchmark::State& state) {
  rrlink_channels ch{};
  rrlink_channels_init(&ch, "bench1");
  static rrlink_udp_tx tx;
  rrlink_udp_tx_init(&tx, &ch, &discard, nullptr);
  static rrlink_fw link;
  rrlink_fw_init(&link, "bench1", rrlink_firmware{nullptr, &do_nothing, nullptr, nullptr}, &rrlink_udp_transmit, &tx,
                 0);
  std::vector<bytes> datagrams;
  for (int k = 0; k < 4096; ++k) datagrams.push_back(relayrig::testing::datagram("RIG.bench1.SENSORS", encoded_sensors(k)));
  std::size_t k = 0;
  for (auto _ : state) {
    const bytes& d = datagrams[k++ % datagrams.size()];
    if (k % datagrams.size() == 0) link.phase.next = -1;  // a new session when the steps wrap
    rrlink_fw_receive_datagram(&link, &ch, d.data(), d.size());
  }
  state.counters["steps"] = static_cast<double>(link.phase.stats.steps);
}
BENCHMARK(BM_LinkStepOverUdp);

// One period over the serial line: unstuff and check the sensors frame, decode, lockstep, encode,
// CRC and stuff the answer.
void BM_LinkStepOverSerial(benchmark::State& state) {
  static rrlink_serial_tx tx;
  static rrlink_serial_rx rx;
  rrlink_serial_tx_init(&tx, &discard, nullptr);
  rrlink_serial_rx_init(&rx);
  static rrlink_fw link;
  rrlink_fw_init(&link, "bench1", rrlink_firmware{nullptr, &do_nothing, nullptr, nullptr}, &rrlink_serial_transmit,
                 &tx, 0);
  std::vector<bytes> frames;
  for (int k = 0; k < 4096; ++k) frames.push_back(relayrig::testing::serial_frame(RRLINK_PORT_SENSORS, encoded_sensors(k)));
  std::size_t k = 0;
  for (auto _ : state) {
    const bytes& f = frames[k++ % frames.size()];
    if (k % frames.size() == 0) link.phase.next = -1;
    rrlink_serial_feed(&rx, &link.counters, f.data(), f.size(), &rrlink_fw_deliver, &link);
  }
  state.counters["steps"] = static_cast<double>(link.phase.stats.steps);
}
BENCHMARK(BM_LinkStepOverSerial);

}  // namespace

BENCHMARK_MAIN();

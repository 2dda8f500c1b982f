// The link allocates nothing per step (docs/real-dsp.md: no heap after start-up): the emulated
// firmware stepped through it N times over the UDP datagram path, over the serial framing with
// test records streaming, and the bridge relaying both ways, all under a malloc-level guard
// (tests/support/alloc_counter.cpp hooks malloc, calloc, realloc and operator new).
#include <gtest/gtest.h>

#include <memory>

#include "firmware/link/bridge.h"
#include "firmware/link/emulated_board.hpp"
#include "link_test_support.hpp"
#include "support/alloc_counter.hpp"
#include "support/lcm_samples.hpp"

namespace relayrig {
namespace {

using testing::bytes;
using testing::cpp_encoded;

constexpr int kSteps = 10000;

// A device that takes every byte and keeps only their count.
struct counting_device {
  std::int64_t writes = 0, bytes_written = 0;
  static int write(void* self, const std::uint8_t*, std::size_t size) {
    auto* d = static_cast<counting_device*>(self);
    ++d->writes;
    d->bytes_written += static_cast<std::int64_t>(size);
    return 0;
  }
};

bytes phase_sensors(std::int64_t step) {
  phase_sensors_t s = testing::sample<phase_sensors_t>();
  s.step = step;
  s.utime = step * 80;
  s.retransmit = 0;
  s.fault_flags = 0;
  return cpp_encoded(s);
}

bytes scalar_sensors(std::int64_t step) {
  scalar_sensors_t s{};
  s.step = step;
  s.utime = step * 80;
  s.y = 0.01 * static_cast<double>(step % 50);
  return cpp_encoded(s);
}

TEST(LinkAllocations, TheEmulatedFirmwareSteppedOverUdpDatagramsAllocatesNothing) {
  rrlink_channels ch{};
  ASSERT_EQ(rrlink_channels_init(&ch, "alloc1"), 0);
  counting_device socket;
  auto tx = std::make_unique<rrlink_udp_tx>();
  rrlink_udp_tx_init(tx.get(), &ch, &counting_device::write, &socket);
  auto board = std::make_unique<fwlink::emulated_board>(firmware::controller_config{}, "alloc1", &rrlink_udp_transmit,
                                                        tx.get(), false);
  std::vector<bytes> datagrams;
  for (int k = 0; k < kSteps; ++k) {
    datagrams.push_back(testing::datagram("RIG.alloc1.SENSORS", phase_sensors(k)));
    if (k % 100 == 99) datagrams.push_back(datagrams[datagrams.size() - 2]);  // a retransmit now and then
  }
  testing::allocation_scope scope;
  for (const auto& d : datagrams) rrlink_fw_receive_datagram(&board->link(), &ch, d.data(), d.size());
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(board->steps(), kSteps);
  EXPECT_EQ(board->link().phase.stats.resent, kSteps / 100);
  EXPECT_EQ(socket.writes, kSteps + kSteps / 100);
  EXPECT_EQ(rrlink_counters_errors(&board->link().counters), 0u);
}

TEST(LinkAllocations, ARelayTestOverTheSerialFramingWithRecordsStreamingAllocatesNothing) {
  counting_device uart;
  auto tx = std::make_unique<rrlink_serial_tx>();
  auto rx = std::make_unique<rrlink_serial_rx>();
  rrlink_serial_tx_init(tx.get(), &counting_device::write, &uart);
  rrlink_serial_rx_init(rx.get());
  auto board = std::make_unique<fwlink::emulated_board>(firmware::controller_config{}, "alloc2",
                                                        &rrlink_serial_transmit, tx.get(), false);
  // The command is taken before the scope: validating it is not real-time (command_gate.hpp).
  ctrl_command_t relay = testing::sample<ctrl_command_t>();
  relay.loop = ctrl_command_t::LOOP_SCALAR;
  relay.record_samples = kSteps;
  const bytes cmd = testing::serial_frame(RRLINK_PORT_CTRL_CMD, cpp_encoded(relay));
  rrlink_serial_feed(rx.get(), &board->link().counters, cmd.data(), cmd.size(), &rrlink_fw_deliver, &board->link());
  ASSERT_EQ(board->link().acks, 1u);
  ASSERT_EQ(board->refused(), 0);

  bytes wire;
  for (int k = 0; k < kSteps; ++k) {
    const bytes f = testing::serial_frame(RRLINK_PORT_SENSORS1, scalar_sensors(k));
    wire.insert(wire.end(), f.begin(), f.end());
  }
  testing::allocation_scope scope;
  for (std::size_t i = 0; i < wire.size(); i += 64)  // as a UART's DMA hands them over
    rrlink_serial_feed(rx.get(), &board->link().counters, wire.data() + i, std::min<std::size_t>(64, wire.size() - i),
                       &rrlink_fw_deliver, &board->link());
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(board->steps(), kSteps);
  EXPECT_GE(board->link().record_blocks, static_cast<std::uint32_t>(kSteps / 64));
  EXPECT_EQ(rrlink_counters_errors(&board->link().counters), 0u);
}

TEST(LinkAllocations, TheBridgeRelayingBothWaysAllocatesNothing) {
  counting_device socket, uart;
  auto bridge = std::make_unique<rrlink_bridge>();
  ASSERT_EQ(rrlink_bridge_init(bridge.get(), "alloc3", &counting_device::write, &socket, &counting_device::write, &uart),
            0);
  std::vector<bytes> datagrams;
  bytes wire;
  phase_actuation_t a = testing::sample<phase_actuation_t>();
  for (int k = 0; k < kSteps; ++k) {
    datagrams.push_back(testing::datagram("RIG.alloc3.SENSORS", phase_sensors(k)));
    a.answers_step = k;
    const bytes f = testing::serial_frame(RRLINK_PORT_ACTUATION, cpp_encoded(a));
    wire.insert(wire.end(), f.begin(), f.end());
  }
  testing::allocation_scope scope;
  for (const auto& d : datagrams) rrlink_bridge_from_bus(bridge.get(), d.data(), d.size());
  for (std::size_t i = 0; i < wire.size(); i += 256)
    rrlink_bridge_from_line(bridge.get(), wire.data() + i, std::min<std::size_t>(256, wire.size() - i));
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(bridge->to_line[RRLINK_PORT_SENSORS], static_cast<std::uint32_t>(kSteps));
  EXPECT_EQ(bridge->to_bus[RRLINK_PORT_ACTUATION], static_cast<std::uint32_t>(kSteps));
}

TEST(LinkAllocations, TheGuardSeesAnAllocation) {
  testing::allocation_scope scope;
  auto p = std::make_unique<int>(3);
  EXPECT_EQ(scope.count(), 1);
}

}  // namespace
}  // namespace relayrig

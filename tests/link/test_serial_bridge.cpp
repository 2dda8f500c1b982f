// A board without Ethernet: plantsim on the bus, `rig bridge` on one pseudo-terminal, fw-udp --serial
// on another, and this test between the two as the serial cable — a relay that corrupts frames on
// purpose. 10,000 lockstep steps arrive with nothing lost: the corrupted frames are dropped and
// counted by whichever end receives them, and the lockstep retransmit recovers the step.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <string>
#include <thread>
#include <vector>

#include "firmware/link/serial_frame.h"
#include "bus_peer.hpp"
#include "lockstep_checks.hpp"
#include "support/child_process.hpp"

namespace relayrig {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

// A pseudo-terminal pair: the master stays with the test, the slave's path goes to a process. The
// test holds the slave open too, in raw mode, so that no byte is echoed or translated before the
// process has opened it and so that the master never sees a hang-up in between.
struct pty {
  int master = -1, slave = -1;
  std::string path;
  pty() {
    master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) throw std::runtime_error("posix_openpt");
    path = ptsname(master);
    slave = open(path.c_str(), O_RDWR | O_NOCTTY);
    termios t{};
    tcgetattr(slave, &t);
    cfmakeraw(&t);
    tcsetattr(slave, TCSANOW, &t);
    fcntl(master, F_SETFL, O_NONBLOCK);
  }
  ~pty() {
    close(slave);
    close(master);
  }
};

// One direction of the cable. Every `corrupt_every`-th frame is damaged: odd ones get one bit of the
// payload flipped (re-stuffed, so the framing stays intact: the CRC must catch it), even ones lose
// their second half (the framing itself breaks).
class cable_direction {
 public:
  explicit cable_direction(int corrupt_every) : corrupt_every_(corrupt_every) {}
  // Bytes read from one master; returns what to write to the other.
  std::vector<std::uint8_t> pass(const std::uint8_t* data, std::size_t size) {
    std::vector<std::uint8_t> out;
    for (std::size_t i = 0; i < size; ++i) {
      frame_.push_back(data[i]);
      if (data[i] != 0) continue;
      if (frame_.size() == 1) {  // the delimiter before a frame (serial_frame.h): not a frame
        out.push_back(0);
        frame_.clear();
        continue;
      }
      ++frames_;
      if (frames_ % corrupt_every_ == 0 && frame_.size() > 8) damage();
      out.insert(out.end(), frame_.begin(), frame_.end());
      frame_.clear();
    }
    return out;
  }
  int flipped() const { return flipped_; }
  int truncated() const { return truncated_; }
  int frames() const { return frames_; }

 private:
  void damage() {
    if ((frames_ / corrupt_every_) % 2 == 1) {
      std::vector<std::uint8_t> decoded(frame_.size());
      const long n = rrlink_cobs_decode(frame_.data(), frame_.size() - 1, decoded.data(), decoded.size());
      if (n < 4) return;
      decoded[static_cast<std::size_t>(n) / 2] ^= 0x04;  // a payload bit, CRC left as it was
      std::vector<std::uint8_t> wire(RRLINK_COBS_MAX_ENCODED(static_cast<std::size_t>(n)) + 1);
      wire.resize(rrlink_cobs_encode(decoded.data(), static_cast<std::size_t>(n), wire.data(), wire.size()));
      wire.push_back(0);
      frame_ = wire;
      ++flipped_;
    } else {
      frame_.erase(frame_.begin() + static_cast<long>(frame_.size() / 2), frame_.end() - 1);
      ++truncated_;
    }
  }
  int corrupt_every_;
  std::vector<std::uint8_t> frame_;
  int frames_ = 0, flipped_ = 0, truncated_ = 0;
};

// Relays between the two masters until stopped; bounded by the test's process timeouts.
void run_cable(int a, int b, cable_direction& a_to_b, cable_direction& b_to_a, const std::atomic<bool>& stop) {
  std::uint8_t buf[4096];
  auto write_all = [](int fd, const std::vector<std::uint8_t>& bytes) {
    std::size_t done = 0;
    for (int tries = 0; done < bytes.size() && tries < 1000; ++tries) {
      const ssize_t n = write(fd, bytes.data() + done, bytes.size() - done);
      if (n > 0) done += static_cast<std::size_t>(n);
      else std::this_thread::sleep_for(100us);
    }
  };
  while (!stop.load()) {
    pollfd p[2] = {{a, POLLIN, 0}, {b, POLLIN, 0}};
    poll(p, 2, 5);
    ssize_t n;
    while ((n = read(a, buf, sizeof buf)) > 0) write_all(b, a_to_b.pass(buf, static_cast<std::size_t>(n)));
    while ((n = read(b, buf, sizeof buf)) > 0) write_all(a, b_to_a.pass(buf, static_cast<std::size_t>(n)));
  }
}

// What the three processes of a serial rig printed: plantsim, the board (fw-udp
// --serial) and rig bridge, run through a pty pair joined by `cable`'s two
// directions. `board_flags` and `plant_flags` are added to their commands.
struct serial_run {
  json plant, board, bridge;
};

serial_run run_through_bridge(const std::string& name, cable_direction& to_board, cable_direction& to_bridge,
                              const std::vector<std::string>& board_flags, const std::vector<std::string>& plant_flags) {
  const std::string rig = testing::unique_rig_id(name);
  const std::string url = testing::isolated_lcm_url();
  pty bridge_side, board_side;
  std::atomic<bool> stop{false};
  std::thread cable(run_cable, bridge_side.master, board_side.master, std::ref(to_board), std::ref(to_bridge),
                    std::cref(stop));
  serial_run out;
  {
    testing::child_process bridge({RELAYRIG_RIG, "bridge", "--serial", bridge_side.path, "--rig-id", rig, "--lcm-url",
                                   url, "--baud", "921600"});
    std::vector<std::string> board_argv{RELAYRIG_FW_UDP, "--serial", board_side.path, "--rig-id", rig, "--baud",
                                        "921600", "--idle-exit", "1"};
    board_argv.insert(board_argv.end(), board_flags.begin(), board_flags.end());
    testing::child_process board(board_argv);
    std::vector<std::string> plant_argv{RELAYRIG_PLANTSIM, "run", "--preset", "ema-pmsm-10pp", "--rig-id", rig,
                                        "--lcm-url", url};
    plant_argv.insert(plant_argv.end(), plant_flags.begin(), plant_flags.end());
    testing::child_process plant(plant_argv);
    EXPECT_EQ(plant.wait(60s), 0) << plant.output();
    EXPECT_EQ(board.wait(10s), 0);
    bridge.terminate();  // SIGTERM: the bridge stops and prints its summary
    EXPECT_EQ(bridge.wait(10s), 0);
    out.plant = testing::parse(plant);
    out.board = testing::parse(board);
    out.bridge = testing::parse(bridge);
  }
  stop = true;
  cable.join();
  return out;
}

TEST(SerialBridge, TenThousandLockstepStepsThroughACorruptingCableWithNothingLost) {
  cable_direction to_board(500), to_bridge(500);
  const serial_run run = run_through_bridge("serial", to_board, to_bridge, {},
                                            {"--mode", "lockstep", "--steps", "10000", "--watchdog-timeouts", "100"});
  const json &p = run.plant, &b = run.board, &br = run.bridge;

  testing::expect_clean_lockstep(p, b, 10000);
  EXPECT_EQ(b.value("transport", ""), "serial");
  RecordProperty("steps_per_s", std::to_string(p.value("steps_per_s", 0.0)));  // reported, not asserted
  RecordProperty("retransmits", std::to_string(p.value("retransmits", 0)));
  RecordProperty("damaged_frames", std::to_string(to_board.flipped() + to_board.truncated() + to_bridge.flipped() +
                                                  to_bridge.truncated()));

  // The corruption happened, and each damaged frame was dropped and counted by its receiver. A
  // flipped payload bit is always caught (a CRC with more than one term detects every 1-bit error);
  // a truncated frame is caught unless its last two bytes happen to be the CRC of the rest (2^-16).
  ASSERT_GE(to_board.flipped() + to_board.truncated(), 10);
  ASSERT_GE(to_bridge.flipped() + to_bridge.truncated(), 10);
  const int board_errors = b["link"].value("errors", -1), bridge_errors = br["line"].value("errors", -1);
  EXPECT_GE(board_errors, to_board.flipped());
  EXPECT_LE(board_errors, to_board.flipped() + to_board.truncated());
  EXPECT_GE(bridge_errors, to_bridge.flipped());
  EXPECT_LE(bridge_errors, to_bridge.flipped() + to_bridge.truncated());
  EXPECT_GE(b["link"].value("crc_errors", 0), to_board.flipped());
  // The lockstep recovered every lost step by a retransmit.
  EXPECT_GT(p.value("retransmits", 0), 0);
  EXPECT_GT(b.value("resent", 0) + b.value("ahead", 0), 0);
  EXPECT_EQ(br["to_line"].value("SENSORS", 0), to_board.frames() - br["to_line"].value("CTRL_CMD", 0));
  EXPECT_EQ(br["bus"].value("errors", -1), 0);
}

// The bridge's real-time use (issue 12, item 4): a realtime plant, paced by the
// wall clock at 80 us, answered by `fw-udp --serial --realtime` through `rig
// bridge` and a clean pseudo-terminal pair (no baud limit), SCHED_OTHER as every
// test's realtime processes (docs/realtime.md, "Defaults"). The plant takes the
// board's answers from the bridge on the real-time port; what a pty's latency
// costs is the run's own verdict, reported by the plant, never a timed assertion.
TEST(SerialBridge, ARealtimePlantTakesItsAnswersThroughTheBridge) {
  cable_direction to_board(1 << 30), to_bridge(1 << 30);  // a clean cable: nothing damaged
  constexpr int kSteps = 12500;  // 1 s of plant time
  const serial_run run = run_through_bridge("serialrt", to_board, to_bridge, {"--realtime"},
                                            {"--mode", "realtime", "--steps", std::to_string(kSteps), "--rt-priority",
                                             "0", "--rt-cpu", "-1"});
  const json &p = run.plant, &b = run.board, &br = run.bridge;
  EXPECT_EQ(b.value("transport", ""), "serial");
  // The answers crossed the line and the bridge, and the plant took them (as for fw-udp on the bus:
  // FwUdpOverBus.ARealtimePlantTakesItsAnswersOnTheRealtimePort).
  EXPECT_GT(p.value("answers_accepted", 0), kSteps / 10) << p.dump();
  EXPECT_GT(b.value("steps", 0), kSteps / 10) << b.dump();
  EXPECT_GT(br["to_line"].value("SENSORS", 0), kSteps / 10) << br.dump();
  EXPECT_EQ(br["bus"].value("errors", -1), 0);
  EXPECT_EQ(br["line"].value("errors", -1), 0);  // a clean cable
  EXPECT_EQ(b["link"].value("errors", -1), 0);
  // The run's verdict is there, whichever it is (a pty and three processes on a shared 2-core machine).
  ASSERT_TRUE(p.contains("realtime")) << p.dump();
  RecordProperty("answers_accepted", std::to_string(p.value("answers_accepted", 0)));
  RecordProperty("verdict", p["realtime"].dump());
}

}  // namespace
}  // namespace relayrig

#pragma once
// The lockstep exchange between a plant and the controller under test
// (docs/lcm-contract.md, "Lockstep"):
//  - the plant publishes the sensors of step k and may advance to k + 1 once it
//    holds the command that acts during step k: with the converter's one-period
//    delay that is the answer to step k - 1, so two steps are in flight;
//  - after a timeout the plant re-publishes every sensor message still
//    unanswered (retransmit = 1); after N consecutive timeouts it gives up and
//    reports the watchdog;
//  - a controller that receives a step it already answered re-sends its cached
//    answer without stepping again; it steps strictly in order.
// Both ends are templates over the message pair, so the phase and the
// single-channel forms share one implementation, and over the transport:
// liblcm (lcm_bus) or the real-time channels' own UDP socket (udp_bus), which
// offer the same subscribe / publish_raw / wait. Nothing here allocates after
// construction.
#include <array>
#include <chrono>
#include <cstdint>
#include <string>

#include "bus/codec.hpp"
#include "bus/lcm_bus.hpp"

namespace relayrig::bus {

struct lockstep_config {
  std::chrono::microseconds timeout{20000};  // wait for an answer before re-publishing
  int watchdog_timeouts = 25;                // consecutive timeouts before giving up
};

struct lockstep_plant_stats {
  std::int64_t answers = 0;        // answers accepted (each step once)
  std::int64_t duplicates = 0;     // answers for a step already held (retransmit echoes)
  std::int64_t stale = 0;          // answers for steps older than the window
  std::int64_t unexpected = 0;     // answers for steps never published
  std::int64_t timeouts = 0;       // waits that ran out
  std::int64_t retransmits = 0;    // sensor messages re-published
};

enum class wait_status { answered, watchdog };

// Injected message faults on the plant's side of the link (docs/lcm-contract.md,
// "Injected faults"): how many copies of each sensor message the plant sends
// (retransmits included) and how many times it takes in each answer that
// arrives. The plant's executive implements it; called on the thread that
// publishes and waits, real-time safe.
class link_tap {
 public:
  virtual int sensor_copies() = 0;  // 0: dropped, 1, 2: duplicated
  virtual int answer_copies() = 0;  // 0: ignored (dropped, or a silent controller), 1, 2: seen twice

 protected:
  ~link_tap() = default;
};

// Ring of the last few steps, indexed by step modulo its size.
inline constexpr int kLockstepWindow = 8;

template <class Sensors, class Actuation, class Bus = lcm_bus>
class lockstep_plant_link {
 public:
  lockstep_plant_link(Bus& bus, std::string sensors_channel, std::string actuation_channel,
                      lockstep_config config = {})
      : bus_(bus), sensors_channel_(std::move(sensors_channel)), config_(config) {
    bus_.template subscribe<Actuation>(actuation_channel,
                                       [this](const Actuation& a, const message_info&) { on_answer(a); });
  }

  // Publishes the sensors of step s.step (which must be newest_ + 1, or the first
  // step) and keeps them for retransmission. Real-time safe.
  bool publish(const Sensors& s) {
    slot& sl = ring_[index(s.step)];
    sl.step = s.step;
    sl.answered = false;
    newest_ = s.step;
    const int n = encode(s, sl.encoded);
    if (n < 0) return false;
    sl.encoded_size = n;
    return send(sl.encoded.data(), n);
  }

  // Blocks until the answer to `step` is held (copied into `out`) or the
  // watchdog expires. `step` must have been published. The only wait of the plant.
  wait_status wait_for_answer(std::int64_t step, Actuation& out) {
    int consecutive = 0;
    auto deadline = std::chrono::steady_clock::now() + config_.timeout;
    for (;;) {
      const slot& sl = ring_[index(step)];
      if (sl.step == step && sl.answered) {
        out = sl.answer;
        return wait_status::answered;
      }
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) {
        ++stats_.timeouts;
        if (++consecutive >= config_.watchdog_timeouts) return wait_status::watchdog;
        retransmit_unanswered(step);
        deadline = now + config_.timeout;
        continue;
      }
      bus_.wait(std::chrono::duration_cast<std::chrono::microseconds>(deadline - now));
    }
  }

  const lockstep_plant_stats& stats() const { return stats_; }
  // Takes effect at the next wait (a scenario's lockstep_timeout_us and
  // watchdog_timeouts, applied at a step boundary).
  void set_config(lockstep_config config) { config_ = config; }
  const lockstep_config& config() const { return config_; }
  // Message faults from now on (nullptr: none). The tap must outlive the link.
  void set_tap(link_tap* tap) { tap_ = tap; }

 private:
  struct slot {
    std::int64_t step = -1;
    bool answered = false;
    Actuation answer{};
    std::array<std::uint8_t, 512> encoded{};
    int encoded_size = 0;
  };
  static int index(std::int64_t step) { return static_cast<int>(step % kLockstepWindow); }

  // The copies the tap asks for (one without a tap); true when each was sent.
  bool send(const std::uint8_t* data, int n) {
    bool ok = true;
    for (int c = tap_ ? tap_->sensor_copies() : 1; c > 0; --c) ok &= bus_.publish_raw(sensors_channel_.c_str(), data, n);
    return ok;
  }

  void on_answer(const Actuation& a) {
    for (int c = tap_ ? tap_->answer_copies() : 1; c > 0; --c) take_answer(a);
  }

  void take_answer(const Actuation& a) {
    const std::int64_t k = a.answers_step;
    if (k > newest_ || k < 0) {
      ++stats_.unexpected;
      return;
    }
    if (k <= newest_ - kLockstepWindow) {
      ++stats_.stale;
      return;
    }
    slot& sl = ring_[index(k)];
    if (sl.step != k) {
      ++stats_.stale;
      return;
    }
    if (sl.answered) {
      ++stats_.duplicates;
      return;
    }
    sl.answer = a;
    sl.answered = true;
    ++stats_.answers;
  }

  void retransmit_unanswered(std::int64_t from_step) {
    for (std::int64_t k = from_step; k <= newest_; ++k) {
      slot& sl = ring_[index(k)];
      if (sl.step != k || sl.answered) continue;
      // Mark the copy as a retransmission (byte-exact: re-encode with the flag).
      Sensors s{};
      if (decode(sl.encoded.data(), static_cast<std::size_t>(sl.encoded_size), s) != decode_status::ok) continue;
      s.retransmit = 1;
      std::array<std::uint8_t, 512> buf{};
      const int n = encode(s, buf);
      if (n > 0 && send(buf.data(), n)) ++stats_.retransmits;
    }
  }

  Bus& bus_;
  std::string sensors_channel_;
  lockstep_config config_;
  std::array<slot, kLockstepWindow> ring_{};
  std::int64_t newest_ = -1;
  lockstep_plant_stats stats_{};
  link_tap* tap_ = nullptr;
};

// What the controller does with sensors beyond the next expected step (a gap):
// a lockstep plant will retransmit the missing step, so wait for it; a plant
// paced by the wall clock never does, so answer the newest and skip the gap.
enum class gap_policy { wait_for_retransmit, skip_to_newest };

struct lockstep_controller_stats {
  std::int64_t steps = 0;            // steps computed (each exactly once)
  std::int64_t resent = 0;           // cached answers re-sent for retransmitted sensors
  std::int64_t ahead = 0;            // sensors beyond the next expected step (a gap): ignored or skipped to
  std::int64_t skipped = 0;          // steps never seen (skip_to_newest only)
  std::int64_t stale = 0;            // sensors older than the cache, or with a negative step: ignored
  std::int64_t sessions = 0;         // plant (re)starts detected
};

// Controller end: `step(const Sensors&, Actuation&)` is called exactly once per
// step, in order; its answer is cached and published. Real-time safe when the
// step function is.
template <class Sensors, class Actuation, class StepFunction, class Bus = lcm_bus>
class lockstep_controller_link {
 public:
  lockstep_controller_link(Bus& bus, const std::string& sensors_channel, std::string actuation_channel,
                           StepFunction step)
      : bus_(bus), actuation_channel_(std::move(actuation_channel)), step_(std::move(step)) {
    bus_.template subscribe<Sensors>(sensors_channel, [this](const Sensors& s, const message_info&) { on_sensors(s); });
  }

  const lockstep_controller_stats& stats() const { return stats_; }
  std::int64_t next_expected_step() const { return next_; }
  void set_gap_policy(gap_policy p) { gap_ = p; }

 private:
  struct slot {
    std::int64_t step = -1;
    std::array<std::uint8_t, 512> encoded{};
    int encoded_size = 0;
  };

  void on_sensors(const Sensors& s) {
    const std::int64_t k = s.step;
    if (k < 0) {  // never a step (a crafted or corrupt message): it would index the cache out of bounds
      ++stats_.stale;
      return;
    }
    if (next_ < 0 || k < next_ - kLockstepWindow) {
      // First contact, or a plant that restarted from a lower step: a new session.
      ++stats_.sessions;
      next_ = k;
    }
    if (k > next_ && gap_ == gap_policy::skip_to_newest) {
      ++stats_.ahead;
      stats_.skipped += k - next_;
      next_ = k;
    }
    if (k == next_) {
      Actuation a{};
      step_(s, a);
      a.answers_step = k;
      slot& sl = cache_[static_cast<int>(k % kLockstepWindow)];
      sl.step = k;
      sl.encoded_size = encode(a, sl.encoded);
      if (sl.encoded_size > 0) bus_.publish_raw(actuation_channel_.c_str(), sl.encoded.data(), sl.encoded_size);
      ++stats_.steps;
      ++next_;
      return;
    }
    if (k < next_) {
      const slot& sl = cache_[static_cast<int>(k % kLockstepWindow)];
      if (sl.step == k && sl.encoded_size > 0) {
        bus_.publish_raw(actuation_channel_.c_str(), sl.encoded.data(), sl.encoded_size);
        ++stats_.resent;
      } else {
        ++stats_.stale;
      }
      return;
    }
    ++stats_.ahead;  // k > next_: wait for the plant to retransmit the missing step
  }

  Bus& bus_;
  std::string actuation_channel_;
  StepFunction step_;
  std::array<slot, kLockstepWindow> cache_{};
  std::int64_t next_ = -1;
  gap_policy gap_ = gap_policy::wait_for_retransmit;
  lockstep_controller_stats stats_{};
};

}  // namespace relayrig::bus

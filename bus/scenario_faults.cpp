#include "bus/scenario_faults.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

namespace relayrig::bus {
namespace {

using F = scenario_fault_t;

constexpr const char* kKindNames[] = {nullptr,
                                      "sensor_offset",
                                      "sensor_gain",
                                      "sensor_stuck",
                                      "sensor_noise",
                                      "message_drop",
                                      "message_duplicate",
                                      "message_latency",
                                      "controller_silent",
                                      "open_phase",
                                      "dc_link_step",
                                      "load_torque_step"};
constexpr int kKinds = static_cast<int>(std::size(kKindNames));
constexpr const char* kSignalNames[] = {"none", "ia", "ib", "ic", "currents", "angle", "vdc"};
constexpr int kSignals = static_cast<int>(std::size(kSignalNames));
constexpr const char* kWhenNames[] = {"armed", "speed_above", "current_above"};

// %.17g: the value exactly as it came, so that a refusal shows what was sent.
std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string field(int index, const char* name) { return "faults[" + std::to_string(index) + "]." + name; }

// The range of a sensor fault's value on `signal`: [lo, hi] (hi excluded when open_hi).
struct value_range {
  double lo, hi;
  bool open_hi;
  const char* unit;
};

value_range sensor_range(std::int8_t kind, std::int8_t signal) {
  const bool angle = signal == F::SIGNAL_ANGLE;
  const char* unit = angle ? "rad" : signal == F::SIGNAL_VDC ? "V" : "A";
  constexpr double k2pi = 2 * std::numbers::pi;
  switch (kind) {
    case F::KIND_SENSOR_OFFSET: return angle ? value_range{-k2pi, k2pi, false, unit} : value_range{-1000, 1000, false, unit};
    case F::KIND_SENSOR_GAIN: return {-10, 10, false, "(a ratio)"};
    case F::KIND_SENSOR_STUCK: return angle ? value_range{0, k2pi, true, unit} : value_range{-1000, 1000, false, unit};
    default: return angle ? value_range{0, std::numbers::pi, false, "rad rms"}
                          : value_range{0, 1000, false, signal == F::SIGNAL_VDC ? "V rms" : "A rms"};
  }
}

std::string expected_range(const value_range& r) {
  return "expected a value in [" + number(r.lo) + ", " + number(r.hi) + (r.open_hi ? ")" : "]") + " " + r.unit;
}

}  // namespace

const char* fault_kind_name(std::int8_t kind) { return kind > 0 && kind < kKinds ? kKindNames[kind] : nullptr; }
const char* fault_signal_name(std::int8_t signal) {
  return signal >= 0 && signal < kSignals ? kSignalNames[signal] : nullptr;
}
const char* fault_when_name(std::int8_t when) {
  return when >= 0 && when < static_cast<int>(std::size(kWhenNames)) ? kWhenNames[when] : nullptr;
}

int fault_kind_of(std::string_view name) {
  for (int k = 1; k < kKinds; ++k)
    if (name == kKindNames[k]) return k;
  return -1;
}

int fault_signal_of(std::string_view name) {
  for (int k = 0; k < kSignals; ++k)
    if (name == kSignalNames[k]) return k;
  return -1;
}

bool is_sensor_fault(std::int8_t kind) { return kind >= F::KIND_SENSOR_OFFSET && kind <= F::KIND_SENSOR_NOISE; }
bool is_message_fault(std::int8_t kind) { return kind >= F::KIND_MESSAGE_DROP && kind <= F::KIND_CONTROLLER_SILENT; }

std::string fault_refusal(const scenario_fault_t& f, int i) {
  const char* kind = fault_kind_name(f.kind);
  if (!kind)
    return field(i, "kind") + ": expected 1..11 (sensor_offset .. load_torque_step), got " + std::to_string(f.kind);
  const std::string of = std::string(" for ") + kind;
  // signal
  const bool phase = f.signal >= F::SIGNAL_IA && f.signal <= F::SIGNAL_IC;
  const bool sensor_signal = f.signal >= F::SIGNAL_IA && f.signal <= F::SIGNAL_VDC;
  const char* signal = fault_signal_name(f.signal);
  const std::string got_signal = signal ? std::string("'") + signal + "'" : std::to_string(f.signal);
  if (is_sensor_fault(f.kind) && !sensor_signal)
    return field(i, "signal") + ": expected ia, ib, ic, currents, angle or vdc" + of + ", got " + got_signal;
  if (f.kind == F::KIND_OPEN_PHASE && !phase)
    return field(i, "signal") + ": expected ia, ib or ic (the open phase)" + of + ", got " + got_signal;
  if (!is_sensor_fault(f.kind) && f.kind != F::KIND_OPEN_PHASE && f.signal != F::SIGNAL_NONE)
    return field(i, "signal") + ": expected none" + of + ", got " + got_signal;
  // value
  const std::string value = field(i, "value") + ": ";
  const std::string got = ", got " + number(f.value);
  if (!std::isfinite(f.value)) return value + "expected a finite number" + of + got;
  if (is_sensor_fault(f.kind)) {
    const value_range r = sensor_range(f.kind, f.signal);
    if (f.value < r.lo || f.value > r.hi || (r.open_hi && f.value == r.hi))
      return value + expected_range(r) + of + " on " + signal + got;
  } else {
    switch (f.kind) {
      case F::KIND_MESSAGE_DROP:
      case F::KIND_MESSAGE_DUPLICATE:
        if (f.value < 0 || f.value > 1) return value + "expected a probability in [0, 1]" + of + got;
        break;
      case F::KIND_MESSAGE_LATENCY:
        if (f.value < 1 || f.value > kMaxFaultLatencySteps || f.value != std::floor(f.value))
          return value + "expected a whole number of control periods in [1, " + std::to_string(kMaxFaultLatencySteps) +
                 "]" + of + got;
        break;
      case F::KIND_CONTROLLER_SILENT:
      case F::KIND_OPEN_PHASE:
        if (f.value != 0) return value + "expected 0 (the kind takes no value)" + of + got;
        break;
      case F::KIND_DC_LINK_STEP:
        if (std::abs(f.value) > 10000) return value + "expected a change in [-10000, 10000] V" + of + got;
        break;
      case F::KIND_LOAD_TORQUE_STEP:
        if (std::abs(f.value) > 1000) return value + "expected a torque in [-1000, 1000] N m" + of + got;
        break;
      default: break;
    }
  }
  // trigger
  if (!std::isfinite(f.at_s) || f.at_s < 0 || f.at_s > 1e6)
    return field(i, "at_s") + ": expected a time in [0, 1e6] s, got " + number(f.at_s);
  if (!fault_when_name(f.when))
    return field(i, "when") + ": expected 0 (armed), 1 (speed_above) or 2 (current_above), got " +
           std::to_string(f.when);
  const std::string threshold = field(i, "threshold") + ": ";
  if (!std::isfinite(f.threshold)) return threshold + "expected a finite number, got " + number(f.threshold);
  if (f.when == F::WHEN_ARMED && f.threshold != 0)
    return threshold + "expected 0 without a condition (when = armed), got " + number(f.threshold);
  if (f.when == F::WHEN_SPEED_ABOVE && (f.threshold < 0 || f.threshold > 1e5))
    return threshold + "expected a speed in [0, 1e5] rad/s, got " + number(f.threshold);
  if (f.when == F::WHEN_CURRENT_ABOVE && (f.threshold < 0 || f.threshold > 1e4))
    return threshold + "expected a current in [0, 1e4] A, got " + number(f.threshold);
  return {};
}

std::string scenario_faults_refusal(const scenario_t& s) {
  if (s.num_faults < 0 || s.num_faults > kMaxScenarioFaults)
    return "num_faults: expected 0.." + std::to_string(kMaxScenarioFaults) + ", got " + std::to_string(s.num_faults);
  for (int i = 0; i < s.num_faults; ++i)
    if (std::string r = fault_refusal(s.faults[i], i); !r.empty()) return r;
  return {};
}

std::string describe_fault(const scenario_fault_t& f) {
  const char* kind = fault_kind_name(f.kind);
  std::string d = kind ? kind : "kind " + std::to_string(f.kind);
  if (f.signal != F::SIGNAL_NONE) {
    const char* signal = fault_signal_name(f.signal);
    d += " ";
    d += signal ? signal : std::to_string(f.signal);
  }
  if (f.kind != F::KIND_CONTROLLER_SILENT && f.kind != F::KIND_OPEN_PHASE) {
    char b[32];
    std::snprintf(b, sizeof b, " %.6g", f.value);
    d += b;
  }
  return d;
}

}  // namespace relayrig::bus

#pragma once
// What the emulated firmware is built for, and what it accepts as a command.
#include <array>
#include <cstdint>
#include <string>

#include "firmware/firmware_id.hpp"
#include "relayrig/ctrl_command_t.hpp"

namespace relayrig::firmware {

struct controller_config {
  double current_sample_time_s = 80e-6;  // T_s of the current loop (seed 1 section 4.2)
  int speed_loop_divider = 50;           // speed loop every 50 current periods = 4 ms
  int pole_pairs = 10;                   // nameplate value the firmware is built with
  // Angle advance applied in the inverse Park transform, in periods of the
  // current loop: 1.5 compensates the one-period converter delay plus half a
  // period of the PWM average.
  double angle_advance_periods = 1.5;
  // A deliberate defect (rig ctrl --defect; firmware/firmware_id.hpp), none in a correct build.
  firmware_defect defect = firmware_defect::none;
};

// The speed loop's relay test first brings the shaft to its operating speed and
// measures the current that holds it (firmware/controller.cpp): its record
// starts at most this many speed periods after the command (docs/lcm-contract.md,
// "Test record"). 4 s at 4 ms: an unloaded shaft reaches speed in tens of ms.
inline constexpr int kSpeedRelayMaxApproachPeriods = 1000;

// The sensor calibration in force (docs/lcm-contract.md, "Calibration"): what the
// firmware subtracts from its readings. Zero until MODE_CALIBRATE_CURRENTS and
// MODE_ALIGN_ANGLE have run; kept across commands and plant resets (a DSP keeps
// its calibration in RAM until it restarts).
struct sensor_calibration {
  std::array<double, 3> current_offset_a{};  // [A] phase-current readings a, b, c at zero current
  double angle_offset_rad = 0.0;             // [rad] electrical: the resolver's reading at the d axis
};

// Fewest samples a preparation mode (MODE_CALIBRATE_CURRENTS, MODE_ALIGN_ANGLE)
// averages over: its record_samples.
inline constexpr int kMinCalibrationSamples = 64;

// Longest lease a command may ask for [s] (ctrl_command_t.lease_s).
inline constexpr double kMaxLeaseS = 60.0;

// Why a command was refused: "<field>: <what was expected>", empty if valid.
std::string validate(const ctrl_command_t& command);
// The same, and what needs the firmware's sample time: the Smith predictor's
// dead time in samples (ctrl_command_t.smith_model_dead_time_s). The command
// gate's check.
std::string validate(const ctrl_command_t& command, const controller_config& config);

// "disabled", "closed loop", "relay", "step" for ctrl_command_t.MODE_* ("?" otherwise), for states and logs.
const char* mode_name(std::int8_t mode);

// The settings before any command: disabled, unit limits.
ctrl_command_t initial_command();

}  // namespace relayrig::firmware

#pragma once
// The contract of injected faults (scenario_fault_t, docs/lcm-contract.md,
// "Injected faults"): the names of kinds, signals and conditions as the JSON
// form and the plant's record spell them, and the check of one scenario's
// faults that every sender and the plant apply alike. Not real-time: the
// refusal is a std::string (the plant checks on its housekeeping thread).
#include <cstdint>
#include <string>
#include <string_view>

#include "relayrig/scenario_fault_t.hpp"
#include "relayrig/scenario_t.hpp"

namespace relayrig::bus {

// Size of scenario_t.faults and of plant_status_t's fault record.
inline constexpr int kMaxScenarioFaults = 16;
// Longest message_latency [control periods] (the plant keeps that many sensor samples).
inline constexpr int kMaxFaultLatencySteps = 64;

// "sensor_gain", "currents", "speed_above", ...; nullptr for a number that is none.
const char* fault_kind_name(std::int8_t kind);
const char* fault_signal_name(std::int8_t signal);  // "none" for SIGNAL_NONE
const char* fault_when_name(std::int8_t when);      // "armed", "speed_above", "current_above"
// The number of a name; -1 when it is none.
int fault_kind_of(std::string_view name);
int fault_signal_of(std::string_view name);

bool is_sensor_fault(std::int8_t kind);
bool is_message_fault(std::int8_t kind);  // drop, duplicate, latency (and controller_silent: the link too)

// Why fault `index` of a scenario cannot be applied, as
// "faults[<index>].<field>: expected <what>, got <value>", or "" when it can.
// Knows nothing of the plant (plantsim adds what a given plant cannot do).
std::string fault_refusal(const scenario_fault_t& f, int index);

// The same for a whole scenario's fault part: num_faults in [0, 16] and each
// fault in force; "" when every one can be applied.
std::string scenario_faults_refusal(const scenario_t& s);

// "sensor_gain currents 0.5" / "controller_silent": what a fault does, for records.
std::string describe_fault(const scenario_fault_t& f);

}  // namespace relayrig::bus

#pragma once
// `rig analyze LOG`: seed 1's relay analysis of a recorded campaign, offline
// (docs/accept.md, "Recordings"). The LCM log a campaign recorded
// (rig/recording.hpp) holds what the rig said: each relay test's record block
// by block (RECORD), the settings the controller acknowledged for it
// (CTRL_ACK), the plant's ground truth and status, and the campaign's own
// events (EVENTS: its request, and where each point's tests begin). The same
// campaign engine (tuner::run_relay_campaign) runs over them with a runner
// that reads each test from the log instead of arming it, and the same
// functions make each point (rig/relay_point.hpp) and its JSON
// (rig/campaign_json.hpp): the points, designs and validations come out as the
// live run printed them. Seed 2's designs and relay auto-ranging are not
// re-run (their tests are in the log; their figures are in the live output).
#include <nlohmann/json.hpp>

#include <stdexcept>
#include <string>

namespace relayrig::rig {

// A log that cannot be analysed: the message names the file and what is wrong
// ("'run.lcmlog': truncated: ...", "... no relay test ...").
struct recording_error : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// {"log", "events", "campaigns": [{"campaign_id", "rig_id", "request", "points", "stages", "chosen", ...}]}:
// each recorded campaign as `rig tune` prints it (rig/campaign_json.hpp,
// campaign_output_json, without the wall time), with its status and losses
// from its campaign_finished event. Throws recording_error.
nlohmann::json analyze_recording(const std::string& path);

// The same as a readable table: per campaign, per point, its period, the
// describing-function and Fourier estimates, and each design.
std::string analysis_text(const nlohmann::json& analysis);

}  // namespace relayrig::rig

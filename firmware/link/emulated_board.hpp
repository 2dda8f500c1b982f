#pragma once
// The project's emulated firmware (firmware/controller.hpp) behind the C link (fw_link.h), as a
// board would run it: one thread, the control step called by the link in lockstep, commands taken
// between steps and acknowledged through the link, test-record blocks sent as they fill. Converts
// between the C types of the link (relayrig_phase_sensors_t, ...) and the C++ types of the
// firmware (relayrig::phase_sensors_t, ...), field by field, without allocating.
#include <cstdint>
#include <string>

#include "firmware/config.hpp"
#include "firmware/controller.hpp"
#include "firmware/link/fw_link.h"

namespace relayrig::fwlink {

class emulated_board {
 public:
  // `transmit`/`transport`: rrlink_udp_transmit with an rrlink_udp_tx, or rrlink_serial_transmit with an
  // rrlink_serial_tx. `skip_gaps`: the plant is paced by the wall clock (rig ctrl --realtime).
  // Throws std::invalid_argument naming the rig id if it is invalid.
  emulated_board(const firmware::controller_config& config, const std::string& rig_id, rrlink_transmit_fn transmit,
                 void* transport, bool skip_gaps);
  emulated_board(const emulated_board&) = delete;
  emulated_board& operator=(const emulated_board&) = delete;

  rrlink_fw& link() { return link_; }
  const rrlink_fw& link() const { return link_; }
  const firmware::controller& controller() const { return controller_; }
  std::int64_t steps() const { return link_.phase.stats.steps + link_.scalar.stats.steps; }
  std::int64_t refused() const { return refused_; }

 private:
  static void step_phase(void* self, const relayrig_phase_sensors_t* in, relayrig_phase_actuation_t* out);
  static void step_scalar(void* self, const relayrig_scalar_sensors_t* in, relayrig_scalar_actuation_t* out);
  static void command(void* self, const relayrig_ctrl_command_t* command);
  void send_record_if_ready();

  firmware::controller controller_;
  rrlink_fw link_{};
  relayrig_test_record_t record_{};
  std::int64_t refused_ = 0;
};

}  // namespace relayrig::fwlink

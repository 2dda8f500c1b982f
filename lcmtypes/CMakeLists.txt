# The message contract of the rig (docs/lcm-contract.md). C++ headers are
# generated at build time into the build tree.
relayrig_add_lcm_types(relayrig_lcmtypes PACKAGE relayrig TYPES
  heartbeat_t.lcm
  bus_auth_t.lcm
  phase_sensors_t.lcm
  scalar_sensors_t.lcm
  phase_actuation_t.lcm
  scalar_actuation_t.lcm
  ctrl_command_t.lcm
  ctrl_ack_t.lcm
  test_record_t.lcm
  scenario_fault_t.lcm
  scenario_t.lcm
  plant_status_t.lcm
  ground_truth_t.lcm
  telemetry_t.lcm
  tuning_event_t.lcm)

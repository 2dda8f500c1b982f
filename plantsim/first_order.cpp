#include "plantsim/first_order.hpp"

#include <stdexcept>
#include <string>

namespace relayrig::plantsim {
namespace {

control::zoh_plant discretised(const plant_config& c) {
  try {
    const control::zoh_plant zp = control::discretize_zoh(c.first_order, c.sample_time_s);
    if (!control::delay_line::fits(zp.delay_samples))
      throw std::invalid_argument("dead_time_s: expected below " + std::to_string(control::kMaxDelaySamples + 1) +
                                  " sample periods, got " +
                                  std::to_string(c.first_order.dead_time_s / c.sample_time_s));
    return zp;
  } catch (const std::invalid_argument& e) {
    throw preset_error(c.name + ": " + e.what());
  }
}

}  // namespace

first_order_plant::first_order_plant(const plant_config& c) : plant_(discretised(c)) {}

void first_order_plant::reset() {
  // The step counter goes on (docs/lcm-contract.md, lockstep rule 5).
  plant_.reset();
}

void first_order_plant::step(double u) {
  plant_.step(u);
  ++step_;
}

}  // namespace relayrig::plantsim

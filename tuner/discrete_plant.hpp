#pragma once
// The exact zero-order-hold discretisation of k/(s + p) e^{-H s} (modified
// z-transform, one rounding rule for H in samples) lives in control/zoh_plant.hpp;
// the tuner uses it under its own namespace.
#include "control/zoh_plant.hpp"
#include "tuner/plant.hpp"

namespace relayrig::tuner {

using control::discretize_zoh;
using control::zoh_plant;
using control::zoh_response;

}  // namespace relayrig::tuner

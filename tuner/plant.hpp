#pragma once
// The tuner's plant, gain and Nyquist-point vocabulary, defined once in control/
// (docs/control.md) and shared with the firmware and plantsim:
//   first_order_plant  k/(s + p) e^{-h s} (seed 1 eq. 3, seed 2 eq. 2),
//   pi_gains           K_p + K_i/s = K_p (1 + 1/(T_i s)) (seed 1 eq. 2),
//   nyquist_point      a point of the plant's Nyquist curve (seed 1 eq. 13).
#include "control/first_order_plant.hpp"
#include "control/nyquist_point.hpp"
#include "control/pi_gains.hpp"

namespace relayrig::tuner {

using control::first_order_plant;
using control::nyquist_point;
using control::pi_gains;

}  // namespace relayrig::tuner

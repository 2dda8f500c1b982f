#include "control/smith_predictor.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "control/delay_line.hpp"

namespace relayrig::control {

smith_model discretize_smith_model(const first_order_plant& fitted, double ts) {
  first_order_plant free = fitted;
  free.dead_time_s = 0.0;
  const zoh_plant delay_free = discretize_zoh(free, ts);  // validates T_s, k and p, naming them
  // zoh_plant's rounding rule: within 1e-9 samples of a whole number (here 0) is that number.
  double samples = smith_model_delay_samples(fitted.dead_time_s, ts);
  if (samples < 0.0 && samples > -1e-9) samples = 0.0;
  if (!(samples >= 0.0) || !(samples <= kMaxDelaySamples + 1e-9)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "%.17g..%.17g s, got %.17g", 0.5 * ts, (0.5 + kMaxDelaySamples) * ts,
                  fitted.dead_time_s);
    throw std::invalid_argument("dead_time_s: expected T_s/2 + 0.." + std::to_string(kMaxDelaySamples) +
                                " T_s (the fitted dead time includes the hold's T_s/2) = " + buf);
  }
  first_order_plant delayed = fitted;
  delayed.dead_time_s = samples * ts;
  return {delay_free, discretize_zoh(delayed, ts)};
}

}  // namespace relayrig::control

#pragma once
// The Smith predictor (seed 2 section III) as the firmware runs it on a sampled
// loop: the PI acts on
//   e[n] = r[n] - (y[n] + y_m0[n] - y_md[n]),
// where y_m0 is the output of the delay-free model and y_md that of the model
// with its dead time, both driven by the controller's output after its limits
// (what the plant is given). With a perfect model y = y_md, so the PI sees the
// delay-free model's output and the dead time leaves the loop; a disturbance
// reaches the PI through y - y_md.
//
// The model is the first-order-plus-dead-time model fitted to the relay tests'
// points (tuner/model_fit.hpp), k/(s + p) e^{-h s}. That fit is the continuous
// equivalent of the sampled loop, whose zero-order hold delays by T_s/2 on
// average: its h includes that T_s/2. The sampled loop's own dead time is
// therefore h - T_s/2, and the firmware runs the exact ZOH discretisation
// (control/zoh_plant.hpp, modified z-transform) of
//   delay-free  k/(s + p)                  y_m0[n+1] = a y_m0[n] + k phi(T_s) u[n]
//   delayed     k/(s + p) e^{-(h - T_s/2) s}   two input taps u[n-d], u[n-d-1]
// with (h - T_s/2)/T_s = d + theta. Real-time safe once configured: fixed
// buffers (the delay lines' kMaxDelaySamples), no allocation, no locks.
#include "control/first_order_plant.hpp"
#include "control/zoh_plant.hpp"

namespace relayrig::control {

// The two sampled models of a fitted k/(s + p) e^{-h s} at T_s.
struct smith_model {
  zoh_plant delay_free;  // k/(s + p)
  zoh_plant delayed;     // k/(s + p) e^{-(h - T_s/2) s}
};

// The whole samples of (h - T_s/2)/T_s by zoh_plant's rounding rule; negative
// when h < T_s/2. For validation: a model fits the predictor's delay line
// when 0 <= this <= kMaxDelaySamples.
inline double smith_model_delay_samples(double fitted_dead_time_s, double sample_time_s) {
  return (fitted_dead_time_s - 0.5 * sample_time_s) / sample_time_s;
}

// Throws std::invalid_argument naming the field and the value if T_s <= 0, k
// or p is not finite, or h - T_s/2 is negative or beyond kMaxDelaySamples
// samples (a dead time within 1e-9 samples below T_s/2 is T_s/2). Not real-time
// (exp; validation composes strings only when it throws).
smith_model discretize_smith_model(const first_order_plant& fitted, double sample_time_s);

class smith_predictor {
 public:
  // Sets the models and resets them to rest (every past input 0). Real-time
  // safe for a model discretize_smith_model returned (no allocation).
  void configure(const smith_model& model) {
    delay_free_.reset_to(model.delay_free);
    delayed_.reset_to(model.delayed);
  }
  void reset() {
    delay_free_.reset();
    delayed_.reset();
  }
  // y + y_m0 - y_md: what the PI compares with the reference at this sample.
  double corrected_output(double measured) const { return measured + delay_free_.output() - delayed_.output(); }
  // The controller's output after the limits, held over this sample: both models move to the next.
  void hold(double u) {
    delay_free_.step(u);
    delayed_.step(u);
  }
  double delay_free_output() const { return delay_free_.output(); }
  double delayed_output() const { return delayed_.output(); }

 private:
  zoh_first_order delay_free_{zoh_plant{}};
  zoh_first_order delayed_{zoh_plant{}};
};

}  // namespace relayrig::control

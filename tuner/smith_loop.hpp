#pragma once
// The predicted step of the firmware's sampled loop with the Smith predictor
// (seed 2 section III, as firmware/controller.cpp runs it): the Tustin PI
// (control/pi_controller.hpp) on e[n] = r - (y[n] + y_m0[n] - y_md[n]), the
// predictor's models the ZOH discretisation of the fitted model k/(s + p)
// e^{-h s} with the sampled dead time h - T_s/2 (control/smith_predictor.hpp),
// on a sampled plant. Two uses, never mixed:
//   on the fitted model  the plant is the model's own sampled form: what the
//                        tuner knows (a perfect model: the dead time leaves the loop);
//   on the true plant    the plant's exact sampled form with its own dead time
//                        (ground truth: scored, never used to tune), the model
//                        mismatch included.
// The response is read on the samples, as the rig's step record is
// (rig/step_metrics.hpp: the same tuner::measure_unit_step).
#include <optional>

#include "tuner/closed_loop.hpp"
#include "tuner/plant.hpp"

namespace relayrig::tuner {

struct smith_loop_prediction {
  // Every root of the sampled loop's characteristic polynomial inside the unit
  // circle, the model's pole included (the predictor runs it open loop).
  bool stable = false;
  step_figures step;        // of the unit reference step over the horizon (when stable)
  time_response response;   // y[n], u[n] at t = n T_s, n = 0..horizon/T_s
};

// `sampled_plant`: k/(s + p) e^{-H s} with H the sampled loop's own dead time
// (its ZOH discretisation is what the controller sees: a machine's converter
// delay, a first-order preset's dead time). `fitted_model`: the relay tests'
// fit, whose dead time includes the hold's T_s/2. Throws std::invalid_argument
// (naming the field) if the model does not fit the predictor
// (control::discretize_smith_model) or a dead time exceeds kMaxDelaySamples.
smith_loop_prediction predict_smith_loop(const first_order_plant& fitted_model, const first_order_plant& sampled_plant,
                                         const pi_gains& gains, double sample_time_s, double horizon_s);

// The same on the fitted model itself: the plant is the model with the dead
// time h - T_s/2, the sampled loop the fit describes.
smith_loop_prediction predict_smith_loop_on_model(const first_order_plant& fitted_model, const pi_gains& gains,
                                                  double sample_time_s, double horizon_s);

}  // namespace relayrig::tuner

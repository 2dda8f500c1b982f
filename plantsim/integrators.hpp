// Fixed-step integrators, separate from the models and templated on them
// (Drake style). A model provides
//   State derivative(const State&, const Input&, double t) const.
// Real-time safe when the model's derivative is (fixed-size states only).
#pragma once

namespace relayrig::plantsim {

/// Classical fourth-order Runge-Kutta step of size h with the input held
/// (zero-order hold, as the inverter holds its command over the period).
/// Local error O(h^5), global O(h^4): halving h divides the error by ~16.
template <class Model, class State, class Input>
State rk4_step(const Model& model, const State& x, const Input& u, double t, double h) {
  const State k1 = model.derivative(x, u, t);
  const State k2 = model.derivative(x + (0.5 * h) * k1, u, t + 0.5 * h);
  const State k3 = model.derivative(x + (0.5 * h) * k2, u, t + 0.5 * h);
  const State k4 = model.derivative(x + h * k3, u, t + h);
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

/// Explicit Euler, for comparison in tests only (global error O(h)).
template <class Model, class State, class Input>
State euler_step(const Model& model, const State& x, const Input& u, double t, double h) {
  return x + h * model.derivative(x, u, t);
}

}  // namespace relayrig::plantsim

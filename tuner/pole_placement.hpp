#pragma once
// Seed 2: PI gains for a first-order plant with dead time by dominant pole
// placement. The closed loop's characteristic equation (seed 2 eq. 7)
//   T_m s^2 + s + K_m (K_p s + K_i) e^{-hs} = 0
// is the delay equation dx/dt = A x(t) + A_d x(t - h) of eqs. 8-9, whose
// spectrum is written with the matrix Lambert W (eqs. 10-13):
//   W_k(A_d h Q) e^{W_k(A_d h Q) + A h} = A_d h          (eq. 12)
//   S_k = W_k(A_d h Q)/h + A                             (eq. 13)
// The gains put the eigenvalues of S at lambda = -zeta omega_n +- j omega_n sqrt(1 - zeta^2).
#include <complex>
#include <optional>
#include <string>
#include <vector>

#include "tuner/lambert_w.hpp"
#include "tuner/plant.hpp"

namespace relayrig::tuner {

// The poles a (zeta, omega_n) pair asks for; for zeta >= 1 both are real.
struct desired_poles {
  std::complex<double> first;   // Im >= 0 (the faster real pole last for zeta > 1)
  std::complex<double> second;  // conj(first) for zeta < 1
  bool complex_pair = true;
};
desired_poles poles_for(double zeta, double omega_n_rad_s);

// Relative residual of the characteristic equation at s for gains (kp, ki):
// |f(s)| divided by its largest term. A design is accepted only if this is
// below the tolerance at every assigned pole: both real and imaginary parts
// count (a solve that only enforced real parts is spurious and is rejected).
double pole_assignment_residual(const first_order_plant& plant, double kp, double ki, std::complex<double> s);

// Direct solution: f(lambda) = 0 is linear in (K_p, K_i) (two real equations for
// a complex lambda; f = f' = 0 for a double real pole; f(l1) = f(l2) = 0 for two
// real poles). Empty if the system is singular.
std::optional<pi_gains> direct_pole_placement(const first_order_plant& plant, double zeta, double omega_n_rad_s);

// The matrix Lambert W solve of eqs. 12-13 for Q and the gains.
struct lambert_w_solve {
  bool converged = false;
  pi_gains gains;
  matrix2c q = matrix2c::Identity();  // one solution Q (eq. 12 fixes only A_d Q's second row)
  int branch = 0;           // branch k used on the non-zero eigenvalue of A_d h Q
  double eq12_residual = 0.0;  // backward error ||W e^{W + A h} - A_d h|| / (||W|| ||e^{W + A h}|| + ||A_d h||)
  double eigen_residual = 0.0; // trace and determinant of S_k against the desired poles, relative
  // (|W| |e^{W + A h}| / |A_d h|) cond(Q): digits lost in forming A_d h from eq. 12 and
  // in checking W_k(A_d h Q) = W; tolerances scale with it (1e-14 times, within [1e-10, 1e-6]).
  double condition = 1.0;
};
// Because the first row of A_d is zero, W_k(A_d h Q) has a zero first row and eq. 13
// makes S a companion matrix fixed by the desired poles; W = h (S - A) follows,
// and eq. 12 becomes linear in A_d (hence in K_p, K_i). Q = e^{-Sh} e^{(S-A)h}
// then solves W e^W = A_d h Q, and the branch k on A_d h Q's non-zero eigenvalue
// that returns this W is reported (converged = false if none of 0, -1, 1 does).
lambert_w_solve solve_lambert_w_equations(const first_order_plant& plant, double zeta, double omega_n_rad_s);

struct pole_placement_design {
  pi_gains gains;
  desired_poles assigned;
  double assignment_residual = 0.0;       // max relative residual at the assigned poles
  lambert_w_solve lambert_w;              // the eqs. 12-13 solve that agreed with the direct one
  double gains_agreement = 0.0;           // max relative |gain difference| between the two solves
  std::vector<std::complex<double>> rightmost;  // independent root finder, Im >= 0, Re descending
  bool dominant = false;                  // the assigned pole(s) are the rightmost roots
};

struct pole_placement_outcome {
  std::optional<pole_placement_design> design;
  std::string failure;  // why there is no design (set iff !design)
};

// The full seed 2 design: direct and Lambert W solves, both checked by the complex residual and against each other, then
// dominance verified with rightmost_roots (never trusted from the branch index:
// A_d h Q always has the eigenvalue 0, so branches do not enumerate roots).
// Requires plant.dead_time_s > 0, zeta > 0, omega_n > 0 (caller validates).
pole_placement_outcome design_lambert_w_pi(const first_order_plant& plant, double zeta, double omega_n_rad_s,
                                           int rightmost_count = 4);

}  // namespace relayrig::tuner

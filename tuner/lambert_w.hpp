#pragma once
// Lambert W function: every branch W_k of w e^w = z on the complex plane (seed 2
// eq. 1), and functions of 2x2 matrices by Sylvester's formula, enough for the
// matrix Lambert W of seed 2 eqs. 11-13 (x = [y, y'] has two states).
// Branch conventions follow Corless et al. 1996 ("On the Lambert W function"):
// W_0 and W_{-1} are real on [-1/e, inf) and [-1/e, 0); cuts are closed
// counter-clockwise (a value on a cut is the limit from above).
#include <Eigen/Core>
#include <array>
#include <complex>
#include <functional>
#include <optional>

namespace relayrig::tuner {

using complex_d = std::complex<double>;

// W_k(z) by Halley iteration from a branch-specific first guess (branch-point
// series near -1/e, Pade-like guess near 0 on k = 0, asymptotic logarithms
// elsewhere). Empty when the value does not exist (W_k(0) for k != 0) or the
// iteration fails to converge. Pure, allocation-free, real-time safe.
std::optional<complex_d> lambert_w(complex_d z, int k = 0);

// Which branch a solution w of w e^w = z lies on, from the w-plane regions that
// seed 2 (section II) quotes: the curves -eta cot eta + i eta separate the
// branches, and (-inf, -1] separates W_{-1} from W_1.
int lambert_w_branch_of(complex_d w);

using matrix2c = Eigen::Matrix2cd;

// f(M) for a 2x2 matrix by Sylvester's formula: with eigenvalues mu1 != mu2,
// f(M) = f(mu1) (M - mu2 I)/(mu1 - mu2) + f(mu2) (M - mu1 I)/(mu2 - mu1);
// for (near-)coincident eigenvalues the confluent form f(mu) I + f'(mu) (M - mu I).
// f returns empty when undefined at an eigenvalue; then the result is empty.
using scalar_function = std::function<std::optional<complex_d>(complex_d)>;
std::optional<matrix2c> matrix_function_2x2(const matrix2c& m, const scalar_function& f,
                                            const scalar_function& f_prime);

// Eigenvalues of a 2x2 matrix from its characteristic polynomial.
std::array<complex_d, 2> eigenvalues_2x2(const matrix2c& m);

// Matrix Lambert W: W with W e^W = M, taking branch k_for_eigenvalue[i] on the
// eigenvalue of M at index i of eigenvalues_2x2(M) (Corless, Ding, Higham,
// Jeffrey 2007: solutions of S e^S = A need not use one branch throughout).
// Empty when a branch is undefined on an eigenvalue (W_k(0) for k != 0: this is
// why the zero eigenvalue of A_d h Q in seed 2 forces branch 0 there).
std::optional<matrix2c> matrix_lambert_w(const matrix2c& m, int k = 0);
std::optional<matrix2c> matrix_lambert_w(const matrix2c& m, std::array<int, 2> k_for_eigenvalue);

// e^M of a 2x2 complex matrix (Sylvester's formula, exact up to rounding).
matrix2c matrix_exp_2x2(const matrix2c& m);

}  // namespace relayrig::tuner

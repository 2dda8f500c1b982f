#pragma once
// Seed 1 Table 1 as printed (first-order plant K/(s + p) e^{-s T_d}, phi_m =
// 60 deg, inserted delays tau = 80..720 us = 1, 3, 5, 7, 9 samples of 80 us):
// the relay periods 2 pi / (omega T_s) and the describing-function phases
// phi_omega. The phases carry 4 decimals and the paper's own rounding of T_f:
// a table matches them within kSeed1Table1PhaseTolRad.
namespace relayrig::testing {
inline constexpr int kSeed1Table1Periods[] = {16, 24, 32, 40, 46};
inline constexpr double kSeed1Table1Phases[] = {-1.8293, -1.6377, -1.5794, -1.5588, -1.4842};
inline constexpr double kSeed1Table1PhaseTolRad = 0.005;
}  // namespace relayrig::testing

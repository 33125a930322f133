#pragma once
// A cube root for the per-pixel CIELAB path (core/color/fast_lab.h): inline, and about twice as
// fast as glibc's cbrt (`skinstudio bench --filter util.cbrt`; figures in docs/accuracy.md).
//
// Method: x = m·2^e with m in [1, 2) and e = 3q + s (s in {0, 1, 2}) taken from the bits, so the
// work is on mm = m·2^s in [1, 8) (exact) and the result is scaled by 2^q (exact). An initial
// r ≈ mm^(-1/3) from a degree-4 polynomial in m (interpolation at Chebyshev nodes, relative error
// 4.5e-5) times 2^(-s/3); one third-order division-free step r ← r·(1 + h/3 + 2h²/9) with
// h = 1 − mm·r³ (error about 5e-13); then y = mm·r² and one Newton step on y, y + (mm − y³)·r²/3,
// whose only error left is the rounding of y³ in the residual. No division, no table but three
// constants, no call.
//
// Exactness contract (tests/test_color.cpp; `skinstudio bench --filter util.cbrt`):
// - for every float x in [(6/29)³, 4] — every value for which CIELAB's f(t) takes the cube
//   root, up to four times the white — (float)fastCbrt(x) == (float)std::cbrt(x): tested
//   exhaustively, bit pattern by bit pattern (74 million values), by the test; beyond 4 and
//   below (6/29)³ on a dense stride by the test, and for every float from 0 to infinity
//   (2.1e9 values) by the full bench, which finds none differing either;
// - in double it is faithful: measured at most 0.96 ulp from the exact cube root (correctly
//   rounded for about 89% of inputs). glibc 2.36's cbrt is up to 3.3 ulp off (47% correctly
//   rounded; 2.8 over the floats CIELAB uses), so the two agree bit for bit on about half of the
//   inputs and differ by a few ulp (3 over those floats, 4 seen over all doubles; L*, a*, b*
//   move by up to about 3e-13 against std::cbrt's);
// - zero, subnormals, infinities and NaN go to std::cbrt, so they are exactly its results;
//   negative x gives −fastCbrt(−x), as std::cbrt does.
// The arithmetic is plain IEEE double (no fused multiply-add on the x86-64 baseline the project
// builds for; the tests would show a build that contracts to FMA breaking the contract).
#include <bit>
#include <cmath>
#include <cstdint>

namespace skin {

inline double fastCbrt(double x) {
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(x);
  const std::uint64_t biased = (bits >> 52) & 0x7ff;
  // Zero and subnormals (biased exponent 0), infinities and NaN (0x7ff): the library's answer.
  if (biased - 1 >= 0x7fe) return std::cbrt(x);
  constexpr std::uint64_t kMantissa = 0x000fffffffffffffULL;
  // e + 3·1023 = 3·(q + 1023) + s with e = biased − 1023: both quotient and rest non-negative.
  const auto shifted = static_cast<std::uint32_t>(biased) + 2046u;
  const std::uint32_t qBiased = shifted / 3u, s = shifted - 3u * qBiased;
  const double m = std::bit_cast<double>((bits & kMantissa) | 0x3ff0000000000000ULL);
  const double mm = std::bit_cast<double>((bits & kMantissa) | (std::uint64_t{1023u + s} << 52));
  // 2^(-s/3): only the initial guess uses it, so its rounding does not matter.
  constexpr double kScale[3] = {1.0, 0.79370052598409973737585, 0.62996052494743658238361};
  const double m2 = m * m;
  double r =
      ((1.6662787377309156 - 1.1623973573078166 * m) +
       m2 * (0.68465270773223252 - 0.2163618546924439 * m) + (m2 * m2) * 0.027782801018584245) *
      kScale[s];
  const double h = 1.0 - mm * (r * r * r);
  r += r * h * (1.0 / 3.0 + h * (2.0 / 9.0));
  const double r2 = r * r;
  const double y = mm * r2;
  const double root = y + (mm - y * y * y) * (r2 * (1.0 / 3.0));
  // root is in [1, 2); scaling by 2^q (q in [−341, 341]) is exact, and the sign is x's.
  const double scaled = root * std::bit_cast<double>(std::uint64_t{qBiased} << 52);
  return std::bit_cast<double>(std::bit_cast<std::uint64_t>(scaled) |
                               (bits & 0x8000000000000000ULL));
}

}  // namespace skin

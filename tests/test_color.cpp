// Tests for core/color/conversions: CIE colour spaces, sRGB and colour differences, against the
// published values: Sharma, Wu & Dalal (2005) Table 1 for CIEDE2000, and colour-science's tests
// and docstrings for the other differences, the conversions and the D65 white variants. Then
// core/util/fast_cbrt.h and core/color/fast_lab.h (the cube root and CIELAB of per-pixel loops)
// against std::cbrt, a long-double cube root and xyzToLab.
#include <QByteArray>
#include <QObject>
#include <QTest>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "core/color/colorimetry.h"
#include "core/color/colormap.h"
#include "core/color/conversions.h"
#include "core/color/fast_lab.h"
#include "core/jobs/job.h"
#include "core/util/error.h"
#include "core/util/fast_cbrt.h"
#include "tests/test_support.h"

namespace {

using namespace skin::test;
using skin::Vec3;

constexpr double kEpsilon = 216.0 / 24389.0;  // CIE exact ε = (6/29)^3
constexpr double kKappa = 24389.0 / 27.0;     // CIE exact κ

// |actual - expected| <= rel * |expected|.
void nearRel(double actual, double expected, double rel, const char* what) {
  near(actual, expected, rel * std::abs(expected), what);
}

// Component-wise absolute tolerance.
void nearVec(const Vec3& actual, const Vec3& expected, double tol, const char* what) {
  nearAll(actual, expected, tol, what);
}

// A doctest value printed with an ellipsis ("0.2065400…"): the digits shown are a truncation,
// so the actual value lies in [printed, printed + step) where step is one unit of the last digit.
void truncatedMatch(double actual, double printed, double step, const char* what) {
  constexpr double kSlack = 1e-13;  // decimal printed values are not exact binary numbers
  if (actual >= printed - kSlack && actual < printed + step + kSlack) return;
  const QByteArray msg = QByteArray(what) + ": actual " + num(actual) + " does not start with " +
                         num(printed) + "… (digits up to " + num(step) + ")";
  QVERIFY2(false, msg.constData());
}

// std::mt19937's output sequence is fixed by the standard; std::uniform_real_distribution is not,
// so the raw 32-bit words are mapped here to keep the samples identical on every library.
double uniform(std::mt19937& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng()) / 4294967296.0);
}
// Draws the components in order (function arguments have no evaluation order).
Vec3 uniform3(std::mt19937& rng, const Vec3& lo, const Vec3& hi) {
  Vec3 v;
  for (int i = 0; i < 3; ++i) v[i] = uniform(rng, lo[i], hi[i]);
  return v;
}
Vec3 uniform3(std::mt19937& rng, double lo, double hi) {
  return uniform3(rng, Vec3::Constant(lo), Vec3::Constant(hi));
}
constexpr std::mt19937::result_type kSeed = 20200704u;
constexpr int kSamples = 2000;

Vec3 d65() {
  return skin::whiteFromChromaticity(0.3127, 0.3290);
}
Vec3 illuminantA() {
  return skin::whiteFromChromaticity(0.44757, 0.40745);
}
Vec3 d50() {
  return skin::whiteFromChromaticity(0.34570, 0.35850);
}

// ---- O3: CIEDE2000, Sharma, Wu & Dalal (2005) Table 1 ----------------------------------------

struct SharmaPair {
  int pair;
  double L1, a1, b1, L2, a2, b2;
  double rounded;    // Table 1, 4 decimals
  double unrounded;  // independent double implementation, 6 decimals
};

// clang-format off
constexpr std::array<SharmaPair, 34> kSharma = {{
    { 1, 50.0000,   2.6772, -79.7751, 50.0000,   0.0000, -82.7485,  2.0425,  2.042460},
    { 2, 50.0000,   3.1571, -77.2803, 50.0000,   0.0000, -82.7485,  2.8615,  2.861510},
    { 3, 50.0000,   2.8361, -74.0200, 50.0000,   0.0000, -82.7485,  3.4412,  3.441191},
    { 4, 50.0000,  -1.3802, -84.2814, 50.0000,   0.0000, -82.7485,  1.0000,  0.999999},
    { 5, 50.0000,  -1.1848, -84.8006, 50.0000,   0.0000, -82.7485,  1.0000,  1.000005},
    { 6, 50.0000,  -0.9009, -85.5211, 50.0000,   0.0000, -82.7485,  1.0000,  1.000013},
    { 7, 50.0000,   0.0000,   0.0000, 50.0000,  -1.0000,   2.0000,  2.3669,  2.366859},
    { 8, 50.0000,  -1.0000,   2.0000, 50.0000,   0.0000,   0.0000,  2.3669,  2.366859},
    { 9, 50.0000,   2.4900,  -0.0010, 50.0000,  -2.4900,   0.0009,  7.1792,  7.179172},
    {10, 50.0000,   2.4900,  -0.0010, 50.0000,  -2.4900,   0.0010,  7.1792,  7.179163},
    {11, 50.0000,   2.4900,  -0.0010, 50.0000,  -2.4900,   0.0011,  7.2195,  7.219472},
    {12, 50.0000,   2.4900,  -0.0010, 50.0000,  -2.4900,   0.0012,  7.2195,  7.219474},
    {13, 50.0000,  -0.0010,   2.4900, 50.0000,   0.0009,  -2.4900,  4.8045,  4.804522},
    {14, 50.0000,  -0.0010,   2.4900, 50.0000,   0.0010,  -2.4900,  4.8045,  4.804525},
    {15, 50.0000,  -0.0010,   2.4900, 50.0000,   0.0011,  -2.4900,  4.7461,  4.746071},
    {16, 50.0000,   2.5000,   0.0000, 50.0000,   0.0000,  -2.5000,  4.3065,  4.306482},
    {17, 50.0000,   2.5000,   0.0000, 73.0000,  25.0000, -18.0000, 27.1492, 27.149231},
    {18, 50.0000,   2.5000,   0.0000, 61.0000,  -5.0000,  29.0000, 22.8977, 22.897692},
    {19, 50.0000,   2.5000,   0.0000, 56.0000, -27.0000,  -3.0000, 31.9030, 31.903005},
    {20, 50.0000,   2.5000,   0.0000, 58.0000,  24.0000,  15.0000, 19.4535, 19.453521},
    {21, 50.0000,   2.5000,   0.0000, 50.0000,   3.1736,   0.5854,  1.0000,  1.000026},
    {22, 50.0000,   2.5000,   0.0000, 50.0000,   3.2972,   0.0000,  1.0000,  0.999973},
    {23, 50.0000,   2.5000,   0.0000, 50.0000,   1.8634,   0.5757,  1.0000,  1.000049},
    {24, 50.0000,   2.5000,   0.0000, 50.0000,   3.2592,   0.3350,  1.0000,  1.000035},
    {25, 60.2574, -34.0099,  36.2677, 60.4626, -34.1751,  39.4387,  1.2644,  1.264420},
    {26, 63.0109, -31.0961,  -5.8663, 62.8187, -29.7946,  -4.0864,  1.2630,  1.262959},
    {27, 61.2901,   3.7196,  -5.3901, 61.4292,   2.2480,  -4.9620,  1.8731,  1.873071},
    {28, 35.0831, -44.1164,   3.7933, 35.0232, -40.0716,   1.5901,  1.8645,  1.864495},
    {29, 22.7233,  20.0904, -46.6940, 23.0331,  14.9730, -42.5619,  2.0373,  2.037258},
    {30, 36.4612,  47.8580,  18.3852, 36.2715,  50.5065,  21.2231,  1.4146,  1.414578},
    {31, 90.8027,  -2.0831,   1.4410, 91.1528,  -1.6435,   0.0447,  1.4441,  1.444129},
    {32, 90.9257,  -0.5406,  -0.9208, 88.6381,  -0.8985,  -0.7239,  1.5381,  1.538117},
    {33,  6.7747,  -0.2908,  -2.4247,  5.8714,  -0.0985,  -2.2286,  0.6377,  0.637728},
    {34,  2.0776,   0.0795,  -1.1350,  0.9033,  -0.0636,  -0.5514,  0.9082,  0.908233},
}};
// clang-format on

void addSharmaRows() {
  QTest::addColumn<int>("index");
  for (int i = 0; i < static_cast<int>(kSharma.size()); ++i)
    QTest::addRow("pair %02d", kSharma[static_cast<std::size_t>(i)].pair) << i;
}

const SharmaPair& sharma(int index) {
  return kSharma[static_cast<std::size_t>(index)];
}

// ---- O4: other colour differences -----------------------------------------------------------

enum class Diff { Cie76, Cie94, Cie94Textiles, Ciede2000, Ciede2000Textiles };

const Vec3 kO4Lab1(100.00000000, 21.57210357, 272.22819350);

double evaluate(Diff d, const Vec3& lab1, const Vec3& lab2) {
  switch (d) {
    case Diff::Cie76:
      return skin::deltaE76(lab1, lab2);
    case Diff::Cie94:
      return skin::deltaE94(lab1, lab2);
    case Diff::Cie94Textiles:
      return skin::deltaE94(lab1, lab2, true);
    case Diff::Ciede2000:
      return skin::deltaE2000(lab1, lab2);
    case Diff::Ciede2000Textiles:
      return skin::deltaE2000(lab1, lab2, 2.0, 1.0, 1.0);  // colour's textiles=True: kL = 2
  }
  return kNaN;
}

// ---- Non-finite inputs ----------------------------------------------------------------------

struct ThrowCase {
  const char* name;
  Vec3 base;  // a valid argument: call(base) must not throw
  std::function<void(const Vec3&)> call;
};

const std::vector<ThrowCase>& throwCases() {
  static const std::vector<ThrowCase> cases = [] {
    const Vec3 w = d65();
    const Vec3 xyz(0.2, 0.3, 0.4);
    const Vec3 lab(50.0, 10.0, -10.0);
    const Vec3 rgb(0.2, 0.5, 0.8);
    using skin::DeltaEFormula;
    std::vector<ThrowCase> c;
    c.push_back({"xyzToLab(xyz)", xyz, [w](const Vec3& v) { skin::xyzToLab(v, w); }});
    c.push_back({"xyzToLab(white)", w, [xyz](const Vec3& v) { skin::xyzToLab(xyz, v); }});
    c.push_back({"labToXyz(lab)", lab, [w](const Vec3& v) { skin::labToXyz(v, w); }});
    c.push_back({"labToXyz(white)", w, [lab](const Vec3& v) { skin::labToXyz(lab, v); }});
    c.push_back({"xyzToXyy(xyz)", xyz, [w](const Vec3& v) { skin::xyzToXyy(v, w); }});
    c.push_back(
        {"xyzToXyy(black,white)", w, [](const Vec3& v) { skin::xyzToXyy(Vec3::Zero(), v); }});
    c.push_back({"xyyToXyz", Vec3(0.3, 0.3, 0.5), [](const Vec3& v) { skin::xyyToXyz(v); }});
    c.push_back({"whiteFromChromaticity", Vec3(0.3127, 0.3290, 1.0),
                 [](const Vec3& v) { skin::whiteFromChromaticity(v[0], v[1], v[2]); }});
    c.push_back({"labToLch", lab, [](const Vec3& v) { skin::labToLch(v); }});
    c.push_back({"lchToLab", Vec3(50.0, 20.0, 120.0), [](const Vec3& v) { skin::lchToLab(v); }});
    c.push_back({"xyzToLinearSrgb", xyz, [](const Vec3& v) { skin::xyzToLinearSrgb(v); }});
    c.push_back({"linearSrgbToXyz", rgb, [](const Vec3& v) { skin::linearSrgbToXyz(v); }});
    c.push_back({"srgbEncode(Vec3)", rgb, [](const Vec3& v) { skin::srgbEncode(v); }});
    c.push_back({"srgbEncode(double)", rgb, [](const Vec3& v) {
                   for (int i = 0; i < 3; ++i) skin::srgbEncode(v[i]);
                 }});
    c.push_back({"srgbDecode(Vec3)", rgb, [](const Vec3& v) { skin::srgbDecode(v); }});
    c.push_back({"srgbDecode(double)", rgb, [](const Vec3& v) {
                   for (int i = 0; i < 3; ++i) skin::srgbDecode(v[i]);
                 }});
    c.push_back({"toSrgb8", rgb, [](const Vec3& v) { skin::toSrgb8(v); }});
    c.push_back({"toSrgb16", rgb, [](const Vec3& v) { skin::toSrgb16(v); }});
    c.push_back({"deltaE76(lab1)", lab, [lab](const Vec3& v) { skin::deltaE76(v, lab); }});
    c.push_back({"deltaE76(lab2)", lab, [lab](const Vec3& v) { skin::deltaE76(lab, v); }});
    c.push_back({"deltaE94(lab1)", lab, [lab](const Vec3& v) { skin::deltaE94(v, lab); }});
    c.push_back({"deltaE94(lab2)", lab, [lab](const Vec3& v) { skin::deltaE94(lab, v); }});
    c.push_back(
        {"deltaE94textiles(lab1)", lab, [lab](const Vec3& v) { skin::deltaE94(v, lab, true); }});
    c.push_back(
        {"deltaE94textiles(lab2)", lab, [lab](const Vec3& v) { skin::deltaE94(lab, v, true); }});
    c.push_back({"deltaE2000(lab1)", lab, [lab](const Vec3& v) { skin::deltaE2000(v, lab); }});
    c.push_back({"deltaE2000(lab2)", lab, [lab](const Vec3& v) { skin::deltaE2000(lab, v); }});
    c.push_back({"deltaE2000kL2(lab1)", lab,
                 [lab](const Vec3& v) { skin::deltaE2000(v, lab, 2.0, 1.0, 1.0); }});
    c.push_back({"deltaE(cie76)", lab,
                 [lab](const Vec3& v) { skin::deltaE(DeltaEFormula::Cie76, v, lab); }});
    c.push_back({"deltaE(cie94)", lab,
                 [lab](const Vec3& v) { skin::deltaE(DeltaEFormula::Cie94, lab, v); }});
    c.push_back({"deltaE(ciede2000)", lab,
                 [lab](const Vec3& v) { skin::deltaE(DeltaEFormula::Ciede2000, v, lab); }});
    return c;
  }();
  return cases;
}

// fastCbrt's checks.
using skin::fastCbrt;
// Distance in units in the last place between two finite doubles of the same sign.
std::int64_t ulps(double a, double b) {
  const auto ia = std::bit_cast<std::int64_t>(a), ib = std::bit_cast<std::int64_t>(b);
  return ia > ib ? ia - ib : ib - ia;
}

// |fastCbrt(x) − cbrt(x)| in ulps of the result, with cbrt from long double (64-bit
// significand, so its own error is below 1/1000 of a double ulp).
double ulpsFromExact(double x) {
  const long double exact = cbrtl(static_cast<long double>(x));
  const double got = fastCbrt(x);
  const double ulp = std::nextafter(got, std::numeric_limits<double>::infinity()) - got;
  return static_cast<double>(std::abs(static_cast<long double>(got) - exact) / ulp);
}

struct Sweep {
  std::uint64_t values = 0, doubleDiffers = 0, floatDiffers = 0;
  std::int64_t maxUlps = 0;
  std::uint32_t firstFloatMismatch = 0;
};

// Every `stride`th float bit pattern from lo to hi (inclusive), on all cores: how many results
// differ from std::cbrt's in double and in float, and by how many ulps at most in double.
Sweep sweepFloats(std::uint32_t lo, std::uint32_t hi, std::uint32_t stride) {
  const std::uint64_t count = (std::uint64_t{hi} - lo) / stride + 1;
  std::atomic<std::uint64_t> doubleDiffers{0}, floatDiffers{0};
  std::atomic<std::int64_t> maxUlps{0};
  std::atomic<std::uint32_t> firstMismatch{0};
  skin::parallelFor(
      count,
      [&](std::size_t b, std::size_t e) {
        std::uint64_t dd = 0, fd = 0;
        std::int64_t mu = 0;
        for (std::size_t i = b; i < e; ++i) {
          const auto pattern = static_cast<std::uint32_t>(lo + i * stride);
          const double x = std::bit_cast<float>(pattern);
          const double fast = fastCbrt(x), ref = std::cbrt(x);
          if (fast != ref) {
            ++dd;
            mu = std::max(mu, ulps(fast, ref));
          }
          if (static_cast<float>(fast) != static_cast<float>(ref)) {
            ++fd;
            std::uint32_t expected = 0;
            firstMismatch.compare_exchange_strong(expected, pattern);
          }
        }
        doubleDiffers += dd;
        floatDiffers += fd;
        std::int64_t seen = maxUlps.load();
        while (mu > seen && !maxUlps.compare_exchange_weak(seen, mu)) {
        }
      },
      {}, 1 << 16);
  return {count, doubleDiffers.load(), floatDiffers.load(), maxUlps.load(), firstMismatch.load()};
}

// v as the program sees it at run time: GCC folds std::cbrt of a constant with MPFR (correctly
// rounded), not glibc's result.
double atRunTime(double v) {
  volatile double x = v;
  return x;
}

std::uint32_t floatBits(float f) {
  return std::bit_cast<std::uint32_t>(f);
}

void requireContract(const Sweep& s, const char* what) {
  const QByteArray msg = QByteArray(what) + ": " + QByteArray::number(s.floatDiffers) + " of " +
                         QByteArray::number(s.values) +
                         " float results differ from std::cbrt's (first at bit pattern 0x" +
                         QByteArray::number(s.firstFloatMismatch, 16) + "); max " +
                         QByteArray::number(s.maxUlps) + " ulp apart in double";
  QVERIFY2(s.floatDiffers == 0, msg.constData());
  // glibc 2.36's cbrt is up to 2.8 ulp from the exact root (47% correctly rounded), fastCbrt
  // within 1 (faithfulInDouble): the two can be 3 ulp apart in double.
  QVERIFY2(s.maxUlps <= 3, msg.constData());
  qInfo("%s: %llu values, %llu double results differ from std::cbrt (max %lld ulp), 0 float", what,
        static_cast<unsigned long long>(s.values), static_cast<unsigned long long>(s.doubleDiffers),
        static_cast<long long>(s.maxUlps));
}

}  // namespace

class TestColor : public QObject {
  Q_OBJECT

 private slots:
  // The shipped colormaps: uniform steps, monotonic lightness, inside the gamut, extremes.
  void colormapsArePerceptuallyUniform();
  void colormapExtremesAndErrors();
  // O3
  void ciede2000Sharma_data();
  void ciede2000Sharma();
  void ciede2000Symmetry_data();
  void ciede2000Symmetry();
  void ciede2000MatchesThePublishedRule();
  // O4
  void otherDeltaE_data();
  void otherDeltaE();
  void deltaEDispatch();
  // O5, O6
  void whitesFromChromaticity();
  void xyzToLabOracle_data();
  void xyzToLabOracle();
  void labToXyzOracle();
  void xyyOracle();
  void xyzToSrgbOracle_data();
  void xyzToSrgbOracle();
  void srgbToXyzOracle_data();
  void srgbToXyzOracle();
  void transferFunctionOracle();
  // Round trips
  void roundTripXyzLab();
  void labBranchPoint();
  void roundTripLabLch();
  void roundTripXyzXyy();
  void roundTripSrgbTransfer();
  void srgbTransferJunction();
  void quantisation8();
  void quantisation16();
  // Hard inputs
  void nonFiniteInputsThrow_data();
  void nonFiniteInputsThrow();
  void nonPositiveWhiteThrows_data();
  void nonPositiveWhiteThrows();
  void blackAndNegativeXyz();
  void xyyDomain();
  void lchDomain();
  void integerEncodingClamps();
  void srgbSignSymmetry();
  void identicalColoursHaveZeroDeltaE();
  void extremeDeltaE2000IsFinite();
  void deltaEFormulaNames();
  void reviewFindings();
  void overflowingResultsThrow();
  void hugeXyzKeepsItsChromaticity();

  // fastCbrt (core/util/fast_cbrt.h) against std::cbrt, and FastLab against xyzToLab.
  // EXHAUSTIVE: fastCbrtFloatsReachingLab checks every float bit pattern in [(6/29)³, 4] (74
  // million values: every input for which CIELAB's f(t) takes the cube root, up to four times
  // the white; about 2 s). The other sweeps are STRIDED; the sweep of every positive float is
  // `skinstudio bench --filter util.cbrt` without --quick.
  void fastCbrtFloatsReachingLab();
  void fastCbrtFloatsOutsideLabRange();
  void fastCbrtFaithfulInDouble();
  void fastCbrtExtremes();
  void fastLabAgreesWithXyzToLab();
};

// ---- O3 -------------------------------------------------------------------------------------

// CIEDE2000 exactly as Sharma, Wu & Dalal (2005) write it, from the two hue angles: the reference
// for deltaE2000, which takes the mean hue and ΔH′ from the hue vectors when the hues are at
// most 90° apart.
double publishedDeltaE2000(const Vec3& lab1, const Vec3& lab2) {
  const double pi = 3.14159265358979323846, deg = 180.0 / pi;
  const double C1 = std::hypot(lab1[1], lab1[2]), C2 = std::hypot(lab2[1], lab2[2]);
  const double Cb7 = std::pow(0.5 * (C1 + C2), 7.0);
  const double G = 0.5 * (1.0 - std::sqrt(Cb7 / (Cb7 + std::pow(25.0, 7.0))));
  const double a1 = (1.0 + G) * lab1[1], a2 = (1.0 + G) * lab2[1];
  const double C1p = std::hypot(a1, lab1[2]), C2p = std::hypot(a2, lab2[2]);
  auto hue = [&](double b, double a) {
    if (a == 0.0 && b == 0.0) return 0.0;
    const double h = std::atan2(b, a) * deg;
    return h < 0 ? h + 360.0 : h;
  };
  const double h1 = hue(lab1[2], a1), h2 = hue(lab2[2], a2);
  double dh = 0.0, hb = h1 + h2;
  if (C1p * C2p != 0.0) {
    dh = h2 - h1;
    if (dh > 180.0) dh -= 360.0;
    if (dh < -180.0) dh += 360.0;
    if (std::abs(h1 - h2) <= 180.0)
      hb = 0.5 * (h1 + h2);
    else
      hb = h1 + h2 < 360.0 ? 0.5 * (h1 + h2 + 360.0) : 0.5 * (h1 + h2 - 360.0);
  }
  const double dH = 2.0 * std::sqrt(C1p * C2p) * std::sin(dh / 2.0 / deg);
  const double T = 1.0 - 0.17 * std::cos((hb - 30.0) / deg) + 0.24 * std::cos(2.0 * hb / deg) +
                   0.32 * std::cos((3.0 * hb + 6.0) / deg) -
                   0.20 * std::cos((4.0 * hb - 63.0) / deg);
  const double Lb = 0.5 * (lab1[0] + lab2[0]), Cbp = 0.5 * (C1p + C2p);
  const double SL =
      1.0 + 0.015 * (Lb - 50.0) * (Lb - 50.0) / std::sqrt(20.0 + (Lb - 50.0) * (Lb - 50.0));
  const double SC = 1.0 + 0.045 * Cbp, SH = 1.0 + 0.015 * Cbp * T;
  const double Cbp7 = std::pow(Cbp, 7.0);
  const double RT = -2.0 * std::sqrt(Cbp7 / (Cbp7 + std::pow(25.0, 7.0))) *
                    std::sin(2.0 * 30.0 * std::exp(-std::pow((hb - 275.0) / 25.0, 2.0)) / deg);
  const double tL = (lab2[0] - lab1[0]) / SL, tC = (C2p - C1p) / SC, tH = dH / SH;
  return std::sqrt(std::max(0.0, tL * tL + tC * tC + tH * tH + RT * tC * tH));
}

void TestColor::ciede2000Sharma_data() {
  addSharmaRows();
}

void TestColor::ciede2000Sharma() {
  QFETCH(int, index);
  const SharmaPair& p = sharma(index);
  const double d = skin::deltaE2000(Vec3(p.L1, p.a1, p.b1), Vec3(p.L2, p.a2, p.b2));
  // 4-decimal table value: the rounding alone is up to 5e-5.
  CHECKED(near(d, p.rounded, 1e-4, "CIEDE2000 vs Table 1 (4 decimals)"));
  // 6-decimal unrounded value of an independent implementation.
  CHECKED(near(d, p.unrounded, 1e-5, "CIEDE2000 vs unrounded reference"));
}

void TestColor::ciede2000MatchesThePublishedRule() {
  std::mt19937 rng(kSeed);
  const double pi = 3.14159265358979323846;
  for (int i = 0; i < kSamples; ++i) {
    // Hue separations over the whole circle, with extra weight on the 90° switch-over between
    // the two ways deltaE2000 computes the hue terms, and on tiny and large differences.
    const double L1 = uniform(rng, 0.0, 100.0), C1 = uniform(rng, 0.0, 120.0);
    const double h1 = uniform(rng, 0.0, 2.0 * pi);
    const int kind = i % 4;
    const double sep = kind == 0   ? uniform(rng, -pi, pi)
                       : kind == 1 ? (i % 8 < 4 ? 1.0 : -1.0) * (pi / 2 + uniform(rng, -1e-6, 1e-6))
                       : kind == 2 ? uniform(rng, -1e-6, 1e-6)
                                   : uniform(rng, -0.05, 0.05);
    const double scale = kind == 2 ? 1e-6 : kind == 3 ? 0.1 : 30.0;
    const double L2 = std::clamp(L1 + scale * uniform(rng, -1.0, 1.0), 0.0, 100.0);
    const double C2 = std::max(0.0, C1 + scale * uniform(rng, -1.0, 1.0));
    const Vec3 a(L1, C1 * std::cos(h1), C1 * std::sin(h1));
    const Vec3 b(L2, C2 * std::cos(h1 + sep), C2 * std::sin(h1 + sep));
    const double got = skin::deltaE2000(a, b), want = publishedDeltaE2000(a, b);
    CHECKED(near(got, want, 1e-9 * std::max(1.0, want), "deltaE2000 vs the published rule"));
  }
  // Achromatic colours (the hue is undefined; the rule takes the other colour's), alone and
  // against a chromatic one, and identical colours.
  for (const auto& [a, b] : std::vector<std::pair<Vec3, Vec3>>{
           {Vec3(50, 0, 0), Vec3(60, 0, 0)},
           {Vec3(50, 0, 0), Vec3(50, 3, -4)},
           {Vec3(50, 3, -4), Vec3(50, 0, 0)},
           {Vec3(40, -20, 7), Vec3(40, -20, 7)},
           {Vec3(50, 30, 0), Vec3(50, 0, 30)},          // exactly 90° apart
           {Vec3(50, 30, 0), Vec3(50, -30, 1e-12)}}) {  // almost opposite
    CHECKED(near(skin::deltaE2000(a, b), publishedDeltaE2000(a, b), 1e-9,
                 "deltaE2000 vs the published rule"));
  }
}

void TestColor::ciede2000Symmetry_data() {
  addSharmaRows();
}

void TestColor::ciede2000Symmetry() {
  QFETCH(int, index);
  const SharmaPair& p = sharma(index);
  const Vec3 a(p.L1, p.a1, p.b1), b(p.L2, p.a2, p.b2);
  CHECKED(near(skin::deltaE2000(b, a), skin::deltaE2000(a, b), 1e-12, "deltaE2000(b,a)"));
  CHECKED(near(skin::deltaE2000(b, a, 2.0, 1.0, 1.0), skin::deltaE2000(a, b, 2.0, 1.0, 1.0), 1e-12,
               "deltaE2000(b,a,kL=2)"));
}

// ---- O4 -------------------------------------------------------------------------------------

void TestColor::otherDeltaE_data() {
  QTest::addColumn<int>("formula");
  QTest::addColumn<double>("L2");
  QTest::addColumn<double>("a2");
  QTest::addColumn<double>("b2");
  QTest::addColumn<double>("expected");
  const auto row = [](const char* name, Diff d, double L, double a, double b, double e) {
    QTest::newRow(name) << static_cast<int>(d) << L << a << b << e;
  };
  row("CIE76", Diff::Cie76, 100.0, 426.67945353, 72.39590835, 451.7133019);
  row("CIE94", Diff::Cie94, 100.0, 426.67945353, 72.39590835, 83.7792255);
  row("CIE94 textiles", Diff::Cie94Textiles, 100.0, 426.67945353, 72.39590835, 88.335553057506502);
  row("CIEDE2000 Lab_2", Diff::Ciede2000, 100.0, 426.67945353, 72.39590835, 94.03564903);
  row("CIEDE2000 L100 #2", Diff::Ciede2000, 100.0, 74.05216981, 276.45318193, 14.87906419);
  row("CIEDE2000 L100 #3", Diff::Ciede2000, 100.0, 8.32281957, -73.58297716, 68.23111251);
  row("CIEDE2000 L50 #1", Diff::Ciede2000, 50.0, 426.67945353, 72.39590835, 100.8779470);
  row("CIEDE2000 L50 #1 textiles", Diff::Ciede2000Textiles, 50.0, 426.67945353, 72.39590835,
      95.79205352);
  row("CIEDE2000 L50 #2 textiles", Diff::Ciede2000Textiles, 50.0, 74.05216981, 276.45318193,
      23.55420943);
  row("CIEDE2000 L50 #3 textiles", Diff::Ciede2000Textiles, 50.0, 8.32281957, -73.58297716,
      70.63213819);
}

void TestColor::otherDeltaE() {
  QFETCH(int, formula);
  QFETCH(double, L2);
  QFETCH(double, a2);
  QFETCH(double, b2);
  QFETCH(double, expected);
  const Vec3 lab2(L2, a2, b2);
  const Diff d = static_cast<Diff>(formula);
  CHECKED(nearRel(evaluate(d, kO4Lab1, lab2), expected, 1e-6, "delta E"));
  // CIE76 and CIEDE2000 are symmetric; CIE94 is not (its weights use the first colour's chroma).
  if (d == Diff::Cie76 || d == Diff::Ciede2000 || d == Diff::Ciede2000Textiles)
    CHECKED(near(evaluate(d, lab2, kO4Lab1), evaluate(d, kO4Lab1, lab2), 1e-12 * expected,
                 "delta E with swapped arguments"));
}

void TestColor::deltaEDispatch() {
  using skin::DeltaEFormula;
  const Vec3 b(50.0, 426.67945353, 72.39590835);
  QVERIFY(skin::deltaE(DeltaEFormula::Cie76, kO4Lab1, b) == skin::deltaE76(kO4Lab1, b));
  QVERIFY(skin::deltaE(DeltaEFormula::Cie94, kO4Lab1, b) == skin::deltaE94(kO4Lab1, b));
  QVERIFY(skin::deltaE(DeltaEFormula::Ciede2000, kO4Lab1, b) == skin::deltaE2000(kO4Lab1, b));
  // The defaults are the unit weights.
  QVERIFY(skin::deltaE2000(kO4Lab1, b) == skin::deltaE2000(kO4Lab1, b, 1.0, 1.0, 1.0));
  QVERIFY(skin::deltaE94(kO4Lab1, b) == skin::deltaE94(kO4Lab1, b, false));
}

// ---- O5, O6 ---------------------------------------------------------------------------------

void TestColor::whitesFromChromaticity() {
  CHECKED(nearVec(d65(), Vec3(0.9504559271, 1.0, 1.0890577508), 1e-10, "D65 from xy"));
  CHECKED(nearVec(d65(), Vec3(0.95045593, 1.0, 1.08905775), 1e-8, "D65 from xy (8 digits)"));
  CHECKED(nearVec(illuminantA(), Vec3(1.0984660695, 1.0, 0.3558228003), 1e-10, "A from xy"));
  CHECKED(nearVec(d50(), Vec3(0.9642956764, 1.0, 0.8251046025), 1e-10, "D50 from xy"));
  QVERIFY(d65()[1] == 1.0);
  CHECKED(nearVecRel(skin::whiteFromChromaticity(0.3127, 0.3290, 100.0), 100.0 * d65(), 1e-15,
                     "D65 from xy with Y = 100"));
}

void TestColor::xyzToLabOracle_data() {
  QTest::addColumn<double>("X");
  QTest::addColumn<double>("Y");
  QTest::addColumn<double>("Z");
  QTest::addColumn<double>("Xw");
  QTest::addColumn<double>("Yw");
  QTest::addColumn<double>("Zw");
  QTest::addColumn<double>("L");
  QTest::addColumn<double>("a");
  QTest::addColumn<double>("b");
  const auto row = [](const char* name, const Vec3& xyz, const Vec3& w, const Vec3& lab) {
    QTest::newRow(name) << xyz[0] << xyz[1] << xyz[2] << w[0] << w[1] << w[2] << lab[0] << lab[1]
                        << lab[2];
  };
  const Vec3 xyz1(0.20654008, 0.12197225, 0.05136952);
  row("D65 #1", xyz1, d65(), Vec3(41.52787529, 52.63858304, 26.92317922));
  row("D65 #2", Vec3(0.14222010, 0.23042768, 0.10495772), d65(),
      Vec3(55.11636304, -41.08791787, 30.91825778));
  row("D65 #3", Vec3(0.07818780, 0.06157201, 0.28099326), d65(),
      Vec3(29.80565520, 20.01830466, -48.34913874));
  row("A", xyz1, illuminantA(), Vec3(41.52787529, 38.48089305, -5.73295122));
  row("D50", xyz1, d50(), Vec3(41.52787529, 51.19354174, 19.91843098));
  row("D65 classic white", xyz1, Vec3(0.95047, 1.0, 1.08883),
      Vec3(41.5278752944, 52.6370994192, 26.9181411649));
}

void TestColor::xyzToLabOracle() {
  QFETCH(double, X);
  QFETCH(double, Y);
  QFETCH(double, Z);
  QFETCH(double, Xw);
  QFETCH(double, Yw);
  QFETCH(double, Zw);
  QFETCH(double, L);
  QFETCH(double, a);
  QFETCH(double, b);
  const Vec3 xyz(X, Y, Z), white(Xw, Yw, Zw);
  const Vec3 lab = skin::xyzToLab(xyz, white);
  CHECKED(nearVec(lab, Vec3(L, a, b), 1e-7, "XYZ_to_Lab"));
  CHECKED(nearVecRel(skin::labToXyz(lab, white), xyz, 1e-12, "Lab_to_XYZ(XYZ_to_Lab)"));
  // The white scale is arbitrary as long as XYZ uses the same one (Y = 100 here).
  CHECKED(nearVec(skin::xyzToLab(100.0 * xyz, 100.0 * white), Vec3(L, a, b), 1e-7,
                  "XYZ_to_Lab on the Y = 100 scale"));
}

void TestColor::labToXyzOracle() {
  const Vec3 xyz = skin::labToXyz(Vec3(41.52787529, 52.63858304, 26.92317922), d65());
  CHECKED(truncatedMatch(xyz[0], 0.2065400, 1e-7, "X"));
  CHECKED(truncatedMatch(xyz[1], 0.1219722, 1e-7, "Y"));
  CHECKED(truncatedMatch(xyz[2], 0.0513695, 1e-7, "Z"));
  // The Lab input is the 8-decimal rounding of XYZ_to_Lab(0.20654008, ...).
  CHECKED(nearVec(xyz, Vec3(0.20654008, 0.12197225, 0.05136952), 1e-8, "Lab_to_XYZ"));
}

void TestColor::xyyOracle() {
  const Vec3 xyY = skin::xyzToXyy(Vec3(0.20654008, 0.12197225, 0.05136952), d65());
  CHECKED(truncatedMatch(xyY[0], 0.5436955, 1e-7, "x"));
  CHECKED(truncatedMatch(xyY[1], 0.3210794, 1e-7, "y"));
  CHECKED(truncatedMatch(xyY[2], 0.1219722, 1e-7, "Y"));
  QVERIFY(xyY[2] == 0.12197225);  // Y passes through unchanged

  const Vec3 xyz = skin::xyyToXyz(Vec3(0.54369557, 0.32107944, 1.0));
  CHECKED(truncatedMatch(xyz[0], 1.6933366, 1e-7, "xy_to_XYZ X"));
  QVERIFY(xyz[1] == 1.0);
  CHECKED(truncatedMatch(xyz[2], 0.4211574, 1e-7, "xy_to_XYZ Z"));
  CHECKED(nearVec(skin::whiteFromChromaticity(0.54369557, 0.32107944), xyz, 0.0,
                  "whiteFromChromaticity == xyyToXyz(x, y, 1)"));
}

void TestColor::xyzToSrgbOracle_data() {
  QTest::addColumn<double>("X");
  QTest::addColumn<double>("Y");
  QTest::addColumn<double>("Z");
  QTest::addColumn<bool>("encoded");
  QTest::addColumn<double>("R");
  QTest::addColumn<double>("G");
  QTest::addColumn<double>("B");
  QTest::newRow("#1 encoded") << 0.20654008 << 0.12197225 << 0.05136952 << true << 0.70573936
                              << 0.19248266 << 0.22354169;
  QTest::newRow("#2 encoded") << 0.14222010 << 0.23042768 << 0.10495772 << true << 0.25847003
                              << 0.58276102 << 0.29718877;
  QTest::newRow("#1 linear") << 0.20654008 << 0.12197225 << 0.05136952 << false << 0.45620520
                             << 0.03081070 << 0.04091953;
}

void TestColor::xyzToSrgbOracle() {
  QFETCH(double, X);
  QFETCH(double, Y);
  QFETCH(double, Z);
  QFETCH(bool, encoded);
  QFETCH(double, R);
  QFETCH(double, G);
  QFETCH(double, B);
  const Vec3 linear = skin::xyzToLinearSrgb(Vec3(X, Y, Z));
  const Vec3 rgb = encoded ? skin::srgbEncode(linear) : linear;
  CHECKED(nearVec(rgb, Vec3(R, G, B), 1e-7, "XYZ_to_sRGB"));
}

void TestColor::srgbToXyzOracle_data() {
  QTest::addColumn<double>("R");
  QTest::addColumn<double>("G");
  QTest::addColumn<double>("B");
  QTest::addColumn<double>("X");
  QTest::addColumn<double>("Y");
  QTest::addColumn<double>("Z");
  // Not the XYZ that produced these RGB (0.20654008, ...): the two 4-digit IEC matrices are not
  // exact inverses of each other.
  QTest::newRow("#1") << 0.70573936 << 0.19248266 << 0.22354169 << 0.20654290 << 0.12197943
                      << 0.05137140;
  QTest::newRow("#2") << 0.25847003 << 0.58276102 << 0.29718877 << 0.14222582 << 0.23043727
                      << 0.10496290;
}

void TestColor::srgbToXyzOracle() {
  QFETCH(double, R);
  QFETCH(double, G);
  QFETCH(double, B);
  QFETCH(double, X);
  QFETCH(double, Y);
  QFETCH(double, Z);
  const Vec3 xyz = skin::linearSrgbToXyz(skin::srgbDecode(Vec3(R, G, B)));
  CHECKED(nearVec(xyz, Vec3(X, Y, Z), 1e-7, "sRGB_to_XYZ"));
}

void TestColor::transferFunctionOracle() {
  CHECKED(truncatedMatch(skin::srgbEncode(0.18), 0.4613561, 1e-7, "eotf_inverse_sRGB(0.18)"));
  CHECKED(near(skin::srgbDecode(0.5), 0.214041140482, 1e-12, "eotf_sRGB(0.5)"));
  CHECKED(nearVec(skin::linearSrgbToXyz(Vec3(1.0, 1.0, 1.0)), Vec3(0.9505, 1.0, 1.0890), 1e-12,
                  "sRGB_to_XYZ(1, 1, 1)"));
  // The Vec3 overloads are the scalar functions per component.
  const Vec3 v(0.001, 0.18, 0.9);
  const Vec3 e = skin::srgbEncode(v), d = skin::srgbDecode(v);
  for (int i = 0; i < 3; ++i) {
    QVERIFY(e[i] == skin::srgbEncode(v[i]));
    QVERIFY(d[i] == skin::srgbDecode(v[i]));
  }
  CHECKED(near(skin::srgbEncode(1.0), 1.0, 1e-15, "srgbEncode(1)"));
  CHECKED(near(skin::srgbDecode(1.0), 1.0, 1e-15, "srgbDecode(1)"));
  QVERIFY(skin::srgbEncode(0.0) == 0.0);
  QVERIFY(skin::srgbDecode(0.0) == 0.0);
}

// ---- Round trips ----------------------------------------------------------------------------

void TestColor::roundTripXyzLab() {
  const std::array<Vec3, 4> whites = {d65(), d50(), illuminantA(), 100.0 * d65()};
  const std::array<double, 3> scales = {1.0, 1e-2, 1e-3};
  std::mt19937 rng(kSeed);
  for (int i = 0; i < kSamples; ++i) {
    const Vec3& w = whites[static_cast<std::size_t>(i % 4)];
    const double s = scales[static_cast<std::size_t>((i / 4) % 3)];
    // Mostly inside the white's range, some negative (linear branch of f).
    const Vec3 xyz = s * w.cwiseProduct(uniform3(rng, -0.05, 1.2));
    const Vec3 back = skin::labToXyz(skin::xyzToLab(xyz, w), w);
    const QByteArray what = "XYZ->Lab->XYZ sample " + QByteArray::number(i) + " " + str(xyz);
    CHECKED(nearVecRel(back, xyz, 1e-10, what.constData()));
  }
}

void TestColor::labBranchPoint() {
  const std::array<Vec3, 3> whites = {d65(), illuminantA(), 100.0 * d65()};
  for (const Vec3& w : whites) {
    // Exactly at ε and ±1e-12 around it, in all three channels at once and in Y alone.
    for (const double delta : {0.0, 1e-12, -1e-12}) {
      const double t = kEpsilon + delta;
      const Vec3 grey = t * w;
      const Vec3 lab = skin::xyzToLab(grey, w);
      // f is C1-continuous at ε (CIE exact constants): L* = 8 + κ·δ on both sides.
      CHECKED(near(lab[0], 8.0 + kKappa * delta, 1e-11, "L* at the branch point"));
      CHECKED(near(lab[1], 0.0, 1e-11, "a* of a grey at the branch point"));
      CHECKED(near(lab[2], 0.0, 1e-11, "b* of a grey at the branch point"));
      CHECKED(nearVecRel(skin::labToXyz(lab, w), grey, 1e-10, "grey at ε round trip"));

      const Vec3 mixed(0.5 * w[0], t * w[1], 0.3 * w[2]);
      CHECKED(nearVecRel(skin::labToXyz(skin::xyzToLab(mixed, w), w), mixed, 1e-10,
                         "Y at ε round trip"));
      const Vec3 edges(t * w[0], 0.4 * w[1], t * w[2]);
      CHECKED(nearVecRel(skin::labToXyz(skin::xyzToLab(edges, w), w), edges, 1e-10,
                         "X, Z at ε round trip"));
    }
    // L* = 8 exactly is Y/Yn = ε exactly (216/24389) and back.
    const Vec3 xyz8 = skin::labToXyz(Vec3(8.0, 0.0, 0.0), w);
    CHECKED(nearRel(xyz8[1], kEpsilon * w[1], 1e-15, "Y at L* = 8"));
    CHECKED(nearVecRel(xyz8, kEpsilon * w, 1e-14, "XYZ at L* = 8"));
    CHECKED(nearVec(skin::xyzToLab(xyz8, w), Vec3(8.0, 0.0, 0.0), 1e-12, "Lab(XYZ(L* = 8))"));
    for (const Vec3& lab : {Vec3(8.0, 20.0, -30.0), Vec3(8.0, -5.0, 5.0)})
      CHECKED(nearVecRel(skin::xyzToLab(skin::labToXyz(lab, w), w), lab, 1e-10,
                         "Lab->XYZ->Lab at L* = 8"));
    // Just above and below L* = 8.
    for (const double L : {8.0 + 1e-12, 8.0 - 1e-12, std::nextafter(8.0, 9.0)}) {
      const double y = skin::labToXyz(Vec3(L, 0.0, 0.0), w)[1];
      CHECKED(nearRel(y, w[1] * (L / kKappa), 1e-11, "Y near L* = 8"));
    }
  }
}

void TestColor::roundTripLabLch() {
  std::mt19937 rng(kSeed + 1);
  for (int i = 0; i < kSamples; ++i) {
    const Vec3 lab = uniform3(rng, Vec3(0.0, -160.0, -160.0), Vec3(100.0, 160.0, 160.0));
    const Vec3 lch = skin::labToLch(lab);
    const QByteArray what = "Lab->LCh->Lab sample " + QByteArray::number(i) + " " + str(lab);
    QVERIFY2(lch[0] == lab[0], what.constData());
    QVERIFY2(lch[1] >= 0.0, what.constData());
    QVERIFY2(lch[2] >= 0.0 && lch[2] < 360.0, what.constData());
    CHECKED(nearVecRel(skin::lchToLab(lch), lab, 1e-10, what.constData()));

    // And LCh -> Lab -> LCh for chroma away from 0 (the hue is defined there).
    const Vec3 lch2 = uniform3(rng, Vec3(0.0, 0.5, 0.0), Vec3(100.0, 150.0, 360.0));
    const Vec3 back = skin::labToLch(skin::lchToLab(lch2));
    const QByteArray what2 = "LCh->Lab->LCh sample " + QByteArray::number(i) + " " + str(lch2);
    CHECKED(near(back[0], lch2[0], 0.0, what2.constData()));
    CHECKED(nearRel(back[1], lch2[1], 1e-12, what2.constData()));
    const double dh = std::abs(back[2] - lch2[2]);
    CHECKED(near(std::min(dh, 360.0 - dh), 0.0, 1e-9, what2.constData()));
  }
}

void TestColor::roundTripXyzXyy() {
  const Vec3 w = d65();
  std::mt19937 rng(kSeed + 2);
  for (int i = 0; i < kSamples; ++i) {
    const double s = (i % 3 == 0) ? 100.0 : (i % 3 == 1 ? 1.0 : 1e-3);
    const Vec3 xyz = s * uniform3(rng, Vec3(0.0, 1e-6, 0.0), Vec3(1.2, 1.2, 1.2));
    const Vec3 xyY = skin::xyzToXyy(xyz, w);
    const QByteArray what = "XYZ->xyY->XYZ sample " + QByteArray::number(i) + " " + str(xyz);
    QVERIFY2(xyY[2] == xyz[1], what.constData());
    CHECKED(nearVecRel(skin::xyyToXyz(xyY), xyz, 1e-10, what.constData()));
  }
  // Negative components are fine as long as the sum is positive.
  const Vec3 odd(-0.05, 0.3, 0.2);
  CHECKED(nearVecRel(skin::xyyToXyz(skin::xyzToXyy(odd, w)), odd, 1e-12, "negative X"));
}

void TestColor::roundTripSrgbTransfer() {
  std::mt19937 rng(kSeed + 3);
  int tested = 0;
  for (int i = 0; i < kSamples; ++i) {
    // Half the samples around the linear segment, half over an extended (out-of-gamut) range.
    const double x = (i % 2 == 0) ? uniform(rng, -0.005, 0.005) : uniform(rng, -0.3, 1.5);
    // The IEC constants leave a gap of ~3e-8 between the two branches at 0.0031308; values
    // in (0.0031308, 0.0031308073) do not round trip to 1e-10 (see srgbTransferJunction).
    const double ax = std::abs(x);
    if (ax > 0.0031308 && ax < 0.0031308073) continue;
    ++tested;
    const double back = skin::srgbDecode(skin::srgbEncode(x));
    const QByteArray what = "linear->encoded->linear sample " + QByteArray::number(i);
    CHECKED(nearRel(back, x, 1e-10, what.constData()));
  }
  QVERIFY(tested > kSamples - 5);
  const Vec3 v(-0.25, 0.002, 1.4);
  CHECKED(nearVecRel(skin::srgbDecode(skin::srgbEncode(v)), v, 1e-10, "Vec3 round trip"));
}

void TestColor::srgbTransferJunction() {
  // IEC 61966-2-1's rounded constants make the two branches meet only to ~3e-8 (encode) and
  // ~3e-9 (decode); the function must still be continuous to that level and never blow up.
  const double lin = 0.0031308;
  const double above = std::nextafter(lin, 1.0);
  CHECKED(near(skin::srgbEncode(above), skin::srgbEncode(lin), 1e-7, "encode across 0.0031308"));
  CHECKED(near(skin::srgbEncode(lin), 12.92 * lin, 1e-17, "encode at 0.0031308 (linear)"));
  const double enc = 0.04045;
  CHECKED(near(skin::srgbDecode(std::nextafter(enc, 1.0)), skin::srgbDecode(enc), 1e-8,
               "decode across 0.04045"));
  CHECKED(near(skin::srgbDecode(enc), enc / 12.92, 1e-17, "decode at 0.04045 (linear)"));
  for (const double x : {lin, above, 0.003130801, 0.003130805, 0.0031308073, 0.0031309}) {
    CHECKED(nearRel(skin::srgbDecode(skin::srgbEncode(x)), x, 1e-6, "round trip at the junction"));
    CHECKED(nearRel(skin::srgbDecode(skin::srgbEncode(-x)), -x, 1e-6, "negative junction"));
  }
}

void TestColor::quantisation8() {
  // Every code survives decode-to-float and re-quantisation.
  for (int k = 0; k <= 255; ++k) {
    const auto c = static_cast<std::uint8_t>(k);
    const Eigen::Matrix<std::uint8_t, 3, 1> code(c, static_cast<std::uint8_t>(255 - k), c);
    const Vec3 f = skin::fromSrgb8(code);
    QCOMPARE(f[0], static_cast<double>(k) / 255.0);
    const auto back = skin::toSrgb8(f);
    QCOMPARE(static_cast<int>(back[0]), k);
    QCOMPARE(static_cast<int>(back[1]), 255 - k);
    QCOMPARE(static_cast<int>(back[2]), k);
  }
  // Encoded floats quantise to within half a code.
  std::mt19937 rng(kSeed + 4);
  for (int i = 0; i < kSamples; ++i) {
    const Vec3 e = uniform3(rng, 0.0, 1.0);
    const Vec3 back = skin::fromSrgb8(skin::toSrgb8(e));
    const QByteArray what = "8-bit quantisation of " + str(e);
    CHECKED(nearVec(back, e, 0.5 / 255.0 + 1e-12, what.constData()));
  }
  const Vec3 ends = skin::fromSrgb8(skin::toSrgb8(Vec3(0.0, 1.0, 0.5)));
  QVERIFY(ends[0] == 0.0);
  QVERIFY(ends[1] == 1.0);
  QCOMPARE(static_cast<int>(skin::toSrgb8(Vec3(0.5, 0.5, 0.5))[0]), 128);  // 127.5 rounds up
}

void TestColor::quantisation16() {
  for (int k = 0; k <= 65535; ++k) {
    const auto c = static_cast<std::uint16_t>(k);
    const Eigen::Matrix<std::uint16_t, 3, 1> code(c, static_cast<std::uint16_t>(65535 - k), c);
    const auto back = skin::toSrgb16(skin::fromSrgb16(code));
    if (back != code) {
      QVERIFY2(false, ("16-bit code " + QByteArray::number(k) + " does not survive").constData());
    }
  }
  std::mt19937 rng(kSeed + 5);
  for (int i = 0; i < kSamples; ++i) {
    const Vec3 e = uniform3(rng, 0.0, 1.0);
    const Vec3 back = skin::fromSrgb16(skin::toSrgb16(e));
    const QByteArray what = "16-bit quantisation of " + str(e);
    CHECKED(nearVec(back, e, 0.5 / 65535.0 + 1e-12, what.constData()));
  }
  const Vec3 ends = skin::fromSrgb16(skin::toSrgb16(Vec3(0.0, 1.0, 0.5)));
  QVERIFY(ends[0] == 0.0);
  QVERIFY(ends[1] == 1.0);
}

// ---- Hard inputs ----------------------------------------------------------------------------

void TestColor::nonFiniteInputsThrow_data() {
  QTest::addColumn<int>("index");
  QTest::addColumn<int>("component");
  QTest::addColumn<double>("value");
  const std::vector<ThrowCase>& cases = throwCases();
  const std::array<std::pair<double, const char*>, 3> bad = {
      {{kNaN, "nan"}, {kInf, "+inf"}, {-kInf, "-inf"}}};
  for (int i = 0; i < static_cast<int>(cases.size()); ++i)
    for (int c = 0; c < 3; ++c)
      for (const auto& [value, label] : bad)
        QTest::addRow("%s[%d]=%s", cases[static_cast<std::size_t>(i)].name, c, label)
            << i << c << value;
}

void TestColor::nonFiniteInputsThrow() {
  QFETCH(int, index);
  QFETCH(int, component);
  QFETCH(double, value);
  const ThrowCase& tc = throwCases()[static_cast<std::size_t>(index)];
  QVERIFY_THROWS_NO_EXCEPTION(tc.call(tc.base));
  Vec3 v = tc.base;
  v[component] = value;
  QVERIFY_THROWS_EXCEPTION(skin::Error, tc.call(v));
}

void TestColor::nonPositiveWhiteThrows_data() {
  QTest::addColumn<double>("Xw");
  QTest::addColumn<double>("Yw");
  QTest::addColumn<double>("Zw");
  QTest::newRow("zero") << 0.0 << 0.0 << 0.0;
  QTest::newRow("X = 0") << 0.0 << 1.0 << 1.0;
  QTest::newRow("Y = 0") << 1.0 << 0.0 << 1.0;
  QTest::newRow("Z = 0") << 1.0 << 1.0 << 0.0;
  QTest::newRow("X = -0") << -0.0 << 1.0 << 1.0;
  QTest::newRow("X < 0") << -1.0 << 1.0 << 1.0;
  QTest::newRow("Y < 0") << 0.95 << -1.0 << 1.09;
  QTest::newRow("Z tiny negative") << 0.95 << 1.0 << -1e-300;
  QTest::newRow("all negative") << -0.95 << -1.0 << -1.09;
}

void TestColor::nonPositiveWhiteThrows() {
  QFETCH(double, Xw);
  QFETCH(double, Yw);
  QFETCH(double, Zw);
  const Vec3 w(Xw, Yw, Zw);
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToLab(Vec3(0.2, 0.3, 0.4), w));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::labToXyz(Vec3(50.0, 10.0, -10.0), w));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToLab(Vec3::Zero(), w));
  // xyY needs the white only for black.
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3::Zero(), w));
  try {
    skin::xyzToLab(Vec3(0.2, 0.3, 0.4), w);
    QFAIL("xyzToLab accepted a non-positive white");
  } catch (const skin::Error& e) {
    QVERIFY2(QByteArray(e.what()).contains("white"), e.what());
  }
}

void TestColor::blackAndNegativeXyz() {
  const std::array<Vec3, 4> whites = {d65(), d50(), illuminantA(), 100.0 * d65()};
  for (const Vec3& w : whites) {
    const Vec3 lab = skin::xyzToLab(Vec3::Zero(), w);
    CHECKED(near(lab[0], 0.0, 1e-12, "L* of black"));
    QVERIFY(lab[1] == 0.0);
    QVERIFY(lab[2] == 0.0);
    CHECKED(nearVec(skin::labToXyz(Vec3::Zero(), w), Vec3::Zero(), 1e-15 * w[1], "XYZ of L* = 0"));
    // Black takes the white's chromaticity with Y = 0.
    const Vec3 xyY = skin::xyzToXyy(Vec3::Zero(), w);
    CHECKED(nearVec(xyY, Vec3(w[0] / w.sum(), w[1] / w.sum(), 0.0), 1e-15, "xyY of black"));
    QVERIFY(xyY[2] == 0.0);
    QVERIFY(skin::xyyToXyz(xyY) == Vec3::Zero());
  }
  const Vec3 xyYBlack = skin::xyzToXyy(Vec3::Zero(), d65());
  CHECKED(nearVec(xyYBlack, Vec3(0.3127, 0.3290, 0.0), 1e-15, "xyY of black under D65"));

  // Negative XYZ follow the linear branch: finite Lab, L* < 0 for Y < 0, and invertible.
  const Vec3 w = d65();
  for (const Vec3& xyz : {Vec3(-0.01, -0.02, -0.005), Vec3(-1.0, -1.0, -1.0), Vec3(0.3, -0.01, 0.2),
                          Vec3(-100.0, 50.0, -20.0)}) {
    const Vec3 lab = skin::xyzToLab(xyz, w);
    const QByteArray what = "negative XYZ " + str(xyz) + " -> Lab " + str(lab);
    QVERIFY2(lab.allFinite(), what.constData());
    if (xyz[1] < 0) QVERIFY2(lab[0] < 0.0, what.constData());
    CHECKED(nearVecRel(skin::labToXyz(lab, w), xyz, 1e-10, what.constData()));
  }
  const Vec3 labTiny = skin::xyzToLab(Vec3(-1e-300, -1e-300, -1e-300), w);
  QVERIFY(labTiny.allFinite());
  CHECKED(nearVec(labTiny, Vec3::Zero(), 1e-12, "Lab of a tiny negative XYZ"));
  // Negative L* goes back to negative Y (linear branch, no NaN from a cube root).
  const Vec3 xyzNeg = skin::labToXyz(Vec3(-20.0, 30.0, -40.0), w);
  QVERIFY(xyzNeg.allFinite());
  QVERIFY(xyzNeg[1] < 0.0);
  CHECKED(near(xyzNeg[1], -20.0 / kKappa * w[1], 1e-15, "Y of L* = -20"));
}

void TestColor::xyyDomain() {
  const Vec3 w = d65();
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3(-0.1, -0.1, -0.1), w));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3(-0.5, 0.2, 0.2), w));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3(-1e-300, 0.0, 0.0), w));
  // y = 0 has no XYZ unless Y = 0.
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyyToXyz(Vec3(0.3, 0.0, 0.5)));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyyToXyz(Vec3(0.3, 0.0, -0.5)));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::whiteFromChromaticity(0.3, 0.0));
  QVERIFY(skin::xyyToXyz(Vec3(0.3, 0.0, 0.0)) == Vec3::Zero());
  // Tiny but positive sums still have a chromaticity.
  const Vec3 xyY = skin::xyzToXyy(Vec3(1e-300, 2e-300, 3e-300), w);
  CHECKED(near(xyY[0], 1.0 / 6.0, 1e-15, "x of a tiny XYZ"));
  CHECKED(near(xyY[1], 2.0 / 6.0, 1e-15, "y of a tiny XYZ"));
  QVERIFY(xyY[2] == 2e-300);
}

void TestColor::lchDomain() {
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::lchToLab(Vec3(50.0, -1e-9, 30.0)));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::lchToLab(Vec3(50.0, -20.0, 30.0)));
  // C = 0 is valid for any hue.
  const Vec3 grey = skin::lchToLab(Vec3(50.0, 0.0, 123.0));
  QVERIFY(grey[0] == 50.0 && grey[1] == 0.0 && grey[2] == 0.0);

  // a = b = 0 gives h = 0 (also for negative zeros).
  for (const Vec3& lab : {Vec3(50.0, 0.0, 0.0), Vec3(50.0, -0.0, -0.0), Vec3(0.0, 0.0, -0.0)}) {
    const Vec3 lch = skin::labToLch(lab);
    QVERIFY(lch[1] == 0.0);
    QVERIFY(lch[2] == 0.0);
  }
  // The hue is in [0, 360) even where atan2 returns ±180° or a tiny negative angle.
  for (const Vec3& lab : {Vec3(50.0, -1.0, -0.0), Vec3(50.0, -1.0, 0.0), Vec3(50.0, 1.0, -1e-300),
                          Vec3(50.0, -1.0, -1e-300), Vec3(50.0, -1e-300, -1e-300),
                          Vec3(50.0, 1e-300, 0.0), Vec3(50.0, 0.0, -1.0)}) {
    const Vec3 lch = skin::labToLch(lab);
    const QByteArray what = "hue of " + str(lab) + " = " + num(lch[2]);
    QVERIFY2(lch[2] >= 0.0 && lch[2] < 360.0, what.constData());
  }
  CHECKED(near(skin::labToLch(Vec3(50.0, -1.0, -0.0))[2], 180.0, 1e-12, "hue of -a axis"));
  CHECKED(near(skin::labToLch(Vec3(50.0, 0.0, -1.0))[2], 270.0, 1e-12, "hue of -b axis"));
  CHECKED(near(skin::labToLch(Vec3(50.0, 0.0, 2.0))[2], 90.0, 1e-12, "hue of +b axis"));
  // Hues outside [0, 360) are accepted by lchToLab and wrap.
  CHECKED(nearVec(skin::lchToLab(Vec3(50.0, 10.0, 360.0)), Vec3(50.0, 10.0, 0.0), 1e-12, "h=360"));
  CHECKED(nearVec(skin::lchToLab(Vec3(50.0, 10.0, -90.0)), Vec3(50.0, 0.0, -10.0), 1e-12, "h<0"));
  CHECKED(nearVec(skin::lchToLab(Vec3(50.0, 10.0, 810.0)), Vec3(50.0, 0.0, 10.0), 1e-12, "h=810"));
}

void TestColor::integerEncodingClamps() {
  const auto c8 = skin::toSrgb8(Vec3(-0.2, 1.7, 0.5));
  QCOMPARE(static_cast<int>(c8[0]), 0);
  QCOMPARE(static_cast<int>(c8[1]), 255);
  QCOMPARE(static_cast<int>(c8[2]), 128);
  const auto c16 = skin::toSrgb16(Vec3(-0.2, 1.7, 0.5));
  QCOMPARE(static_cast<int>(c16[0]), 0);
  QCOMPARE(static_cast<int>(c16[1]), 65535);
  QCOMPARE(static_cast<int>(c16[2]), 32768);
  // Far outside the range.
  const auto f8 = skin::toSrgb8(Vec3(-1e300, 1e300, -0.0));
  QCOMPARE(static_cast<int>(f8[0]), 0);
  QCOMPARE(static_cast<int>(f8[1]), 255);
  QCOMPARE(static_cast<int>(f8[2]), 0);
  const auto f16 = skin::toSrgb16(Vec3(-1e300, 1e300, -0.0));
  QCOMPARE(static_cast<int>(f16[0]), 0);
  QCOMPARE(static_cast<int>(f16[1]), 65535);
  QCOMPARE(static_cast<int>(f16[2]), 0);
  // Rounding to nearest just inside the ends.
  const auto r8 = skin::toSrgb8(Vec3(0.5 / 255.0 - 1e-9, 1.0 - 0.5 / 255.0 + 1e-9, 1.0 / 255.0));
  QCOMPARE(static_cast<int>(r8[0]), 0);
  QCOMPARE(static_cast<int>(r8[1]), 255);
  QCOMPARE(static_cast<int>(r8[2]), 1);
}

void TestColor::srgbSignSymmetry() {
  for (const double x :
       {1e-300, 1e-5, 0.0031308, 0.0031309, 0.04045, 0.05, 0.18, 0.5, 1.0, 2.5, 1e6}) {
    const QByteArray what = "sign symmetry at " + num(x);
    QVERIFY2(skin::srgbEncode(-x) == -skin::srgbEncode(x), what.constData());
    QVERIFY2(skin::srgbDecode(-x) == -skin::srgbDecode(x), what.constData());
    QVERIFY2(skin::srgbEncode(x) > 0.0 && skin::srgbDecode(x) > 0.0, what.constData());
  }
  QVERIFY(skin::srgbEncode(-0.0) == 0.0);
  QVERIFY(skin::srgbDecode(-0.0) == 0.0);
  const Vec3 v(-0.3, 0.002, 1.2);
  QVERIFY(skin::srgbEncode(Vec3(-v)) == Vec3(-skin::srgbEncode(v)));
  QVERIFY(skin::srgbDecode(Vec3(-v)) == Vec3(-skin::srgbDecode(v)));
}

void TestColor::identicalColoursHaveZeroDeltaE() {
  std::vector<Vec3> colours = {Vec3::Zero(),
                               Vec3(50.0, 0.0, 0.0),
                               Vec3(50.0, 2.5, 0.0),
                               Vec3(50.0, 0.0, -2.5),
                               Vec3(100.0, 1e6, 1e6),
                               Vec3(-10.0, -200.0, 300.0),
                               kO4Lab1};
  for (const SharmaPair& p : kSharma) {
    colours.emplace_back(p.L1, p.a1, p.b1);
    colours.emplace_back(p.L2, p.a2, p.b2);
  }
  for (const Vec3& c : colours) {
    const QByteArray what = "delta E of " + str(c) + " with itself";
    QVERIFY2(skin::deltaE76(c, c) == 0.0, what.constData());
    QVERIFY2(skin::deltaE94(c, c) == 0.0, what.constData());
    QVERIFY2(skin::deltaE94(c, c, true) == 0.0, what.constData());
    QVERIFY2(skin::deltaE2000(c, c) == 0.0, what.constData());
    QVERIFY2(skin::deltaE2000(c, c, 2.0, 1.0, 1.0) == 0.0, what.constData());
    QVERIFY2(skin::deltaE(skin::DeltaEFormula::Ciede2000, c, c) == 0.0, what.constData());
  }
}

void TestColor::extremeDeltaE2000IsFinite() {
  const Vec3 big(100.0, 1e6, 1e6);
  for (const Vec3& other : {Vec3(100.0, -1e6, 1e6), Vec3(100.0, 1e6, -1e6), Vec3(0.0, 0.0, 0.0),
                            Vec3(100.0, 1e6, 1e6 + 1.0), Vec3(50.0, -1e6, -1e6)}) {
    const double d = skin::deltaE2000(big, other);
    const QByteArray what = "deltaE2000(" + str(big) + ", " + str(other) + ") = " + num(d);
    QVERIFY2(std::isfinite(d) && d > 0.0, what.constData());
    CHECKED(near(skin::deltaE2000(other, big), d, 1e-12 * std::max(d, 1.0), what.constData()));
    QVERIFY2(std::isfinite(skin::deltaE94(big, other)), what.constData());
    QVERIFY2(std::isfinite(skin::deltaE76(big, other)), what.constData());
  }
}

void TestColor::deltaEFormulaNames() {
  using skin::DeltaEFormula;
  QVERIFY(skin::parseDeltaEFormula("cie76") == DeltaEFormula::Cie76);
  QVERIFY(skin::parseDeltaEFormula("cie94") == DeltaEFormula::Cie94);
  QVERIFY(skin::parseDeltaEFormula("ciede2000") == DeltaEFormula::Ciede2000);
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::parseDeltaEFormula("cie2000x"));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::parseDeltaEFormula(""));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::parseDeltaEFormula("ciede2000 "));
  try {
    skin::parseDeltaEFormula("cie2000x");
    QFAIL("parseDeltaEFormula accepted 'cie2000x'");
  } catch (const skin::Error& e) {
    const QByteArray msg(e.what());
    QVERIFY2(msg.contains("cie2000x"), e.what());
    QVERIFY2(msg.contains("cie76") && msg.contains("cie94") && msg.contains("ciede2000"), e.what());
  }
}

// Cases found in review: overflow, weights, and xyY of zero-sum colours.
void TestColor::reviewFindings() {
  // Huge but finite chroma: the C^7 ratio no longer overflows into NaN (which max() hid as 0).
  const double big = skin::deltaE2000(Vec3(50, 1e50, 0), Vec3(50, -1e50, 0));
  QVERIFY(std::isfinite(big) && big > 1.0);  // S_C, S_H grow with chroma: bounded, not 0
  QVERIFY_THROWS_EXCEPTION(skin::Error,
                           skin::deltaE2000(Vec3(50, 1e200, 1e200), Vec3(50, -1e200, 0)));
  QVERIFY_THROWS_EXCEPTION(skin::Error,
                           skin::deltaE94(Vec3(50, 1e200, 1e200), Vec3(50, -1e200, 0)));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::deltaE76(Vec3(1e300, 0, 0), Vec3(-1e300, 0, 0)));
  for (double k : {0.0, -1.0, std::nan(""), double(INFINITY)}) {
    QVERIFY_THROWS_EXCEPTION(skin::Error,
                             skin::deltaE2000(Vec3(50, 1, 1), Vec3(50, 2, 2), k, 1, 1));
    QVERIFY_THROWS_EXCEPTION(skin::Error,
                             skin::deltaE2000(Vec3(50, 1, 1), Vec3(50, 2, 2), 1, k, 1));
    QVERIFY_THROWS_EXCEPTION(skin::Error,
                             skin::deltaE2000(Vec3(50, 1, 1), Vec3(50, 2, 2), 1, 1, k));
  }
  const Vec3 d65(0.95047, 1, 1.08883);
  // A zero sum that is not black has no chromaticity.
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3(1, -1, 0), d65));
  // The white is checked even when it is not needed.
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::xyzToXyy(Vec3(0.2, 0.3, 0.4), Vec3(NAN, 1, 1)));
}

void TestColor::colormapsArePerceptuallyUniform() {
  const Vec3 d65(0.95047, 1.0, 1.08883);
  QCOMPARE(skin::builtinColormaps().size(), std::size_t(4));
  for (const skin::Colormap& m : skin::builtinColormaps()) {
    const QByteArray name = QByteArray::fromStdString(m.name);
    // Equal ΔE76 steps along the polyline: only a step across a corner (a shorter chord) may
    // differ from the others, by less than 15 %. Each half of a diverging map on its own.
    for (std::size_t half = 0; half < (m.diverging ? 2u : 1u); ++half) {
      const std::size_t from = m.diverging ? half * 128 : 0, to = m.diverging ? from + 128 : 256;
      std::vector<double> steps;
      for (std::size_t k = from + 1; k < to; ++k) steps.push_back((m.lab[k] - m.lab[k - 1]).norm());
      std::vector<double> sorted = steps;
      std::sort(sorted.begin(), sorted.end());
      const double median = sorted[sorted.size() / 2];
      std::size_t off = 0;
      for (double st : steps) {
        QVERIFY2(st < median * 1.001 && st > median * 0.85, name + " step " + skin::test::num(st));
        off += std::abs(st / median - 1) > 1e-3;
      }
      QVERIFY2(off < m.controlLab.size(), name + " uneven steps: " + QByteArray::number(int(off)));
    }
    for (std::size_t k = 0; k < 256; ++k) {
      // Inside the sRGB gamut before any clipping.
      const Vec3 rgb = skin::xyzToLinearSrgb(skin::labToXyz(m.lab[k], d65));
      QVERIFY2(rgb.minCoeff() > -1e-4 && rgb.maxCoeff() < 1 + 1e-4,
               name + " entry " + QByteArray::number(int(k)) + " " + skin::test::str(rgb));
      // Lightness: rising for sequential maps, falling then rising about the centre otherwise.
      if (k == 0) continue;
      const double dL = m.lab[k][0] - m.lab[k - 1][0];
      if (!m.diverging)
        QVERIFY2(dL > 0, name);
      else if (k != 128)  // 127 and 128 straddle the centre
        QVERIFY2(k < 128 ? dL > 0 : dL < 0, name + " at " + QByteArray::number(int(k)));
    }
    // The bytes agree with the CIELAB samples (display sRGB of each).
    const auto mid = skin::fromSrgb8({m.srgb8[128][0], m.srgb8[128][1], m.srgb8[128][2]});
    const Vec3 back = skin::xyzToLab(skin::linearSrgbToXyz(skin::srgbDecode(mid)), d65);
    QVERIFY2((back - m.lab[128]).norm() < 1.0, name);
  }
  // A diverging map's centre is its light middle point, at t = 0.5.
  const skin::Colormap& balance = skin::findColormap("balance");
  QVERIFY(balance.diverging);
  QVERIFY((balance.lab[127] - Vec3(95, 0, 0)).norm() < 1.0);
  QVERIFY((balance.lab[128] - Vec3(95, 0, 0)).norm() < 1.0);
}

void TestColor::colormapExtremesAndErrors() {
  const skin::Colormap& m = skin::findColormap("lagoon");
  QCOMPARE(m.at(-5), m.srgb8[0]);
  QCOMPARE(m.at(0), m.srgb8[0]);
  QCOMPARE(m.at(1), m.srgb8[255]);
  QCOMPARE(m.at(7), m.srgb8[255]);
  QCOMPARE(m.at(skin::test::kNaN), m.srgb8[0]);
  QCOMPARE(m.at(skin::test::kInf), m.srgb8[255]);
  QCOMPARE(m.at(0.5), m.srgb8[128]);
  QVERIFY(skin::test::errorOf([] { skin::findColormap("viridis"); }).contains("lagoon"));
  QVERIFY(!skin::test::errorOf([] { skin::makeColormap("x", "", {Vec3(50, 0, 0)}); }).isEmpty());
  QVERIFY(!skin::test::errorOf([] {
             skin::makeColormap("x", "", {Vec3(50, 0, 0), Vec3(50, 0, 0)});
           }).isEmpty());
  QVERIFY(!skin::test::errorOf([] {
             skin::makeColormap("x", "", {Vec3(20, 0, 0), Vec3(90, 0, 0)}, true);
           }).isEmpty());
}

// Holds when fn throws skin::Error whose message contains every needle.
template <class F>
void expectErrorContaining(F&& fn, std::initializer_list<const char*> needles, const char* what) {
  const QString message = errorOf(std::forward<F>(fn));
  QVERIFY2(!message.isEmpty(), (QByteArray(what) + ": no skin::Error").constData());
  for (const char* n : needles)
    QVERIFY2(message.contains(QString::fromUtf8(n)),
             (QByteArray(what) + ": '" + message.toUtf8() + "' lacks '" + n + "'").constData());
}

void TestColor::overflowingResultsThrow() {
  // Issue 24 item 15: finite inputs whose results overflow gave [null, null, null] with exit 0.
  const Vec3 d65(95.047, 100.0, 108.883);
  CHECKED(expectErrorContaining([&] { skin::labToXyz(Vec3(1e300, 0, 0), d65); },
                                {"L*a*b*", "1e+300", "no finite XYZ"}, "Lab L = 1e300"));
  CHECKED(expectErrorContaining([&] { skin::labToXyz(Vec3(50, 1e300, 0), d65); },
                                {"L*a*b*", "no finite XYZ"}, "Lab a = 1e300"));
  CHECKED(expectErrorContaining([&] { skin::labToXyz(Vec3(50, 0, -1e300), d65); },
                                {"L*a*b*", "no finite XYZ"}, "Lab b = -1e300"));
  // A huge L* whose XYZ is still finite (f_y³ · 100 ≈ 6e307) converts.
  const Vec3 big = skin::labToXyz(Vec3(1e104, 0, 0), d65);
  QVERIFY2(std::isfinite(big.maxCoeff()) && big[1] > 1e307, str(big).constData());
  // A subnormal white divides finite XYZ into infinities.
  const Vec3 tiny(1e-320, 1e-320, 1e-320);
  CHECKED(expectErrorContaining([&] { skin::xyzToLab(Vec3(50, 50, 50), tiny); },
                                {"XYZ", "white", "no finite L*a*b*"}, "white 1e-320"));
  CHECKED(expectErrorContaining([&] { skin::xyyToXyz(Vec3(0.3, 1e-320, 1.0)); },
                                {"xyY", "no finite XYZ"}, "xyY y = 1e-320"));
  CHECKED(expectErrorContaining([&] { skin::linearSrgbToXyz(Vec3(1.7e308, 1.7e308, 1.7e308)); },
                                {"linear sRGB", "no finite XYZ"}, "linear sRGB 1.7e308"));
  CHECKED(expectErrorContaining([&] { skin::xyzToLinearSrgb(Vec3(1e308, -1e308, 0)); },
                                {"XYZ", "no finite linear sRGB"}, "XYZ (1e308, -1e308, 0)"));
  CHECKED(expectErrorContaining([&] { skin::labToLch(Vec3(50, 1.7e308, 1.7e308)); },
                                {"L*a*b*", "no finite LCh"}, "chroma of (1.7e308, 1.7e308)"));
  // A white Y near DBL_MAX: Z = 1.089 Y overflows the white.
  const skin::Observer observer = skin::loadObserver("2");
  const skin::Spectrum d65Light = skin::loadIlluminant("D65", observer.grid);
  CHECKED(expectErrorContaining([&] { skin::Colorimeter(observer, d65Light, 1.7e308); },
                                {"white Y", "overflows"}, "Colorimeter white Y 1.7e308"));
  QVERIFY_THROWS_NO_EXCEPTION(skin::Colorimeter(observer, d65Light, 1e300));
  // Just inside: the chroma of (1e308, 1e308) is finite.
  const Vec3 lch = skin::labToLch(Vec3(50, 1e308, 1e308));
  QVERIFY2(std::isfinite(lch[1]) && std::abs(lch[2] - 45.0) < 1e-12, str(lch).constData());
}

void TestColor::hugeXyzKeepsItsChromaticity() {
  // X + Y + Z overflowed to infinity and every chromaticity became 0.
  const Vec3 d65(95.047, 100.0, 108.883);
  const Vec3 xyY = skin::xyzToXyy(Vec3(1e308, 1e308, 1e308), d65);
  CHECKED(nearRel(xyY[0], 1.0 / 3.0, 1e-15, "x of (1e308, 1e308, 1e308)"));
  CHECKED(nearRel(xyY[1], 1.0 / 3.0, 1e-15, "y of (1e308, 1e308, 1e308)"));
  QCOMPARE(xyY[2], 1e308);
  const Vec3 small = skin::xyzToXyy(Vec3(3e-320, 2e-320, 5e-320), d65);
  CHECKED(nearRel(small[0], 0.3, 1e-3, "x of subnormal XYZ"));  // subnormals carry few digits
}

// EXHAUSTIVE: every float from the largest one not above ε (CIELAB's linear branch takes
// t <= ε, so the cube root sees t > ε) to 4.
void TestColor::fastCbrtFloatsReachingLab() {
  const float lo = std::nextafter(static_cast<float>(kEpsilon), 0.0f);
  QVERIFY(lo <= kEpsilon);
  requireContract(sweepFloats(floatBits(lo), floatBits(4.0f), 1), "every float in [eps, 4]");
}

// STRIDED: every 101st float from 4 to FLT_MAX (10 million values), and every 101st from the
// smallest subnormal to ε (inputs CIELAB never gives the cube root, but fastCbrt takes).
void TestColor::fastCbrtFloatsOutsideLabRange() {
  requireContract(sweepFloats(floatBits(4.0f), floatBits(std::numeric_limits<float>::max()), 101),
                  "every 101st float in [4, FLT_MAX]");
  requireContract(sweepFloats(1, floatBits(static_cast<float>(kEpsilon)), 101),
                  "every 101st float in (0, eps]");
}

// Faithful in double: within 1 ulp of the exact cube root, on a stride of the Lab range and on
// random doubles (not floats) over the whole exponent range.
void TestColor::fastCbrtFaithfulInDouble() {
  double worst = 0;
  std::uint64_t rounded = 0, count = 0;
  const std::uint32_t lo = floatBits(static_cast<float>(kEpsilon)), hi = floatBits(4.0f);
  for (std::uint32_t p = lo; p <= hi; p += 7) {
    const double e = ulpsFromExact(std::bit_cast<float>(p));
    worst = std::max(worst, e);
    rounded += e <= 0.5 ? 1 : 0;
    ++count;
  }
  std::mt19937_64 rng(20261222);
  std::uniform_real_distribution<double> mantissa(1.0, 2.0);
  std::uniform_int_distribution<int> exponent(-1020, 1020);
  for (int i = 0; i < 2'000'000; ++i) {
    const double x = std::ldexp(mantissa(rng), exponent(rng));
    const double e = ulpsFromExact(x);
    worst = std::max(worst, e);
    rounded += e <= 0.5 ? 1 : 0;
    ++count;
    // glibc's cbrt is itself up to 3.3 ulp off over all doubles (x = 3.0849282318492646e233:
    // fastCbrt 0.7 ulp from the exact root, glibc 3.3, 4 apart): a little more than 3 apart.
    QVERIFY2(ulps(fastCbrt(x), std::cbrt(x)) <= 5, num(x).constData());
  }
  const QByteArray msg = "max error " + num(worst) + " ulp";
  QVERIFY2(worst < 1.0, msg.constData());
  // The header says about 89% are the correctly rounded result.
  QVERIFY2(static_cast<double>(rounded) / static_cast<double>(count) > 0.85, msg.constData());
  qInfo("max error %.3f ulp; %.1f%% correctly rounded", worst,
        100.0 * static_cast<double>(rounded) / static_cast<double>(count));
}

void TestColor::fastCbrtExtremes() {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  QCOMPARE(std::bit_cast<std::uint64_t>(fastCbrt(0.0)), std::bit_cast<std::uint64_t>(0.0));
  QCOMPARE(std::bit_cast<std::uint64_t>(fastCbrt(-0.0)), std::bit_cast<std::uint64_t>(-0.0));
  QCOMPARE(fastCbrt(inf), inf);
  QCOMPARE(fastCbrt(-inf), -inf);
  QVERIFY(std::isnan(fastCbrt(nan)));
  QVERIFY(std::isnan(fastCbrt(-nan)));
  // Subnormals go to std::cbrt itself (glibc is more than 1 ulp off there; CIELAB never takes
  // their cube root): the same bits.
  for (const double c : {std::numeric_limits<double>::denorm_min(), 1e-310,
                         std::nextafter(std::numeric_limits<double>::min(), 0.0)}) {
    const double x = atRunTime(c);
    QCOMPARE(std::bit_cast<std::uint64_t>(fastCbrt(x)), std::bit_cast<std::uint64_t>(std::cbrt(x)));
    QCOMPARE(fastCbrt(-x), -fastCbrt(x));
  }
  // The smallest and largest normals, the exponent-range ends and the ends of the reduced
  // interval [1, 8): faithful, and within 3 ulp of std::cbrt.
  for (const double c :
       {std::numeric_limits<double>::min(), std::numeric_limits<double>::max(), 1e-300, 1e300,
        std::ldexp(1.0, 1023), std::ldexp(1.0, -1022), std::ldexp(1.5, -1021), kEpsilon,
        std::nextafter(kEpsilon, 1.0), std::nextafter(8.0, 0.0), std::nextafter(1.0, 2.0),
        std::nextafter(1.0, 0.0), std::nextafter(2.0, 0.0), std::nextafter(4.0, 0.0)}) {
    const double x = atRunTime(c);
    QVERIFY2(ulps(fastCbrt(x), std::cbrt(x)) <= 3, num(x).constData());
    QVERIFY2(ulpsFromExact(x) < 1.0, num(x).constData());
    QCOMPARE(fastCbrt(-x), -fastCbrt(x));
  }
  QCOMPARE(fastCbrt(1.0), 1.0);
  QCOMPARE(fastCbrt(8.0), 2.0);
  QCOMPARE(fastCbrt(27.0), 3.0);
  QCOMPARE(fastCbrt(0.125), 0.5);
  QCOMPARE(fastCbrt(std::ldexp(1.0, 999)), std::ldexp(1.0, 333));
  QCOMPARE(fastCbrt(std::ldexp(1.0, -1020)), std::ldexp(1.0, -340));
}

// FastLab (fastCbrt) against xyzToLab (std::cbrt): within a few 1e-14, the same errors.
void TestColor::fastLabAgreesWithXyzToLab() {
  const skin::Vec3 white(95.047, 100.0, 108.883);
  const skin::FastLab lab(white);
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> u(-5.0, 150.0);
  std::vector<skin::Vec3> xyz(200000), spanOut(xyz.size());
  for (auto& v : xyz) v = skin::Vec3(u(rng), u(rng), u(rng));
  lab(xyz, spanOut);
  double worst = 0;
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    const skin::Vec3 got = lab(xyz[i]);
    QCOMPARE(spanOut[i], got);
    worst = std::max(worst, (got - skin::xyzToLab(xyz[i], white)).cwiseAbs().maxCoeff());
  }
  QVERIFY2(worst < 1e-12, num(worst).constData());
  QCOMPARE(lab(white), skin::Vec3(100.0, 0.0, 0.0));
  QCOMPARE(lab(skin::Vec3::Zero()), skin::xyzToLab(skin::Vec3::Zero(), white));
  // The errors are xyzToLab's, word for word.
  const double inf = std::numeric_limits<double>::infinity();
  for (const skin::Vec3& bad : {skin::Vec3(std::nan(""), 1, 1), skin::Vec3(1, inf, 1),
                                skin::Vec3(1, 1, -inf), skin::Vec3(1e308, 1, 1)}) {
    const skin::FastLab tiny(skin::Vec3(1e-300, 1e-300, 1e-300));
    const QString expected = skin::test::errorOf([&] { skin::xyzToLab(bad, tiny.white()); });
    QVERIFY(!expected.isEmpty());
    QCOMPARE(skin::test::errorOf([&] { tiny(bad); }), expected);
  }
  QVERIFY(!skin::test::errorOf([] { skin::FastLab(skin::Vec3(1, 0, 1)); }).isEmpty());
  QVERIFY(!skin::test::errorOf([] { skin::FastLab(skin::Vec3(1, std::nan(""), 1)); }).isEmpty());
}

QTEST_APPLESS_MAIN(TestColor)
#include "test_color.moc"

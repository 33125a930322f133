#include "core/color/conversions.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/util/error.h"

namespace skin {
namespace {

constexpr double kEpsilon = 216.0 / 24389.0;  // (6/29)^3
constexpr double kKappa = 24389.0 / 27.0;

double labF(double t) {
  return t > kEpsilon ? std::cbrt(t) : (kKappa * t + 16.0) / 116.0;
}
double labFInverse(double f) {
  const double f3 = f * f * f;
  return f3 > kEpsilon ? f3 : (116.0 * f - 16.0) / kKappa;
}

void requirePositiveWhite(const Vec3& white) {
  requireFinite(white, "reference white");
  if (!(white.minCoeff() > 0))
    fail("reference white (", white[0], ", ", white[1], ", ", white[2],
         ") must be positive in X, Y and Z");
}

// Colour differences of finite but astronomically large coordinates can overflow.
double finiteDifference(double de) {
  if (!std::isfinite(de)) fail("colour difference overflows: the L*a*b* values are out of range");
  return de;
}

// Finite inputs can still give infinite results (L* = 1e300 cubes past DBL_MAX, a subnormal
// white divides into infinity): those are errors naming the input, never silent infinities.
const Vec3& finiteResult(const Vec3& out, const char* from, const Vec3& in, const char* to) {
  if (!out.allFinite())
    fail(from, " (", in[0], ", ", in[1], ", ", in[2], ") has no finite ", to,
         ": the result overflows");
  return out;
}

// Chromaticity coordinates of v, computed on v scaled by its largest component so that the sum
// cannot overflow (X = Y = Z = 1e308).
Vec3 chromaticity(const Vec3& v) {
  const Vec3 scaled = v / v.cwiseAbs().maxCoeff();
  const double sum = scaled.sum();
  if (!(sum > 0))
    fail("XYZ (", v[0], ", ", v[1], ", ", v[2], ") has a non-positive sum: no chromaticity");
  return {scaled[0] / sum, scaled[1] / sum, v[1]};
}

double degrees(double rad) {
  return rad * 180.0 / std::numbers::pi;
}
double radians(double deg) {
  return deg * std::numbers::pi / 180.0;
}

}  // namespace

void requireFinite(const Vec3& v, const char* what) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(v[i]))
      fail(what, " component ", i + 1, " is ", std::isnan(v[i]) ? "NaN" : "infinite");
}

Vec3 xyzToXyy(const Vec3& xyz, const Vec3& white) {
  requireFinite(xyz, "XYZ");
  requirePositiveWhite(white);
  if (xyz.isZero(0.0)) {
    const Vec3 w = chromaticity(white);
    return {w[0], w[1], 0.0};
  }
  return chromaticity(xyz);
}

Vec3 xyyToXyz(const Vec3& xyY) {
  requireFinite(xyY, "xyY");
  const double x = xyY[0], y = xyY[1], Y = xyY[2];
  if (y == 0.0) {
    if (Y == 0.0) return Vec3::Zero();
    fail("xyY with y = 0 and Y = ", Y, " has no XYZ");
  }
  return finiteResult({x * Y / y, Y, (1.0 - x - y) * Y / y}, "xyY", xyY, "XYZ");
}

Vec3 whiteFromChromaticity(double x, double y, double Y) {
  return xyyToXyz({x, y, Y});
}

Vec3 xyzToLab(const Vec3& xyz, const Vec3& white) {
  requireFinite(xyz, "XYZ");
  requirePositiveWhite(white);
  const double fx = labF(xyz[0] / white[0]);
  const double fy = labF(xyz[1] / white[1]);
  const double fz = labF(xyz[2] / white[2]);
  const Vec3 lab(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
  if (!lab.allFinite())
    fail("XYZ (", xyz[0], ", ", xyz[1], ", ", xyz[2], ") against the white (", white[0], ", ",
         white[1], ", ", white[2], ") has no finite L*a*b*: the ratio overflows");
  return lab;
}

Vec3 labToXyz(const Vec3& lab, const Vec3& white) {
  requireFinite(lab, "L*a*b*");
  requirePositiveWhite(white);
  const double fy = (lab[0] + 16.0) / 116.0;
  const double fx = fy + lab[1] / 500.0;
  const double fz = fy - lab[2] / 200.0;
  // Y uses L* directly below the threshold so that L* = 8 (the branch point) is exact.
  const double yr = lab[0] > kKappa * kEpsilon ? fy * fy * fy : lab[0] / kKappa;
  return finiteResult({labFInverse(fx) * white[0], yr * white[1], labFInverse(fz) * white[2]},
                      "L*a*b*", lab, "XYZ");
}

Vec3 labToLch(const Vec3& lab) {
  requireFinite(lab, "L*a*b*");
  const double c = std::hypot(lab[1], lab[2]);
  if (!std::isfinite(c))
    fail("L*a*b* (", lab[0], ", ", lab[1], ", ", lab[2],
         ") has no finite LCh: the chroma overflows");
  double h = c == 0.0 ? 0.0 : degrees(std::atan2(lab[2], lab[1]));
  if (h < 0) h += 360.0;
  if (h >= 360.0) h -= 360.0;
  return {lab[0], c, h};
}

Vec3 lchToLab(const Vec3& lch) {
  requireFinite(lch, "LCh");
  if (lch[1] < 0) fail("LCh chroma ", lch[1], " is negative");
  const double h = radians(lch[2]);
  return {lch[0], lch[1] * std::cos(h), lch[1] * std::sin(h)};
}

Vec3 xyzToLinearSrgb(const Vec3& xyz) {
  requireFinite(xyz, "XYZ");
  Mat3 m;
  m << 3.2406, -1.5372, -0.4986, -0.9689, 1.8758, 0.0415, 0.0557, -0.2040, 1.0570;
  return finiteResult(m * xyz, "XYZ", xyz, "linear sRGB");
}

Vec3 linearSrgbToXyz(const Vec3& rgb) {
  requireFinite(rgb, "linear sRGB");
  Mat3 m;
  m << 0.4124, 0.3576, 0.1805, 0.2126, 0.7152, 0.0722, 0.0193, 0.1192, 0.9505;
  return finiteResult(m * rgb, "linear sRGB", rgb, "XYZ");
}

double srgbEncode(double v) {
  requireFinite(v, "linear sRGB value");
  const double a = std::abs(v);
  const double e = a <= 0.0031308 ? 12.92 * a : 1.055 * std::pow(a, 1.0 / 2.4) - 0.055;
  return std::copysign(e, v);
}

double srgbDecode(double v) {
  requireFinite(v, "encoded sRGB value");
  const double a = std::abs(v);
  const double l = a <= 0.04045 ? a / 12.92 : std::pow((a + 0.055) / 1.055, 2.4);
  return std::copysign(l, v);
}

Vec3 srgbEncode(const Vec3& v) {
  return {srgbEncode(v[0]), srgbEncode(v[1]), srgbEncode(v[2])};
}
Vec3 srgbDecode(const Vec3& v) {
  return {srgbDecode(v[0]), srgbDecode(v[1]), srgbDecode(v[2])};
}

Eigen::Matrix<std::uint8_t, 3, 1> toSrgb8(const Vec3& encoded) {
  requireFinite(encoded, "encoded sRGB");
  Eigen::Matrix<std::uint8_t, 3, 1> out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<std::uint8_t>(std::lround(std::clamp(encoded[i], 0.0, 1.0) * 255.0));
  return out;
}

Eigen::Matrix<std::uint16_t, 3, 1> toSrgb16(const Vec3& encoded) {
  requireFinite(encoded, "encoded sRGB");
  Eigen::Matrix<std::uint16_t, 3, 1> out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<std::uint16_t>(std::lround(std::clamp(encoded[i], 0.0, 1.0) * 65535.0));
  return out;
}

Vec3 fromSrgb8(const Eigen::Matrix<std::uint8_t, 3, 1>& v) {
  return v.cast<double>() / 255.0;
}
Vec3 fromSrgb16(const Eigen::Matrix<std::uint16_t, 3, 1>& v) {
  return v.cast<double>() / 65535.0;
}

double deltaE76(const Vec3& lab1, const Vec3& lab2) {
  requireFinite(lab1, "L*a*b* 1");
  requireFinite(lab2, "L*a*b* 2");
  return finiteDifference((lab1 - lab2).norm());
}

double deltaE94(const Vec3& lab1, const Vec3& lab2, bool textiles) {
  requireFinite(lab1, "L*a*b* 1");
  requireFinite(lab2, "L*a*b* 2");
  const double kL = textiles ? 2.0 : 1.0, k1 = textiles ? 0.048 : 0.045,
               k2 = textiles ? 0.014 : 0.015;
  const double c1 = std::hypot(lab1[1], lab1[2]), c2 = std::hypot(lab2[1], lab2[2]);
  const double dL = lab1[0] - lab2[0], dC = c1 - c2;
  const double da = lab1[1] - lab2[1], db = lab1[2] - lab2[2];
  // ΔH² can come out a hair negative by rounding; it is a square, so clamp at zero.
  const double dH2 = std::max(0.0, finiteDifference(da * da + db * db - dC * dC));
  const double sC = 1.0 + k1 * c1, sH = 1.0 + k2 * c1;
  const double tL = dL / kL, tC = dC / sC;
  return finiteDifference(std::sqrt(tL * tL + tC * tC + dH2 / (sH * sH)));
}

namespace {

// C⁷ / (C⁷ + 25⁷) written so that it cannot overflow for huge chroma; (25/C)⁷ by four
// multiplications rather than std::pow (a few ulps apart, at a fraction of the cost).
double chromaRatio7(double c) {
  if (!(c > 0)) return 0.0;
  const double x = 25.0 / c, x2 = x * x;
  return 1.0 / (1.0 + x2 * x2 * x2 * x);
}

// √(a² + b²) directly where the squares can neither overflow nor underflow, std::hypot (slower,
// but safe at the extremes) otherwise.
double chroma(double a, double b) {
  const double s = a * a + b * b;
  return s > 1e-300 && s < 1e300 ? std::sqrt(s) : std::hypot(a, b);
}

// cos and sin of 30°, 6° and 63°, the phase offsets of T in CIEDE2000.
constexpr double kCos30 = 0.8660254037844387, kCos6 = 0.9945218953682733,
                 kSin6 = 0.10452846326765347, kCos63 = 0.4539904997395468,
                 kSin63 = 0.8910065241883678;

}  // namespace

double deltaE2000(const Vec3& lab1, const Vec3& lab2, double kL, double kC, double kH) {
  requireFinite(lab1, "L*a*b* 1");
  requireFinite(lab2, "L*a*b* 2");
  for (double k : {kL, kC, kH})
    if (!std::isfinite(k) || !(k > 0))
      fail("CIEDE2000 weights kL, kC, kH must be positive, got ", k);
  const double L1 = lab1[0], a1 = lab1[1], b1 = lab1[2];
  const double L2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
  const double C1 = chroma(a1, b1), C2 = chroma(a2, b2);
  const double Cbar = 0.5 * (C1 + C2);
  const double G = 0.5 * (1.0 - std::sqrt(chromaRatio7(Cbar)));
  const double a1p = (1.0 + G) * a1, a2p = (1.0 + G) * a2;
  const double C1p = chroma(a1p, b1), C2p = chroma(a2p, b2);
  const double dLp = L2 - L1, dCp = C2p - C1p;
  const double Lbarp = 0.5 * (L1 + L2), Cbarp = 0.5 * (C1p + C2p);
  // ΔH′ = 2√(C1′C2′) sin(Δh′/2) and the mean hue h̄′ (with its cosine and sine, for T).
  double dHp = 0.0, hbarp = 0.0, c1 = 1.0, s1 = 0.0;
  if (C1p * C2p != 0.0 && a1p * a2p + b1 * b2 >= 0.0) {
    // Hues at most 90° apart (every fit residual): h̄′ is the direction halfway along the
    // shorter arc, which is the rule's mean hue, and sin(Δh′/2) is half the distance between
    // the unit hue vectors, signed by the turn from the first to the second. One arctangent
    // instead of two, and no sine or cosine of an angle.
    const double r1 = 1.0 / C1p, r2 = 1.0 / C2p;
    const double u1a = a1p * r1, u1b = b1 * r1, u2a = a2p * r2, u2b = b2 * r2;
    const double sa = u1a + u2a, sb = u1b + u2b, rlen = 1.0 / std::sqrt(sa * sa + sb * sb);
    c1 = sa * rlen;
    s1 = sb * rlen;
    hbarp = degrees(std::atan2(sb, sa));
    if (hbarp < 0) hbarp += 360.0;
    const double da = u2a - u1a, db = u2b - u1b;
    const double half = 0.5 * std::sqrt(da * da + db * db);
    dHp = 2.0 * std::sqrt(C1p * C2p) * (u1a * u2b - u1b * u2a < 0 ? -half : half);
  } else {
    // The rule as published (Sharma et al. 2005, Eqs. 10-14), from the two hue angles.
    auto hue = [](double b, double ap) {
      if (b == 0.0 && ap == 0.0) return 0.0;
      double h = degrees(std::atan2(b, ap));
      return h < 0 ? h + 360.0 : h;
    };
    const double h1p = hue(b1, a1p), h2p = hue(b2, a2p);
    double dhp = 0.0;
    hbarp = h1p + h2p;
    if (C1p * C2p != 0.0) {
      dhp = h2p - h1p;
      if (dhp > 180.0)
        dhp -= 360.0;
      else if (dhp < -180.0)
        dhp += 360.0;
      if (std::abs(h1p - h2p) <= 180.0)
        hbarp = 0.5 * (h1p + h2p);
      else if (h1p + h2p < 360.0)
        hbarp = 0.5 * (h1p + h2p + 360.0);
      else
        hbarp = 0.5 * (h1p + h2p - 360.0);
    }
    dHp = 2.0 * std::sqrt(C1p * C2p) * std::sin(radians(dhp / 2.0));
    c1 = std::cos(radians(hbarp));
    s1 = std::sin(radians(hbarp));
  }
  // T = 1 − 0.17 cos(h̄′ − 30°) + 0.24 cos 2h̄′ + 0.32 cos(3h̄′ + 6°) − 0.20 cos(4h̄′ − 63°), from
  // the cosine and sine of h̄′ by the multiple-angle identities rather than four cosines.
  const double c2 = c1 * c1 - s1 * s1, s2 = 2.0 * s1 * c1;
  const double c3 = c2 * c1 - s2 * s1, s3 = s2 * c1 + c2 * s1;
  const double c4 = c2 * c2 - s2 * s2, s4 = 2.0 * s2 * c2;
  const double T = 1.0 - 0.17 * (c1 * kCos30 + s1 * 0.5) + 0.24 * c2 +
                   0.32 * (c3 * kCos6 - s3 * kSin6) - 0.20 * (c4 * kCos63 + s4 * kSin63);
  const double dTheta = 30.0 * std::exp(-std::pow((hbarp - 275.0) / 25.0, 2.0));
  const double RC = 2.0 * std::sqrt(chromaRatio7(Cbarp));
  const double Lm = (Lbarp - 50.0) * (Lbarp - 50.0);
  const double SL = 1.0 + 0.015 * Lm / std::sqrt(20.0 + Lm);
  const double SC = 1.0 + 0.045 * Cbarp;
  const double SH = 1.0 + 0.015 * Cbarp * T;
  const double RT = -std::sin(radians(2.0 * dTheta)) * RC;
  const double tL = dLp / (kL * SL), tC = dCp / (kC * SC), tH = dHp / (kH * SH);
  // The rotation term can push the sum a rounding error below zero for tiny differences.
  const double sum = finiteDifference(tL * tL + tC * tC + tH * tH + RT * tC * tH);
  return std::sqrt(std::max(0.0, sum));
}

DeltaEFormula parseDeltaEFormula(std::string_view s) {
  if (s == "cie76") return DeltaEFormula::Cie76;
  if (s == "cie94") return DeltaEFormula::Cie94;
  if (s == "ciede2000") return DeltaEFormula::Ciede2000;
  fail("delta-E formula '", s, "': expected cie76, cie94 or ciede2000");
}

double deltaE(DeltaEFormula f, const Vec3& lab1, const Vec3& lab2) {
  switch (f) {
    case DeltaEFormula::Cie76:
      return deltaE76(lab1, lab2);
    case DeltaEFormula::Cie94:
      return deltaE94(lab1, lab2);
    case DeltaEFormula::Ciede2000:
      return deltaE2000(lab1, lab2);
  }
  return deltaE2000(lab1, lab2);
}

}  // namespace skin

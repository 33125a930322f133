#pragma once
// CIE colour spaces and differences. XYZ may be on any scale as long as the reference white
// uses the same one (skinstudio's spectral path produces Y = 100 for the perfect reflector; the
// sRGB functions take Y = 1). Inputs that are NaN or infinite throw skin::Error; the few domain
// limits are documented per function and never produce a silent NaN.
#include <Eigen/Core>
#include <cstdint>
#include <string_view>

namespace skin {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Throws skin::Error naming `what` if any component is NaN or infinite.
void requireFinite(const Vec3& v, const char* what);

// xyY from XYZ. Black (X+Y+Z = 0) takes the chromaticity of `white` with Y = 0 (as CIE 15
// recommends for achromatic black); a negative X+Y+Z has no chromaticity and throws.
Vec3 xyzToXyy(const Vec3& xyz, const Vec3& white);
// Y must be finite; y = 0 has no XYZ unless Y = 0 (then black); y = 0 with Y != 0 throws.
Vec3 xyyToXyz(const Vec3& xyY);
Vec3 whiteFromChromaticity(double x, double y, double Y = 1.0);

// CIELAB with the CIE exact constants ε = 216/24389, κ = 24389/27. The white must be positive
// in every component. Negative XYZ are valid and follow the linear branch of f.
Vec3 xyzToLab(const Vec3& xyz, const Vec3& white);
Vec3 labToXyz(const Vec3& lab, const Vec3& white);
// LCh(ab): h in degrees [0, 360); a = b = 0 gives h = 0.
Vec3 labToLch(const Vec3& lab);
// C must be ≥ 0 (throws otherwise).
Vec3 lchToLab(const Vec3& lch);

// sRGB per IEC 61966-2-1 with its 4-digit matrices (XYZ on Y = 1, D65-referred).
Vec3 xyzToLinearSrgb(const Vec3& xyz);
Vec3 linearSrgbToXyz(const Vec3& rgb);
// Transfer functions. Values outside [0, 1] are extended symmetrically about 0 (sign(v)·f(|v|)),
// so out-of-gamut colours survive a float round trip.
double srgbEncode(double linear);
double srgbDecode(double encoded);
Vec3 srgbEncode(const Vec3& linear);
Vec3 srgbDecode(const Vec3& encoded);
// Integer encodings clamp to [0, 1] first (documented clamp) and round to nearest.
Eigen::Matrix<std::uint8_t, 3, 1> toSrgb8(const Vec3& encoded);
Eigen::Matrix<std::uint16_t, 3, 1> toSrgb16(const Vec3& encoded);
Vec3 fromSrgb8(const Eigen::Matrix<std::uint8_t, 3, 1>& v);
Vec3 fromSrgb16(const Eigen::Matrix<std::uint16_t, 3, 1>& v);

double deltaE76(const Vec3& lab1, const Vec3& lab2);
// CIE94; graphic-arts weights by default, textiles (kL = 2, K1 = 0.048, K2 = 0.014) on request.
double deltaE94(const Vec3& lab1, const Vec3& lab2, bool textiles = false);
// CIEDE2000 (Sharma, Wu & Dalal 2005), symmetric in its arguments.
double deltaE2000(const Vec3& lab1, const Vec3& lab2, double kL = 1, double kC = 1, double kH = 1);

enum class DeltaEFormula { Cie76, Cie94, Ciede2000 };
DeltaEFormula parseDeltaEFormula(std::string_view);  // "cie76" | "cie94" | "ciede2000"
double deltaE(DeltaEFormula, const Vec3& lab1, const Vec3& lab2);

}  // namespace skin

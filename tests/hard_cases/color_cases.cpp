// Hard cases: color. Conversions and chromatic adaptation at the ends of double range: a finite
// result is returned only when every component is finite; otherwise an error names the input.
#include <QString>
#include <QStringList>

#include <cmath>
#include <limits>
#include <string>

#include "core/color/cat.h"
#include "core/color/colorimetry.h"
#include "core/color/conversions.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {
namespace {

const Vec3 kD65(95.047, 100.0, 108.883);
const Vec3 kA(109.85, 100.0, 35.585);

std::string triple(const Vec3& v, int digits = 6) {
  return formatNumber(v[0], digits) + " " + formatNumber(v[1], digits) + " " +
         formatNumber(v[2], digits);
}

// Holds when every component is finite; observed: the components.
Outcome finite(const Vec3& v, int digits = 6) {
  return {v.allFinite(), triple(v, digits)};
}

std::vector<Case> conversionCases() {
  const char* labToXyzSubject = "CIELAB → XYZ (D65 white, Y = 100)";
  const char* noXyz = "error: the input has no finite XYZ";
  return {
      // Z = f_z³ · 108.883 is the first to pass DBL_MAX: at L* ≈ 1.3709e104.
      {labToXyzSubject, "L* = 1.37e104 (largest tried with a finite result)", "finite XYZ",
       [] {
         return finite(labToXyz({1.37e104, 0, 0}, kD65), 4);
       }},
      {labToXyzSubject, "L* = 1.38e104 (Z overflows)", noXyz,
       [] {
         return errorContaining(
             [] {
               labToXyz({1.38e104, 0, 0}, kD65);
             },
             {"L*a*b*", "no finite XYZ"});
       }},
      {labToXyzSubject, "L* = 1e300 (printed [null, null, null])", noXyz,
       [] {
         return errorContaining(
             [] {
               labToXyz({1e300, 0, 0}, kD65);
             },
             {"L*a*b* (1e+300, 0, 0)", "no finite XYZ"});
       }},
      {"XYZ → CIELAB", "white (1e-320, 1e-320, 1e-320), XYZ (50, 50, 50)",
       "error naming the XYZ and the white",
       [] {
         return errorContaining(
             [] {
               xyzToLab({50, 50, 50}, {1e-320, 1e-320, 1e-320});
             },
             {"XYZ (50, 50, 50)", "white", "no finite L*a*b*"});
       }},
      {"xyY → XYZ", "y = 1e-320, Y = 1", noXyz,
       [] {
         return errorContaining([] { xyyToXyz({0.3, 1e-320, 1.0}); }, {"xyY", "no finite XYZ"});
       }},
      {"XYZ → xyY", "X = Y = Z = 1e308 (the sum overflowed: x = y = 0)", "x = y = 1/3",
       [] {
         const Vec3 v = xyzToXyy({1e308, 1e308, 1e308}, kD65);
         return Outcome{std::abs(v[0] - 1.0 / 3) < 1e-15 && std::abs(v[1] - 1.0 / 3) < 1e-15,
                        triple(v)};
       }},
      {"linear sRGB → XYZ", "R = G = B = 1.7e308", noXyz,
       [] {
         return errorContaining(
             [] {
               linearSrgbToXyz({1.7e308, 1.7e308, 1.7e308});
             },
             {"linear sRGB", "no finite XYZ"});
       }},
      {"CIELAB → LCh", "a = b = 1e308 (largest tried)", "finite C, h = 45°",
       [] {
         return finite(labToLch({50, 1e308, 1e308}), 4);
       }},
      {"CIELAB → LCh", "a = b = 1.7e308 (C overflows)", "error: no finite LCh",
       [] {
         return errorContaining([] { labToLch({50, 1.7e308, 1.7e308}); }, {"no finite LCh"});
       }},
  };
}

std::vector<Case> adaptationCases() {
  const char* subject = "chromatic adaptation (Bradford)";
  return {
      {subject, "source white (1e-320, 1e-320, 1e-320) (printed null matrices)",
       "error naming the white",
       [] {
         return errorContaining(
             [] { adaptationMatrix(CatMethod::Bradford, Vec3::Constant(1e-320), kD65); },
             {"source white", "subnormal"});
       }},
      {subject, "destination white (1e-320, 1e-320, 1e-320)", "error naming the white",
       [] {
         return errorContaining(
             [] { adaptationMatrix(CatMethod::Bradford, kA, Vec3::Constant(1e-320)); },
             {"destination white", "subnormal"});
       }},
      {subject, "both whites scaled by 1e-300 (A → D65)", "the matrix of the unscaled whites",
       [] {
         const Mat3 a = adaptationMatrix(CatMethod::Bradford, kA * 1e-300, kD65 * 1e-300);
         const Mat3 b = adaptationMatrix(CatMethod::Bradford, kA, kD65);
         const double diff = (a - b).cwiseAbs().maxCoeff();
         return Outcome{diff < 1e-12, "max |difference| " + formatNumber(diff, 2)};
       }},
      {subject, "source white 1e-300 · A, destination D65 (gain 1e300)", "a finite matrix",
       [] {
         const Mat3 m = adaptationMatrix(CatMethod::Bradford, kA * 1e-300, kD65);
         return Outcome{m.allFinite(), "m00 " + formatNumber(m(0, 0), 4)};
       }},
      {subject, "XYZ = 1.5e308 (A → D65)", "error: the adapted XYZ overflows",
       [] {
         return errorContaining(
             [] { adapt(CatMethod::Bradford, Vec3::Constant(1.5e308), kA, kD65); },
             {"adapted XYZ", "overflows"});
       }},
      {"colorimeter (2°, D65)", "white Y = 1e300 (largest tried)", "finite white",
       [] {
         const Observer o = loadObserver("2");
         return finite(Colorimeter(o, loadIlluminant("D65", o.grid), 1e300).white(), 4);
       }},
      {"colorimeter (2°, D65)", "white Y = 1.7e308 (Z overflows)", "error naming white Y",
       [] {
         return errorContaining(
             [] {
               const Observer o = loadObserver("2");
               Colorimeter(o, loadIlluminant("D65", o.grid), 1.7e308);
             },
             {"white Y", "overflows"});
       }},
  };
}

std::vector<Case> cliCases() {
  return {
      {"skinstudio color convert", "--from lab --to xyz 1e300 0 0 --json (printed nulls)",
       "exit 1: no finite XYZ",
       [] {
         return runCli(
             {"color", "convert", "--from", "lab", "--to", "xyz", "1e300", "0", "0", "--json"}, 1,
             "no finite XYZ");
       }},
      {"skinstudio color adapt", "--from-white 1e-320,1e-320,1e-320 --json (printed nulls)",
       "exit 1 naming the white",
       [] {
         return runCli({"color", "adapt", "--from-white", "1e-320,1e-320,1e-320", "--to-white",
                        "D65", "50", "50", "50", "--json"},
                       1, "subnormal");
       }},
  };
}

}  // namespace

std::vector<Case> colorCases() {
  std::vector<Case> out;
  for (auto part : {conversionCases, adaptationCases, cliCases})
    for (Case& c : part()) out.push_back(std::move(c));
  return out;
}

}  // namespace skin::hard

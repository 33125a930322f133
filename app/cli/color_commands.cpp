// skinstudio color convert | delta-e | adapt
#include <cmath>
#include <sstream>

#include "app/cli/command.h"
#include "core/color/cat.h"
#include "core/color/colorimetry.h"
#include "core/util/error.h"

namespace skin::cli {
namespace {

const char* kSpaces = "xyz, xyy, lab, lch, srgb, srgb-linear, srgb8";

void checkSpace(const std::string& s, const char* option) {
  for (const char* known : {"xyz", "xyy", "lab", "lch", "srgb", "srgb-linear", "srgb8"})
    if (s == known) return;
  throw UsageError(std::string(option) + ": unknown colour space '" + s + "' (expected " + kSpaces +
                   ")");
}

double parseScale(const Args& args) {
  const double scale = args.number("scale");
  if (scale != 1.0 && scale != 100.0) throw UsageError("--scale: expected 1 or 100");
  return scale;
}

Vec3 toXyz(const std::string& space, const Vec3& v, const Vec3& white, double scale) {
  if (space == "xyz") return v;
  if (space == "xyy") return xyyToXyz(v);
  if (space == "lab") return labToXyz(v, white);
  if (space == "lch") return labToXyz(lchToLab(v), white);
  if (space == "srgb-linear") return linearSrgbToXyz(v) * scale;
  if (space == "srgb") return linearSrgbToXyz(srgbDecode(v)) * scale;
  // srgb8: integers 0..255
  Eigen::Matrix<std::uint8_t, 3, 1> q;
  for (int i = 0; i < 3; ++i) {
    if (v[i] < 0 || v[i] > 255 || v[i] != std::floor(v[i]))
      fail("srgb8 value ", v[i], " must be an integer from 0 to 255");
    q[i] = static_cast<std::uint8_t>(v[i]);
  }
  return linearSrgbToXyz(srgbDecode(fromSrgb8(q))) * scale;
}

Vec3 fromXyz(const std::string& space, const Vec3& xyz, const Vec3& white, double scale) {
  if (space == "xyz") return xyz;
  if (space == "xyy") return xyzToXyy(xyz, white);
  if (space == "lab") return xyzToLab(xyz, white);
  if (space == "lch") return labToLch(xyzToLab(xyz, white));
  const Vec3 lin = xyzToLinearSrgb(xyz / scale);
  if (space == "srgb-linear") return lin;
  if (space == "srgb") return srgbEncode(lin);
  return toSrgb8(srgbEncode(lin)).cast<double>();
}

nlohmann::json runConvert(const Args& args) {
  const std::string from = args.value("from"), to = args.value("to");
  checkSpace(from, "--from");
  checkSpace(to, "--to");
  const double scale = parseScale(args);
  const Observer observer = loadObserver("2");
  const Vec3 white = parseWhite(args.value("white"), observer, scale);
  const Vec3 in(args.positionalNumber(0, "V1"), args.positionalNumber(1, "V2"),
                args.positionalNumber(2, "V3"));
  Vec3 out;
  if (from == to)
    out = in;
  else if (from == "lab" && to == "lch")
    out = labToLch(in);
  else if (from == "lch" && to == "lab")
    out = lchToLab(in);
  else
    out = fromXyz(to, toXyz(from, in, white, scale), white, scale);
  return {{"values", vec3Json(out[0], out[1], out[2])},
          {"from", from},
          {"to", to},
          {"white", vec3Json(white[0], white[1], white[2])},
          {"scale", scale}};
}

nlohmann::json runDeltaE(const Args& args) {
  const auto formula = parseDeltaEFormula(args.value("formula"));
  Vec3 a, b;
  for (int i = 0; i < 3; ++i) {
    a[i] = args.positionalNumber(static_cast<std::size_t>(i), "Lab value");
    b[i] = args.positionalNumber(static_cast<std::size_t>(i + 3), "Lab value");
  }
  return {{"delta_e", deltaE(formula, a, b)}, {"formula", args.value("formula")}};
}

nlohmann::json runAdapt(const Args& args) {
  const CatMethod method = parseCatMethod(args.value("transform"));
  const Observer observer = loadObserver("2");
  const Vec3 src = parseWhite(args.value("from-white"), observer);
  const Vec3 dst = parseWhite(args.value("to-white"), observer);
  const Vec3 xyz(args.positionalNumber(0, "X"), args.positionalNumber(1, "Y"),
                 args.positionalNumber(2, "Z"));
  const Mat3 m = adaptationMatrix(method, src, dst);
  const Vec3 out = adapt(method, xyz, src, dst);  // throws when the result overflows
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(vec3Json(m(r, 0), m(r, 1), m(r, 2)));
  return {{"xyz", vec3Json(out[0], out[1], out[2])},
          {"matrix", rows},
          {"transform", std::string(catName(method))},
          {"from_white", vec3Json(src[0], src[1], src[2])},
          {"to_white", vec3Json(dst[0], dst[1], dst[2])}};
}

std::string threeNumbers(const nlohmann::json& v) {
  std::ostringstream out;
  for (std::size_t i = 0; i < v.size(); ++i)
    out << (i ? " " : "") << formatNumber(v[i].get<double>(), 8);
  return out.str();
}

std::string catList() {
  std::string list;
  for (CatMethod m : allCatMethods()) list += (list.empty() ? "" : ", ") + std::string(catName(m));
  return list;
}

}  // namespace

std::vector<Command> colorCommands() {
  std::vector<Command> out;
  out.push_back({{"color", "convert"},
                 "convert a colour between XYZ, xyY, CIELAB, LCh and sRGB",
                 "V1 V2 V3",
                 std::string("Spaces: ") + kSpaces +
                     ". XYZ is on the scale of --scale (100: the perfect white has Y = 100). Lab "
                     "and LCh are relative to --white. sRGB (IEC 61966-2-1) treats XYZ as "
                     "D65-referred; adapt first with 'color adapt' if it is not. srgb is encoded "
                     "0-1, srgb8 integers 0-255 (clamped to the gamut).",
                 {{"from", "SPACE", "input space", ""},
                  {"to", "SPACE", "output space", ""},
                  {"white", "NAME|X,Y,Z",
                   "reference white: an illuminant (white computed with the "
                   "2 degree observer at Y = --scale) or X,Y,Z",
                   "D65"},
                  {"scale", "1|100", "XYZ scale", "100"}},
                 3,
                 3,
                 runConvert,
                 [](const nlohmann::json& r) { return threeNumbers(r["values"]) + "\n"; }});
  out.push_back(
      {{"color", "delta-e"},
       "colour difference of two CIELAB colours",
       "L1 a1 b1 L2 a2 b2",
       "CIE76 (Euclidean), CIE94 (graphic arts) or CIEDE2000 (kL = kC = kH = 1).",
       {{"formula", "cie76|cie94|ciede2000", "difference formula", "ciede2000"}},
       6,
       6,
       runDeltaE,
       [](const nlohmann::json& r) { return formatNumber(r["delta_e"].get<double>(), 8) + "\n"; }});
  out.push_back({{"color", "adapt"},
                 "chromatic adaptation of XYZ from one white to another (von Kries form)",
                 "X Y Z",
                 "A = M^-1 diag(M w_to / M w_from) M, full adaptation. Transforms: " + catList() +
                     ". Whites are illuminant names (computed with the 2 degree observer, Y = 100) "
                     "or X,Y,Z.",
                 {{"transform", "NAME", "adaptation transform", "bianco-2010"},
                  {"from-white", "NAME|X,Y,Z", "white the input is seen under", ""},
                  {"to-white", "NAME|X,Y,Z", "white to adapt to", ""}},
                 3,
                 3,
                 runAdapt,
                 [](const nlohmann::json& r) {
                   std::string s = "xyz: " + threeNumbers(r["xyz"]) + "\nmatrix:\n";
                   for (const auto& row : r["matrix"]) s += "  " + threeNumbers(row) + "\n";
                   return s;
                 }});
  return out;
}

}  // namespace skin::cli

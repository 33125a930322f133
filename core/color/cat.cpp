#include "core/color/cat.h"

#include <Eigen/LU>
#include <array>
#include <limits>

#include "core/util/error.h"

namespace skin {
namespace {

Mat3 rows(std::array<double, 9> v) {
  Mat3 m;
  m << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  return m;
}

constexpr std::array<CatMethod, 10> kAll = {
    CatMethod::XyzScaling, CatMethod::VonKries,    CatMethod::Bradford, CatMethod::Sharp,
    CatMethod::Fairchild,  CatMethod::Cmccat2000,  CatMethod::Cat02,    CatMethod::Cat16,
    CatMethod::Bianco2010, CatMethod::BiancoPc2010};

}  // namespace

std::span<const CatMethod> allCatMethods() {
  return kAll;
}

std::string_view catName(CatMethod m) {
  switch (m) {
    case CatMethod::XyzScaling:
      return "xyz-scaling";
    case CatMethod::VonKries:
      return "von-kries";
    case CatMethod::Bradford:
      return "bradford";
    case CatMethod::Sharp:
      return "sharp";
    case CatMethod::Fairchild:
      return "fairchild";
    case CatMethod::Cmccat2000:
      return "cmccat2000";
    case CatMethod::Cat02:
      return "cat02";
    case CatMethod::Cat16:
      return "cat16";
    case CatMethod::Bianco2010:
      return "bianco-2010";
    case CatMethod::BiancoPc2010:
      return "bianco-pc-2010";
  }
  return "unknown";
}

CatMethod parseCatMethod(std::string_view name) {
  for (CatMethod m : kAll)
    if (catName(m) == name) return m;
  std::string list;
  for (CatMethod m : kAll) list += (list.empty() ? "" : ", ") + std::string(catName(m));
  fail("chromatic adaptation transform '", name, "': expected one of ", list);
}

// Entries as published (Bianco & Schettini 2010, Color Res. Appl. 35(3) for BS and BS-PC; the
// others as tabulated in colour-science's colour/adaptation/datasets/cat.py).
const Mat3& catConeMatrix(CatMethod m) {
  static const Mat3 identity = Mat3::Identity();
  static const Mat3 vonKries =
      rows({0.40024, 0.70760, -0.08081, -0.22630, 1.16532, 0.04570, 0.0, 0.0, 0.91822});
  static const Mat3 bradford =
      rows({0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296});
  static const Mat3 sharp =
      rows({1.2694, -0.0988, -0.1706, -0.8364, 1.8006, 0.0357, 0.0297, -0.0315, 1.0018});
  static const Mat3 fairchild =
      rows({0.8562, 0.3372, -0.1934, -0.8360, 1.8327, 0.0033, 0.0357, -0.0469, 1.0112});
  static const Mat3 cmccat2000 =
      rows({0.7982, 0.3389, -0.1371, -0.5918, 1.5512, 0.0406, 0.0008, 0.0239, 0.9753});
  static const Mat3 cat02 =
      rows({0.7328, 0.4296, -0.1624, -0.7036, 1.6975, 0.0061, 0.0030, 0.0136, 0.9834});
  static const Mat3 cat16 = rows({0.401288, 0.650173, -0.051461, -0.250268, 1.204414, 0.045854,
                                  -0.002079, 0.048952, 0.953127});
  static const Mat3 bianco =
      rows({0.8752, 0.2787, -0.1539, -0.8904, 1.8709, 0.0195, -0.0061, 0.0162, 0.9899});
  static const Mat3 biancoPc =
      rows({0.6489, 0.3915, -0.0404, -0.3775, 1.3055, 0.0720, -0.0271, 0.0888, 0.9383});
  switch (m) {
    case CatMethod::XyzScaling:
      return identity;
    case CatMethod::VonKries:
      return vonKries;
    case CatMethod::Bradford:
      return bradford;
    case CatMethod::Sharp:
      return sharp;
    case CatMethod::Fairchild:
      return fairchild;
    case CatMethod::Cmccat2000:
      return cmccat2000;
    case CatMethod::Cat02:
      return cat02;
    case CatMethod::Cat16:
      return cat16;
    case CatMethod::Bianco2010:
      return bianco;
    case CatMethod::BiancoPc2010:
      return biancoPc;
  }
  return identity;
}

namespace {

void requirePhysicalWhite(const Vec3& w, const char* what) {
  requireFinite(w, what);
  if (w.minCoeff() < 0 || !(w[1] > 0))
    fail(what, " (", w[0], ", ", w[1], ", ", w[2],
         ") is not a white point: X, Y, Z must be non-negative and Y positive");
  // Subnormal components carry only a few digits, and their cone ratios overflow (1e-320 gave a
  // matrix of infinities).
  for (int i = 0; i < 3; ++i)
    if (w[i] != 0.0 && w[i] < std::numeric_limits<double>::min())
      fail(what, " (", w[0], ", ", w[1], ", ", w[2], ") has a subnormal component (below ",
           std::numeric_limits<double>::min(), "): too small for a white point");
}

}  // namespace

Mat3 adaptationMatrix(CatMethod method, const Vec3& sourceWhite, const Vec3& destinationWhite) {
  requirePhysicalWhite(sourceWhite, "source white");
  requirePhysicalWhite(destinationWhite, "destination white");
  const Mat3& M = catConeMatrix(method);
  const Vec3 src = M * sourceWhite;
  const Vec3 dst = M * destinationWhite;
  for (int i = 0; i < 3; ++i)
    if (!(src[i] > 0) || !(dst[i] > 0))
      fail("chromatic adaptation (", catName(method), "): the ",
           !(src[i] > 0) ? "source" : "destination", " white has a non-positive cone response ",
           i + 1, "; use a real white point");
  const Vec3 gain = dst.cwiseQuotient(src);
  const Mat3 a = M.inverse() * gain.asDiagonal() * M;
  if (!a.allFinite())
    fail("chromatic adaptation (", catName(method), ") from the white (", sourceWhite[0], ", ",
         sourceWhite[1], ", ", sourceWhite[2], ") to (", destinationWhite[0], ", ",
         destinationWhite[1], ", ", destinationWhite[2],
         "): the white ratio overflows; use whites of comparable scale");
  return a;
}

Vec3 adapt(CatMethod method, const Vec3& xyz, const Vec3& sourceWhite,
           const Vec3& destinationWhite) {
  requireFinite(xyz, "XYZ");
  const Vec3 out = adaptationMatrix(method, sourceWhite, destinationWhite) * xyz;
  if (!out.allFinite())
    fail("adapted XYZ of (", xyz[0], ", ", xyz[1], ", ", xyz[2], ") overflows (", catName(method),
         ")");
  return out;
}

}  // namespace skin

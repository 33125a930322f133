#pragma once
// Chromatic adaptation in von Kries form (paper Appendix B, Eq. 7-9; the von Kries form needs
// the inverse on the left, which the printed Eq. 7 omits): A = M⁻¹ · diag(M·w_dst / M·w_src) · M,
// computed in double at run time (never from a rounded published inverse). Full adaptation (D = 1).
#include <span>
#include <string_view>

#include "core/color/conversions.h"

namespace skin {

enum class CatMethod {
  XyzScaling,
  VonKries,  // Hunt-Pointer-Estévez, D65-normalised (colour-science "Von Kries")
  Bradford,
  Sharp,
  Fairchild,
  Cmccat2000,
  Cat02,
  Cat16,
  Bianco2010,    // Bianco & Schettini 2010 "BS", the paper's [BS10]; the default
  BiancoPc2010,  // the positivity-constrained "BS-PC"
};

constexpr CatMethod kDefaultCat = CatMethod::Bianco2010;

std::span<const CatMethod> allCatMethods();
std::string_view catName(CatMethod);         // "bradford", "bianco-2010", ...
CatMethod parseCatMethod(std::string_view);  // throws skin::Error listing the names
const Mat3& catConeMatrix(CatMethod);        // XYZ → cone-like space, published entries

// The 3×3 matrix taking XYZ seen under `sourceWhite` to the corresponding XYZ under
// `destinationWhite`. Both whites must be finite with positive cone responses.
Mat3 adaptationMatrix(CatMethod method, const Vec3& sourceWhite, const Vec3& destinationWhite);
Vec3 adapt(CatMethod method, const Vec3& xyz, const Vec3& sourceWhite,
           const Vec3& destinationWhite);

}  // namespace skin

#pragma once
// The renderer's specular lobes (internal to core/render): Schlick's Fresnel for skin, the GGX
// and Blinn-Phong BRDFs, and their directional albedo under a uniform sphere of light.
#include <Eigen/Core>
#include <vector>

#include "core/render/render.h"

namespace skin::render_detail {

constexpr double kSkinF0 = 0.028;  // skin, n ≈ 1.4

// Schlick's approximation of the Fresnel reflectance (Schlick 1994).
double schlick(double cosTheta);

// The specular BRDF × cos θl for unit vectors (n, l, v); 0 below the horizon.
double specularTerm(SpecularModel model, double roughness, const Eigen::Vector3d& n,
                    const Eigen::Vector3d& l, const Eigen::Vector3d& v);

// The specular reflection of a uniform sphere of light of radiance 1: the BRDF's directional
// albedo ∫ f cos θl dω, tabulated on construction over cos θv and roughness (interpolated
// linearly). Stratified over GGX's distribution of half vectors (importance sampling, with the
// sampling density divided out), so even a near-mirror lobe is resolved.
class DirectionalAlbedo {
 public:
  explicit DirectionalAlbedo(SpecularModel model);
  // One table per lobe for the whole process: it depends on nothing else, and building it
  // (about 9 million BRDF evaluations) would otherwise dominate a specular-only recomposition.
  static const DirectionalAlbedo& shared(SpecularModel model);
  double operator()(double mu, double roughness) const;

 private:
  static constexpr int kMu = 32, kRough = 17;
  std::vector<double> table_;
};

}  // namespace skin::render_detail

#include "core/render/specular.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace skin::render_detail {

using Vec3d = Eigen::Vector3d;

double schlick(double cosTheta) {
  const double m = std::clamp(1 - cosTheta, 0.0, 1.0);
  return kSkinF0 + (1 - kSkinF0) * m * m * m * m * m;
}

double specularTerm(SpecularModel model, double roughness, const Vec3d& n, const Vec3d& l,
                    const Vec3d& v) {
  const double nl = n.dot(l), nv = n.dot(v);
  if (nl <= 0 || nv <= 0) return 0;
  const Vec3d h = (l + v).normalized();
  const double nh = std::max(0.0, n.dot(h)), vh = std::max(0.0, v.dot(h));
  const double alpha = std::max(1e-3, roughness * roughness);
  const double f = schlick(vh);
  if (model == SpecularModel::BlinnPhong) {
    const double e = 2 / (alpha * alpha) - 2;  // the exponent matching GGX's α (Walter 2007)
    return f * (e + 2) / (8 * std::numbers::pi) * std::pow(nh, e) * nl;
  }
  const double a2 = alpha * alpha;
  const double d = a2 / (std::numbers::pi * std::pow(nh * nh * (a2 - 1) + 1, 2));
  // Height-correlated Smith visibility V = G / (4 nl nv) (Heitz 2014).
  const double gv = nl * std::sqrt(nv * nv * (1 - a2) + a2);
  const double gl = nv * std::sqrt(nl * nl * (1 - a2) + a2);
  return d * f * 0.5 / (gv + gl) * nl;
}

DirectionalAlbedo::DirectionalAlbedo(SpecularModel model) {
  table_.resize(kMu * kRough);
  const Vec3d n(0, 0, 1);
  for (int i = 0; i < kMu; ++i)
    for (int j = 0; j < kRough; ++j) {
      const double mu = (i + 0.5) / kMu, rough = std::max(0.02, j / (kRough - 1.0));
      const double alpha = std::max(1e-3, rough * rough), a2 = alpha * alpha;
      const Vec3d v(std::sqrt(1 - mu * mu), 0, mu);
      double sum = 0;
      constexpr int kSteps = 128;
      for (int a = 0; a < kSteps; ++a) {
        const double u = (a + 0.5) / kSteps;
        const double cosH = std::sqrt((1 - u) / (1 + (a2 - 1) * u));  // GGX's inverse CDF
        const double sinH = std::sqrt(std::max(0.0, 1 - cosH * cosH));
        for (int b = 0; b < kSteps; ++b) {
          const double phi = 2 * std::numbers::pi * (b + 0.5) / kSteps;
          const Vec3d h(sinH * std::cos(phi), sinH * std::sin(phi), cosH);
          const double vh = v.dot(h);
          if (vh <= 0) continue;
          const Vec3d l = 2 * vh * h - v;
          if (l.z() <= 0) continue;
          const double d = a2 / (std::numbers::pi * std::pow(cosH * cosH * (a2 - 1) + 1, 2));
          const double pdf = d * cosH / (4 * vh);  // density of l
          sum += specularTerm(model, rough, n, l, v) / pdf;
        }
      }
      table_[static_cast<std::size_t>(i * kRough + j)] = sum / (kSteps * kSteps);
    }
}

const DirectionalAlbedo& DirectionalAlbedo::shared(SpecularModel model) {
  if (model == SpecularModel::Ggx) {
    static const DirectionalAlbedo ggx(SpecularModel::Ggx);
    return ggx;
  }
  static const DirectionalAlbedo phong(SpecularModel::BlinnPhong);
  return phong;
}

double DirectionalAlbedo::operator()(double mu, double roughness) const {
  const double x = std::clamp(mu * kMu - 0.5, 0.0, kMu - 1.0);
  const double y = std::clamp(roughness, 0.0, 1.0) * (kRough - 1);
  const int i = std::min(static_cast<int>(x), kMu - 2),
            j = std::min(static_cast<int>(y), kRough - 2);
  const double tx = x - i, ty = y - j;
  auto at = [&](int a, int b) { return table_[static_cast<std::size_t>(a * kRough + b)]; };
  return (1 - tx) * ((1 - ty) * at(i, j) + ty * at(i, j + 1)) +
         tx * ((1 - ty) * at(i + 1, j) + ty * at(i + 1, j + 1));
}

}  // namespace skin::render_detail

// The specular layer: every view pixel's surface reflection of each light, in the light's own
// balanced colour, scaled per texel by the bundle's "specular" channel.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/render/renderer.h"
#include "core/render/specular.h"

namespace skin::render_detail {

using Vec3d = Eigen::Vector3d;

std::vector<float> Renderer::specularLayer(const ViewMapping& view, const ViewRaster& raster,
                                           const JobContext& span) {
  ran(RenderEffect::Specular);
  const std::size_t outN = view.pixels();
  std::vector<float> specularView(outN * 3, 0.0f);
  const bool anyUniform = std::any_of(o_.lights.begin(), o_.lights.end(),
                                      [](const RenderLight& l) { return !l.point; });
  const DirectionalAlbedo* uniformAlbedo =
      anyUniform ? &DirectionalAlbedo::shared(o_.specular.model) : nullptr;
  result_.counters.effectBufferBytes += outN * 3 * sizeof(float);
  const bool texture = view.texture;
  parallelFor(
      outN,
      [&](std::size_t b, std::size_t en) {
        for (std::size_t q = b; q < en; ++q) {
          const std::size_t t = view.texelOf[q];
          if (t == SIZE_MAX) continue;
          const Vec3d pos =
              texture ? geo_.position[t].cast<double>() : raster.position[q].cast<double>();
          const Vec3d nrm =
              texture ? geo_.normal[t].cast<double>() : raster.normal[q].cast<double>();
          const Vec3d v = texture ? Vec3d::UnitZ()
                                  : (o_.camera.fovYDeg > 0
                                         ? Vec3d((o_.camera.eye - pos).normalized())
                                         : Vec3d((o_.camera.eye - o_.camera.target).normalized()));
          const double rough = std::clamp(roughnessAt(t), 0.02, 1.0), scale = specularScaleAt(t);
          Vec3d s = Vec3d::Zero();
          for (std::size_t gi = 0; gi < groups_.size(); ++gi) {
            double amount = 0;
            for (std::size_t li = 0; li < groups_[gi].lights.size(); ++li) {
              const RenderLight& l = groups_[gi].lights[li];
              const auto& vis = visibility_[gi][li];
              const double visible = vis.empty() ? 1.0 : vis[t];
              if (!l.point) {
                amount +=
                    l.intensity * visible * (*uniformAlbedo)(std::max(0.0, nrm.dot(v)), rough);
                continue;
              }
              const Vec3d toLight = l.positionMm - pos;
              const double d = toLight.norm(), d0 = (l.positionMm - geo_.centre).norm();
              // The BRDF × cos θl × π: irradiance 1 at normal incidence reflects as a white.
              amount += l.intensity * visible * (d0 / d) * (d0 / d) * std::numbers::pi *
                        specularTerm(o_.specular.model, rough, nrm, toLight / d, v);
            }
            s += amount * specularColour_[gi];
          }
          for (int c = 0; c < 3; ++c)
            specularView[q * 3 + static_cast<std::size_t>(c)] = static_cast<float>(scale * s[c]);
        }
      },
      span.sub(0, 1, "specular"));
  return specularView;
}

}  // namespace skin::render_detail

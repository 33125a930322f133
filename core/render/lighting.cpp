// The renderer's irradiance per texel: uniform light (with ambient occlusion), point lights
// (shading by n·l and the inverse square, shadows by the mesh's BVH or a height-field march).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/render/renderer.h"
#include "core/util/error.h"

namespace skin {

std::vector<float> heightFieldOcclusion(const std::vector<float>& h, int width, int height,
                                        double pitchMm, double strength, double reachMm) {
  cv::Mat hm(height, width, CV_32F, const_cast<float*>(h.data())), mean;
  const int k = std::clamp(static_cast<int>(std::lround(reachMm / pitchMm)) * 2 + 1, 3, 4001);
  cv::blur(hm, mean, cv::Size(k, k), cv::Point(-1, -1), cv::BORDER_REFLECT);
  std::vector<float> out(h.size());
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                            static_cast<std::size_t>(x);
      const double depth = std::clamp((mean.at<float>(y, x) - h[p]) / 2.0, 0.0, 1.0);
      out[p] = static_cast<float>(1 - strength * depth);
    }
  return out;
}

namespace render_detail {

using Vec3d = Eigen::Vector3d;

// Twelve fixed cosine-distributed rays per texel within 10 mm, on every fourth texel of each
// axis, interpolated by nearest: occlusion varies slowly.
std::vector<float> Renderer::meshOcclusion(const JobContext& span) {
  const std::size_t n = maps_.pixelCount();
  std::vector<float> occlusion(n, 1.0f);
  const int step = std::max(1, std::min(maps_.width, maps_.height) / 256);
  parallelFor(
      static_cast<std::size_t>((maps_.height + step - 1) / step),
      [&](std::size_t b, std::size_t en) {
        for (std::size_t row = b; row < en; ++row)
          for (int x = 0; x < maps_.width; x += step) {
            const int y = static_cast<int>(row) * step;
            const std::size_t p =
                static_cast<std::size_t>(y) * static_cast<std::size_t>(maps_.width) +
                static_cast<std::size_t>(x);
            if (!skin(p)) continue;
            const Vec3d nn = geo_.normal[p].cast<double>();
            const Vec3d t =
                (std::abs(nn.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY()).cross(nn).normalized();
            const Vec3d bt = nn.cross(t);
            int hit = 0;
            for (int k = 0; k < 12; ++k) {
              const double u = (k + 0.5) / 12, phi = k * 2.399963;  // golden angle
              const double r = std::sqrt(u);
              const Vec3d d =
                  (r * std::cos(phi) * t + r * std::sin(phi) * bt + std::sqrt(1 - u) * nn)
                      .normalized();
              if (bvh_->occluded(geo_.position[p].cast<double>() + 0.01 * nn, d, 10.0)) ++hit;
            }
            const float f = static_cast<float>(1 - o_.aoStrength * hit / 12.0);
            for (int yy = y; yy < std::min(maps_.height, y + step); ++yy)
              for (int xx = x; xx < std::min(maps_.width, x + step); ++xx)
                occlusion[static_cast<std::size_t>(yy) * static_cast<std::size_t>(maps_.width) +
                          static_cast<std::size_t>(xx)] = f;
          }
      },
      span.sub(0, 1, "ambient occlusion"), 1);
  result_.counters.shadowRays += 12 * n / static_cast<std::size_t>(step * step);
  return occlusion;
}

// The uniform light's occlusion per texel (empty: none, or no geometry to occlude it).
std::vector<float> Renderer::ambientOcclusion(const LightGroup& g, const JobContext& span) {
  bool anyUniform = false;
  for (const auto& l : g.lights) anyUniform = anyUniform || !l.point;
  if (!anyUniform || !has(RenderEffect::AmbientOcclusion)) return {};
  ran(RenderEffect::AmbientOcclusion);
  std::vector<float> occlusion;
  if (o_.mesh) {
    occlusion = meshOcclusion(span);
  } else if (!geo_.heightMm.empty()) {
    occlusion =
        heightFieldOcclusion(geo_.heightMm, maps_.width, maps_.height, geo_.pitchMm, o_.aoStrength);
  }
  result_.counters.effectBufferBytes += occlusion.size() * sizeof(float);
  return occlusion;
}

// A point light's visibility per texel: 0 in shadow, 1 lit.
std::vector<float> Renderer::shadows(const RenderLight& l, const JobContext& span) {
  ran(RenderEffect::Shadows);
  const std::size_t n = maps_.pixelCount();
  std::vector<float> vis(n, 1.0f);
  float hMax = -INFINITY;
  for (float v : geo_.heightMm) hMax = std::max(hMax, v);
  parallelFor(
      n,
      [&](std::size_t b, std::size_t en) {
        for (std::size_t p = b; p < en; ++p) {
          if (!skin(p)) continue;
          const Vec3d pos = geo_.position[p].cast<double>();
          const Vec3d dir = (l.positionMm - pos).normalized();
          const double dist = (l.positionMm - pos).norm();
          if (bvh_) {
            vis[p] =
                bvh_->occluded(pos + 0.01 * geo_.normal[p].cast<double>(), dir, dist) ? 0.0f : 1.0f;
            continue;
          }
          if (geo_.heightMm.empty() || dir.z() <= 0) continue;
          // March over the height field one texel at a time until the ray clears its top.
          const double stepMm = geo_.pitchMm;
          const double horizontal = std::hypot(dir.x(), dir.y());
          if (horizontal < 1e-9) continue;
          for (double s = stepMm / horizontal;; s += stepMm / horizontal) {
            const Vec3d q = pos + s * dir;
            if (q.z() > hMax || s > dist) break;
            const double fx = q.x() / geo_.pitchMm + maps_.width / 2.0 - 0.5;
            const double fy = maps_.height / 2.0 - 0.5 - q.y() / geo_.pitchMm;
            const int ix = static_cast<int>(std::lround(fx)),
                      iy = static_cast<int>(std::lround(fy));
            if (ix < 0 || iy < 0 || ix >= maps_.width || iy >= maps_.height) break;
            if (geo_.heightMm[static_cast<std::size_t>(iy) * static_cast<std::size_t>(maps_.width) +
                              static_cast<std::size_t>(ix)] > q.z() + 1e-4) {
              vis[p] = 0.0f;
              break;
            }
          }
        }
      },
      span.sub(0, 1, "shadows"));
  result_.counters.shadowRays += n;
  result_.counters.effectBufferBytes += n * sizeof(float);
  return vis;
}

// Scalar irradiance per texel from a group's lights (the colour is in the group's albedo);
// `visibility` receives each light's occlusion or shadow (empty: fully visible).
std::vector<float> Renderer::irradiance(const LightGroup& g,
                                        std::vector<std::vector<float>>* visibility,
                                        const JobContext& span) {
  const std::size_t n = maps_.pixelCount();
  std::vector<float> e(n, 0.0f);
  const std::vector<float> occlusion = ambientOcclusion(g, span);
  for (const auto& l : g.lights) {
    if (!l.point) {
      for (std::size_t p = 0; p < n; ++p)
        e[p] += static_cast<float>(l.intensity * (occlusion.empty() ? 1.0 : occlusion[p]));
      if (visibility) visibility->push_back(occlusion);
      continue;
    }
    const double d0 = (l.positionMm - geo_.centre).norm();
    if (d0 <= 0) fail("a point light at the scene's centre lights nothing");
    std::vector<float> vis;
    if (has(RenderEffect::Shadows)) vis = shadows(l, span);
    for (std::size_t p = 0; p < n; ++p) {
      double v = l.intensity;
      if (has(RenderEffect::Shading)) {
        const Vec3d pos = geo_.position[p].cast<double>();
        const Vec3d toLight = l.positionMm - pos;
        const double d = toLight.norm();
        v *= std::max(0.0, geo_.normal[p].cast<double>().dot(toLight / d)) * (d0 / d) * (d0 / d);
      }
      if (!vis.empty()) v *= vis[p];
      e[p] += static_cast<float>(v);
    }
    if (has(RenderEffect::Shading)) ran(RenderEffect::Shading);
    if (visibility) visibility->push_back(vis);
  }
  return e;
}

}  // namespace render_detail

}  // namespace skin

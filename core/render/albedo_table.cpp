// The homogeneous method's albedo (docs/rendering.md "Scattering methods"): the light's XYZ
// albedo tabulated over the LUT axes and interpolated multilinearly per texel, instead of the
// spectral model at every texel — the shortcut's own trade-off, measured by the bench against
// the exact gather.
#include <algorithm>
#include <array>
#include <cmath>
#include "core/render/renderer.h"

#include "core/lut/lut.h"

namespace skin::render_detail {

Image tabulatedAlbedo(const SkinModel& model, const MapBundle& maps,
                      const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
                      const JobContext& ctx) {
  const LutAxes axes = LutAxes::uniform(model.config(), kAlbedoTableBins);
  const TabulatedSkinModel fast(model);
  // The dermis depends on Ch alone: once per Ch node.
  std::vector<std::vector<double>> dermis(axes.cubeRootCh.size());
  parallelFor(dermis.size(), [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k)
      dermis[k] = fast.dermisTotals(axes.cubeRootCh[k] * axes.cubeRootCh[k] * axes.cubeRootCh[k]);
  });
  std::vector<float> rows(axes.entries() * 3);
  parallelFor(axes.entries(), [&](std::size_t b, std::size_t e) {
    std::vector<double> r(model.grid().size());
    for (std::size_t i = b; i < e; ++i) {
      const SkinParameters p = axes.parametersAt(i);
      const std::size_t chNode = (i / axes.che.size()) % axes.cubeRootCh.size();
      fast.reflectanceWithDermis(p, dermis[chNode], r);
      const Eigen::Vector3d xyz = weights * Eigen::Map<const Eigen::VectorXd>(
                                                r.data(), static_cast<Eigen::Index>(r.size()));
      for (int c = 0; c < 3; ++c)
        rows[i * 3 + static_cast<std::size_t>(c)] = static_cast<float>(xyz[c]);
    }
  });
  Image out;
  out.width = maps.width;
  out.height = maps.height;
  out.channels = 3;
  out.channelNames = {"R", "G", "B"};
  out.pixels.assign(maps.pixelCount() * 3, 0.0f);
  const auto& cm = maps.channel("Cm");
  const auto& betam = maps.channel("betam");
  const auto& ch = maps.channel("Ch");
  const auto& che = maps.channel("Che");
  const auto& mask = maps.channel("mask");
  // The axes are uniform (LutAxes::uniform): a texel's cell is found by division, not search.
  const std::array<const std::vector<double>*, 4> axis = {&axes.cubeRootCm, &axes.betam,
                                                          &axes.cubeRootCh, &axes.che};
  const auto sizes = axes.sizes();
  const std::array<std::size_t, 4> stride = {sizes[1] * sizes[2] * sizes[3], sizes[2] * sizes[3],
                                             sizes[3], 1};
  parallelFor(
      maps.pixelCount(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t p = b; p < e; ++p) {
          if (mask[p] < 0.5f) continue;
          const SkinParameters q =
              model.checkParameters({cm[p], betam[p], ch[p], che[p]}, RangePolicy::Clamp);
          const double coord[4] = {std::cbrt(q.cm), q.betam, std::cbrt(q.ch), q.che};
          std::size_t lo[4];
          double t[4];
          for (int a = 0; a < 4; ++a) {
            const std::vector<double>& v = *axis[static_cast<std::size_t>(a)];
            if (v.size() == 1) {
              lo[a] = 0;
              t[a] = 0;
              continue;
            }
            const double x = std::clamp((coord[a] - v.front()) / (v[1] - v.front()), 0.0,
                                        static_cast<double>(v.size() - 1));
            lo[a] = std::min(static_cast<std::size_t>(x), v.size() - 2);
            t[a] = x - static_cast<double>(lo[a]);
          }
          double sum[3] = {0, 0, 0};
          for (int corner = 0; corner < 16; ++corner) {
            double w = 1;
            std::size_t entry = 0;
            for (int a = 0; a < 4; ++a) {
              const bool hi = (corner >> a) & 1;
              if (hi && sizes[static_cast<std::size_t>(a)] == 1) {
                w = 0;
                break;
              }
              w *= hi ? t[a] : 1 - t[a];
              entry += (lo[a] + (hi ? 1 : 0)) * stride[static_cast<std::size_t>(a)];
            }
            if (w == 0) continue;
            for (int c = 0; c < 3; ++c) sum[c] += w * rows[entry * 3 + static_cast<std::size_t>(c)];
          }
          for (int c = 0; c < 3; ++c)
            out.pixels[p * 3 + static_cast<std::size_t>(c)] = static_cast<float>(sum[c]);
        }
      },
      ctx);
  return out;
}

}  // namespace skin::render_detail

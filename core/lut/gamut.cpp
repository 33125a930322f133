#include "core/lut/gamut.h"

#include <algorithm>
#include <cmath>

#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin {

std::vector<NamedLab> loadReferenceColours(std::string_view spec, const Spectrum& illuminant) {
  const LoadedSpectral loaded = loadSpectral(spec, OutsideRange::Error);
  const SpectralTable& t = loaded.table;
  std::vector<NamedLab> out;
  if (t.columns == std::vector<std::string>{"L", "a", "b"}) {
    for (std::size_t r = 0; r < t.rows(); ++r)
      out.push_back(
          {concat(t.source, "#", r + 1), {t.values[0][r], t.values[1][r], t.values[2][r]}});
    return out;
  }
  const Colorimeter colorimeter(loadObserver("2", illuminant.grid), illuminant);
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    const Spectrum s = resampleColumn(t, c, illuminant.grid);
    out.push_back({t.columns[c], xyzToLab(colorimeter.xyz(s.values), colorimeter.white())});
  }
  return out;
}

GamutReport modelGamut(const SkinModel& model, const Spectrum& illuminant,
                       const std::vector<NamedLab>& references, const JobContext& ctx,
                       std::array<int, 4> searchBins, double threshold) {
  if (!(illuminant.grid == model.grid())) fail(illuminant.name, ": not on the model's grid");
  const auto colorimeter =
      std::make_shared<Colorimeter>(loadObserver("2", model.grid()), illuminant);
  LutCondition cond;
  cond.name = illuminant.name;
  cond.features = {"L", "a", "b"};
  cond.evaluate = [colorimeter](std::span<const double> r, std::span<float> out) {
    const Vec3 lab = xyzToLab(colorimeter->xyz(r), colorimeter->white());
    for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(c)] = static_cast<float>(lab[c]);
  };
  LutBuildOptions options;
  options.bins = searchBins;
  const Lut lut = buildLut(model, cond, options);
  const TabulatedSkinModel fast(model);
  const auto& cfg = model.config();

  GamutReport report;
  report.threshold = threshold;
  report.matches.resize(references.size());
  parallelFor(
      references.size(),
      [&](std::size_t begin, std::size_t end) {
        std::vector<double> r(model.grid().size());
        auto labOf = [&](const SkinParameters& p) {
          fast.reflectance(p, r);
          return xyzToLab(colorimeter->xyz(r), colorimeter->white());
        };
        for (std::size_t k = begin; k < end; ++k) {
          const Vec3 target = references[k].lab;
          std::size_t best = 0;
          double bestDe = INFINITY;
          for (std::size_t e = 0; e < lut.entries(); ++e) {
            const auto f = lut.featuresAt(e);
            const double de = deltaE2000(Vec3(f[0], f[1], f[2]), target);
            if (de < bestDe) {
              bestDe = de;
              best = e;
            }
          }
          // Pattern search in (∛Cm, βm, ∛Ch, Che), bounded to the box, from the LUT hit.
          const SkinParameters start = lut.parametersAt(best);
          double x[4] = {std::cbrt(start.cm), start.betam, std::cbrt(start.ch), start.che};
          const double lo[4] = {std::cbrt(cfg.cm.min), cfg.betam.min, std::cbrt(cfg.ch.min),
                                cfg.che.min};
          const double hi[4] = {std::cbrt(cfg.cm.max), cfg.betam.max, std::cbrt(cfg.ch.max),
                                cfg.che.max};
          auto params = [](const double* v) {
            return SkinParameters{v[0] * v[0] * v[0], v[1], v[2] * v[2] * v[2], v[3]};
          };
          bestDe = deltaE2000(labOf(params(x)), target);
          double step[4];
          for (int a = 0; a < 4; ++a) step[a] = (hi[a] - lo[a]) / 8.0;
          for (int it = 0; it < 60 && step[0] > 1e-5; ++it) {
            bool improved = false;
            for (int a = 0; a < 4; ++a)
              for (double dir : {-1.0, 1.0}) {
                double y[4] = {x[0], x[1], x[2], x[3]};
                y[a] = std::clamp(x[a] + dir * step[a], lo[a], hi[a]);
                const double de = deltaE2000(labOf(params(y)), target);
                if (de < bestDe) {
                  bestDe = de;
                  std::copy(y, y + 4, x);
                  improved = true;
                }
              }
            if (!improved)
              for (double& s : step) s *= 0.5;
          }
          const SkinParameters p = params(x);
          report.matches[k] = {references[k], labOf(p), p, bestDe};
        }
      },
      ctx, 1);
  std::size_t within = 0;
  for (const auto& m : report.matches) within += m.deltaE00 <= threshold;
  report.coverage = references.empty()
                        ? 0.0
                        : static_cast<double>(within) / static_cast<double>(references.size());
  return report;
}

}  // namespace skin

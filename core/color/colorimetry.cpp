#include "core/color/colorimetry.h"

#include <algorithm>

#include "core/spectral/registry.h"
#include "core/util/error.h"
#include "core/util/parse.h"

namespace skin {

Observer loadObserver(std::string_view spec, const WavelengthGrid& grid, ResampleMethod method) {
  std::string_view name = spec;
  if (spec == "2") name = "cie1931-2";
  if (spec == "10") name = "cie1964-10";
  const LoadedSpectral loaded = loadSpectral(name, OutsideRange::Zero);
  if (loaded.table.columns.size() != 3)
    fail(loaded.table.source, ": an observer needs three columns (x_bar, y_bar, z_bar), found ",
         loaded.table.columns.size());
  const auto s = resampleAll(loaded.table, grid, method);
  return {loaded.table.source, grid, s[0].values, s[1].values, s[2].values};
}

Vec3 emitterXyz(const Observer& observer, const Spectrum& emitter) {
  if (!(emitter.grid == observer.grid))
    fail(emitter.name, ": sampled on ", emitter.grid.toString(), " but the observer uses ",
         observer.grid.toString());
  Vec3 sum = Vec3::Zero();
  for (std::size_t i = 0; i < emitter.values.size(); ++i) {
    const double s = emitter.values[i];
    sum += s * Vec3(observer.x[i], observer.y[i], observer.z[i]);
  }
  return sum * observer.grid.step;
}

Colorimeter::Colorimeter(const Observer& observer, const Spectrum& illuminant, double whiteY)
    : grid_(observer.grid) {
  if (!(illuminant.grid == observer.grid))
    fail(illuminant.name, ": sampled on ", illuminant.grid.toString(), " but the observer uses ",
         observer.grid.toString());
  requireFinite(whiteY, "white Y");
  if (!(whiteY > 0)) fail("white Y must be positive, got ", whiteY);
  const Vec3 raw = emitterXyz(observer, illuminant);
  if (!raw.allFinite())
    fail(illuminant.name, ": the illuminant's XYZ overflows (power up to ",
         *std::max_element(illuminant.values.begin(), illuminant.values.end()), ")");
  if (!(raw[1] > 0))
    fail(illuminant.name, ": the illuminant has no luminance on ", grid_.toString(),
         " nm (Σ S·ȳ = ", raw[1], ")");
  const double k = whiteY / raw[1];
  const std::size_t n = grid_.size();
  weights_.resize(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double w = k * illuminant.values[i] * grid_.step;
    weights_.col(static_cast<Eigen::Index>(i)) << w * observer.x[i], w * observer.y[i],
        w * observer.z[i];
  }
  white_ = raw * k;
  // A finite white Y can still overflow the weights (white Y = 1e308 under a bright light).
  if (!weights_.allFinite() || !white_.allFinite())
    fail(illuminant.name, ": white Y = ", whiteY, " overflows the colorimetric weights");
}

Vec3 Colorimeter::xyz(std::span<const double> reflectance) const {
  if (reflectance.size() != static_cast<std::size_t>(weights_.cols()))
    fail("spectrum has ", reflectance.size(), " samples; the grid ", grid_.toString(), " has ",
         weights_.cols());
  return weights_ * Eigen::Map<const Eigen::VectorXd>(reflectance.data(), weights_.cols());
}

Vec3 Colorimeter::xyz(std::span<const float> reflectance) const {
  if (reflectance.size() != static_cast<std::size_t>(weights_.cols()))
    fail("spectrum has ", reflectance.size(), " samples; the grid ", grid_.toString(), " has ",
         weights_.cols());
  return weights_ *
         Eigen::Map<const Eigen::VectorXf>(reflectance.data(), weights_.cols()).cast<double>();
}

Spectrum loadIlluminant(std::string_view spec, const WavelengthGrid& grid, OutsideRange fileOutside,
                        ResampleMethod method) {
  const LoadedSpectral loaded = loadSpectral(spec, fileOutside);
  if (loaded.table.columns.size() != 1)
    fail(loaded.table.source, ": an illuminant needs one column, found ",
         loaded.table.columns.size(), " (select one with NAME:column)");
  for (double v : loaded.table.values[0])
    if (v < 0) fail(loaded.table.source, ": an emitter cannot have negative power (", v, ")");
  return resampleColumn(loaded.table, 0, grid, method);
}

Vec3 parseWhite(std::string_view text, const Observer& observer, double whiteY) {
  if (text.find(',') != std::string_view::npos) {
    const auto v = parseNumberList(text, ',', 3, "white (X,Y,Z)");
    const Vec3 w(v[0], v[1], v[2]);
    if (!(w.minCoeff() > 0)) fail("white '", text, "': X, Y and Z must be positive");
    return w;
  }
  const Spectrum s = loadIlluminant(text, observer.grid);
  return Colorimeter(observer, s, whiteY).white();
}

}  // namespace skin

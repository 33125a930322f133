#include "core/maps/maps_ops.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/color/cat.h"
#include "core/color/conversions.h"
#include "core/rig/rig_profile.h"
#include "core/util/error.h"

namespace skin {

void EditStrengths::check() const {
  for (const auto& [name, v] : {std::pair{"tan", tan}, {"drain", drain}, {"flush", flush}})
    if (!std::isfinite(v)) fail("edit strength ", name, " = ", v, ": expected a number");
}

SkinParameters applyEdits(const SkinParameters& p, const EditStrengths& s,
                          const SkinModelConfig& c) {
  for (double v : {s.tan, s.drain, s.flush}) requireFinite(v, "edit strength");
  if (s.tan < 0 || s.drain < 0 || s.flush < 0) fail("edit strengths must not be negative");
  SkinParameters out = p;
  const double u = std::cbrt(p.cm);
  const double uTan = u + s.tan * (0.1 * u + 0.08);
  out.cm = std::clamp(uTan * uTan * uTan, c.cm.min, c.cm.max);
  const double v = std::cbrt(p.ch) * std::pow(1.5, -s.drain);
  out.ch = std::clamp(v * v * v * std::pow(1.1, s.flush), c.ch.min, c.ch.max);
  return out;
}

MapBundle editMaps(const MapBundle& maps, const EditStrengths& s, const SkinModelConfig& c) {
  s.check();
  MapBundle out = maps;
  auto& cm = out.channel("Cm");
  auto& ch = out.channel("Ch");
  const auto& betam = out.channel("betam");
  const auto& che = out.channel("Che");
  auto& total = out.channel("Che_total");
  const auto& mask = out.channel("mask");
  for (std::size_t p = 0; p < out.pixelCount(); ++p) {
    if (mask[p] < 0.5f) continue;
    const SkinParameters e = applyEdits({cm[p], betam[p], ch[p], che[p]}, s, c);
    cm[p] = static_cast<float>(e.cm);
    ch[p] = static_cast<float>(e.ch);
    total[p] = static_cast<float>(e.cheAbsolute());
  }
  nlohmann::json edits = maps.metadata.value("edits", nlohmann::json::array());
  edits.push_back({{"tan", s.tan}, {"drain", s.drain}, {"flush", s.flush}});
  out.metadata["edits"] = edits;
  out.metadata["residual_note"] = "residual_dE refers to the fit before the edits";
  return out;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> xyzWeights(const SkinModel& model, const Spectrum& light) {
  return Colorimeter(loadObserver("2", model.grid()), light, 1.0).weights();
}

Mat3 whiteBalanceToSrgb(const SkinModel& model, const Spectrum& white, const std::string& cat) {
  const Vec3 w = Colorimeter(loadObserver("2", model.grid()), white, 1.0).white();
  Mat3 toSrgb;
  for (int c = 0; c < 3; ++c) toSrgb.col(c) = xyzToLinearSrgb(Vec3::Unit(c));
  return toSrgb * adaptationMatrix(parseCatMethod(cat), w, linearSrgbToXyz(Vec3::Ones()));
}

Eigen::Matrix<double, 3, Eigen::Dynamic> albedoWeights(const SkinModel& model,
                                                       const Spectrum& light,
                                                       const std::string& cat,
                                                       const Spectrum* whiteBalance) {
  return whiteBalanceToSrgb(model, whiteBalance ? *whiteBalance : light, cat) *
         xyzWeights(model, light);
}

Image albedoImage(const SkinModel& model, const MapBundle& maps,
                  const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights, const JobContext& ctx) {
  const std::size_t nw = model.grid().size();
  if (weights.cols() != static_cast<Eigen::Index>(nw))
    fail("albedo weights have ", weights.cols(), " wavelengths, the model grid ", nw);
  // The dermis's total reflectance depends on Ch alone: tabulated per wavelength, linear in ∛Ch
  // (its error, below 1e-7 relative, is far under the epidermis table's), which spares two
  // exponentials and a root per texel and wavelength — most of the albedo's time. The epidermis
  // table (one core for ~40 ms) is built while the other cores tabulate the dermis and clear
  // the output.
  constexpr int kDermisSamples = 4096, kDermisChunk = 256;
  const ParameterRange& chRange = model.config().ch;
  const double u0 = std::cbrt(chRange.min),
               du = (std::cbrt(chRange.max) - u0) / (kDermisSamples - 1);
  std::vector<double> dermis(static_cast<std::size_t>(kDermisSamples) * nw);
  std::optional<TabulatedSkinModel> fast;
  Image out;
  out.width = maps.width;
  out.height = maps.height;
  out.channels = 3;
  out.channelNames = {"R", "G", "B"};
  JobContext quiet = ctx;
  quiet.progress = nullptr;
  parallelFor(
      2 + kDermisSamples / kDermisChunk,
      [&](std::size_t b, std::size_t e) {
        for (std::size_t task = b; task < e; ++task) {
          if (task == 0) {
            fast.emplace(model);
          } else if (task == 1) {
            out.pixels.assign(maps.pixelCount() * 3, 0.0f);
          } else {
            const std::size_t k0 = (task - 2) * kDermisChunk;
            for (std::size_t k = k0; k < k0 + kDermisChunk; ++k) {
              const double u = u0 + du * static_cast<double>(k);
              const double c = std::clamp(u * u * u, chRange.min, chRange.max);
              for (std::size_t i = 0; i < nw; ++i)
                dermis[k * nw + i] = model.dermisTotal(model.dermisAbsorption(c, i), i);
            }
          }
        }
      },
      quiet, 1);
  const auto& cm = maps.channel("Cm");
  const auto& betam = maps.channel("betam");
  const auto& ch = maps.channel("Ch");
  const auto& che = maps.channel("Che");
  const auto& mask = maps.channel("mask");
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "reconstructing";
  parallelFor(
      maps.pixelCount(),
      [&](std::size_t b, std::size_t e) {
        std::vector<double> r(nw), d(nw);
        for (std::size_t p = b; p < e; ++p) {
          if (mask[p] < 0.5f) continue;
          const SkinParameters q =
              model.checkParameters({cm[p], betam[p], ch[p], che[p]}, RangePolicy::Clamp);
          const double x = std::clamp((std::cbrt(q.ch) - u0) / du, 0.0, kDermisSamples - 1.0);
          const auto k = std::min(static_cast<std::size_t>(x), std::size_t{kDermisSamples - 2});
          const double t = x - static_cast<double>(k);
          const double* d0 = &dermis[k * nw];
          for (std::size_t i = 0; i < nw; ++i) d[i] = d0[i] + t * (d0[nw + i] - d0[i]);
          fast->reflectanceWithDermis(q, d, r);
          const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(nw));
          const Vec3 rgb = weights * rv;
          for (int c = 0; c < 3; ++c)
            out.pixels[p * 3 + static_cast<std::size_t>(c)] = static_cast<float>(rgb[c]);
        }
      },
      work);
  return out;
}

Image reconstructAlbedo(const SkinModel& model, const MapBundle& maps, const Spectrum& light,
                        const std::string& cat, const JobContext& ctx) {
  Image out = albedoImage(model, maps, albedoWeights(model, light, cat), ctx);
  out.attributes["skinstudio:light"] = light.name;
  return out;
}

Image photographToLinearSrgb(const Image& photo, const PixelOptions& pixels, const RigProfile& rig,
                             const WavelengthGrid& grid) {
  const DecodedImage d = decodeImage(photo, pixels, rig.gamma, nullptr, "photograph");
  const RigColorimetry bc = rigColorimetry(rig, grid);
  // Camera RGB → XYZ under the broadband light (its white at Y = 1) → adapted to D65 → sRGB.
  const Vec3 white = bc.white / bc.white.y();
  Mat3 xyzToSrgb;
  for (int c = 0; c < 3; ++c) xyzToSrgb.col(c) = xyzToLinearSrgb(Vec3::Unit(c));
  const Mat3 toSrgb =
      xyzToSrgb * adaptationMatrix(parseCatMethod(rig.cat), white, linearSrgbToXyz(Vec3::Ones())) *
      (bc.cameraToXyz / bc.white.y());
  Image out = toLinearImage(d);  // black where the decoding masked
  parallelFor(out.pixelCount(), [&](std::size_t b, std::size_t e) {
    for (std::size_t p = b; p < e; ++p) {
      const Vec3 v = toSrgb * Vec3(out.at(p, 0), out.at(p, 1), out.at(p, 2));
      for (int c = 0; c < 3; ++c) out.at(p, c) = static_cast<float>(v[c]);
    }
  });
  return out;
}

Image encodeForDisplay(const Image& lin) {
  Image out = lin;
  for (float& v : out.pixels)
    v = static_cast<float>(srgbEncode(std::clamp(static_cast<double>(v), 0.0, 1.0)));
  return out;
}

CompareStats compareImages(const Image& a, InputEncoding ea, const Image& b, InputEncoding eb,
                           const Image* mask, std::vector<float>* map) {
  if (a.width != b.width || a.height != b.height)
    fail("cannot compare a ", a.width, "x", a.height, " image with a ", b.width, "x", b.height,
         " image");
  if (a.channels < 3 || b.channels < 3) fail("compare needs RGB images");
  if (mask && (mask->width != a.width || mask->height != a.height))
    fail("the mask size does not match the images");
  const Vec3 white = linearSrgbToXyz(Vec3::Ones());
  auto lab = [&](const Image& img, InputEncoding e, std::size_t p) {
    Vec3 v(img.at(p, 0), img.at(p, 1), img.at(p, 2));
    if (e == InputEncoding::Srgb) v = srgbDecode(v);
    return xyzToLab(linearSrgbToXyz(v), white);
  };
  std::vector<double> de;
  if (map) map->assign(a.pixelCount(), 0.0f);
  for (std::size_t p = 0; p < a.pixelCount(); ++p) {
    if (mask && mask->at(p, 0) < 0.5f) continue;
    bool finite = true;
    for (int c = 0; c < 3; ++c)
      finite = finite && std::isfinite(a.at(p, c)) && std::isfinite(b.at(p, c));
    if (!finite) continue;
    const double d = deltaE2000(lab(a, ea, p), lab(b, eb, p));
    de.push_back(d);
    if (map) (*map)[p] = static_cast<float>(d);
  }
  if (de.empty()) fail("no pixels to compare (all masked or not finite)");
  CompareStats s;
  s.pixels = de.size();
  for (double d : de) s.mean += d / static_cast<double>(de.size());
  std::sort(de.begin(), de.end());
  s.median = de[de.size() / 2];
  s.p95 = de[static_cast<std::size_t>(0.95 * static_cast<double>(de.size() - 1))];
  s.max = de.back();
  return s;
}

}  // namespace skin

#include "core/fit/antera.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/color/cat.h"
#include "core/io/image_io.h"
#include "core/spectral/table_io.h"
#include "core/util/error.h"
#include "core/util/sha256.h"

namespace skin {
namespace {

std::vector<Vec3> colormapTable(const std::string& name) {
  std::vector<Vec3> t;
  if (name == "jet") {
    for (int i = 0; i < 1024; ++i) {
      const double x = i / 1023.0;
      auto f = [&](double c) { return std::clamp(1.5 - std::abs(4.0 * x - c), 0.0, 1.0); };
      t.emplace_back(f(3), f(2), f(1));
    }
    return t;
  }
  const SpectralTable csv = parseCsvTable(readTextFile(name), name);
  if (csv.columns.size() != 3) fail(name, ": a colormap needs three columns r,g,b after the index");
  for (std::size_t r = 0; r < csv.rows(); ++r)
    t.emplace_back(csv.values[0][r], csv.values[1][r], csv.values[2][r]);
  return t;
}

std::pair<double, double> meanStd(const std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x / static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m) / static_cast<double>(v.size());
  return {m, std::sqrt(s)};
}

bool contains(std::string haystack, const char* needle) {
  std::transform(haystack.begin(), haystack.end(), haystack.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return haystack.find(needle) != std::string::npos;
}

}  // namespace

std::vector<float> rasteriseObjHeight(const std::filesystem::path& path, int width, int height) {
  const std::string text = readTextFile(path);
  std::vector<Vec3> v;
  std::size_t lineNo = 0, pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++lineNo;
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
    double x, y, z;
    if (std::sscanf(line.c_str() + 1, "%lf %lf %lf", &x, &y, &z) != 3 || !std::isfinite(x) ||
        !std::isfinite(y) || !std::isfinite(z))
      fail(path.string(), ":", lineNo, ": a vertex needs three finite coordinates");
    v.emplace_back(x, y, z);
  }
  if (v.size() < 3) fail(path.string(), ": the mesh has fewer than three vertices");
  Vec3 lo = v.front(), hi = v.front();
  for (const Vec3& p : v) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (!(hi[0] > lo[0]) || !(hi[1] > lo[1]))
    fail(path.string(), ": the mesh has no extent in x or y");
  // Mean z of the vertices in each pixel (the mesh's x-y bounding box spans the image, y up),
  // then empty pixels take the value of the nearest filled one (breadth-first).
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  std::vector<double> sum(n, 0.0);
  std::vector<int> count(n, 0);
  for (const Vec3& p : v) {
    const int i = std::min(width - 1, static_cast<int>((p[0] - lo[0]) / (hi[0] - lo[0]) * width));
    const int j = std::min(height - 1, static_cast<int>((hi[1] - p[1]) / (hi[1] - lo[1]) * height));
    const std::size_t k =
        static_cast<std::size_t>(j) * static_cast<std::size_t>(width) + static_cast<std::size_t>(i);
    sum[k] += p[2];
    ++count[k];
  }
  std::vector<float> out(n, 0.0f);
  std::vector<std::size_t> frontier;
  std::vector<bool> filled(n, false);
  for (std::size_t k = 0; k < n; ++k)
    if (count[k] > 0) {
      out[k] = static_cast<float>(sum[k] / count[k]);
      filled[k] = true;
      frontier.push_back(k);
    }
  while (!frontier.empty()) {
    std::vector<std::size_t> next;
    for (std::size_t k : frontier) {
      const int x = static_cast<int>(k % static_cast<std::size_t>(width)),
                y = static_cast<int>(k / static_cast<std::size_t>(width));
      const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
      for (int d = 0; d < 4; ++d) {
        const int nx = x + dx[d], ny = y + dy[d];
        if (nx < 0 || ny < 0 || nx >= width || ny >= height) continue;
        const std::size_t m = static_cast<std::size_t>(ny) * static_cast<std::size_t>(width) +
                              static_cast<std::size_t>(nx);
        if (filled[m]) continue;
        filled[m] = true;
        out[m] = out[k];
        next.push_back(m);
      }
    }
    frontier.swap(next);
  }
  return out;
}

AnteraMode parseAnteraMode(std::string_view s) {
  if (s == "augmented") return AnteraMode::Augmented;
  if (s == "albedo-only") return AnteraMode::AlbedoOnly;
  fail("Antera mode '", s, "': expected augmented or albedo-only");
}

void ScalarMapSpec::check() const {
  requireFinite(min, "map range minimum");
  requireFinite(max, "map range maximum");
  if (!(max > min)) fail(path, ": the value range must have max > min, got ", min, ",", max);
}

void AnteraInputs::check() const {
  if (albedo.empty()) fail("Antera import: no albedo file");
  if (pigmentation.path.empty()) fail("Antera import: no pigmentation map file");
  if (redness.path.empty()) fail("Antera import: no redness map file");
  pigmentation.check();
  redness.check();
  requireFinite(pitchMm, "pixel pitch");
  if (!(pitchMm > 0)) fail("pixel pitch must be positive, got ", pitchMm, " mm");
  requireFinite(heightScale, "height scale");
}

std::string_view anteraModeName(AnteraMode m) {
  return m == AnteraMode::Augmented ? "augmented" : "albedo-only";
}

std::vector<float> readScalarMap(const ScalarMapSpec& spec, int* width, int* height) {
  spec.check();
  const Image img = readImage(spec.path);
  if (width) *width = img.width;
  if (height) *height = img.height;
  std::vector<float> out(img.pixelCount());
  if (spec.colormap == "gray") {
    for (std::size_t p = 0; p < out.size(); ++p)
      out[p] = static_cast<float>(spec.min + (spec.max - spec.min) * img.at(p, 0));
    return out;
  }
  if (img.channels < 3) fail(spec.path, ": a false-colour map needs RGB pixels");
  const std::vector<Vec3> table = colormapTable(spec.colormap);
  if (table.size() < 2) fail(spec.colormap, ": a colormap needs at least two colours");
  for (std::size_t p = 0; p < out.size(); ++p) {
    const Vec3 c(img.at(p, 0), img.at(p, 1), img.at(p, 2));
    std::size_t best = 0;
    double bestD = INFINITY;
    for (std::size_t k = 0; k < table.size(); ++k) {
      const double d = (table[k] - c).squaredNorm();
      if (d < bestD) {
        bestD = d;
        best = k;
      }
    }
    out[p] = static_cast<float>(spec.min + (spec.max - spec.min) * static_cast<double>(best) /
                                               static_cast<double>(table.size() - 1));
  }
  return out;
}

AnteraInputs findAnteraFiles(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) fail(dir.string(), ": not a folder");
  AnteraInputs in;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    const std::string n = f.filename().string();
    if (in.albedo.empty() && contains(n, "albedo"))
      in.albedo = f.string();
    else if (in.pigmentation.path.empty() && contains(n, "pigment"))
      in.pigmentation.path = f.string();
    else if (in.redness.path.empty() && contains(n, "redness"))
      in.redness.path = f.string();
    else if (!in.height && contains(n, "height"))
      in.height = f.string();
  }
  if (in.albedo.empty()) fail(dir.string(), ": no albedo image (a file name containing 'albedo')");
  if (in.pigmentation.path.empty())
    fail(dir.string(), ": no pigmentation map (a name containing 'pigment')");
  if (in.redness.path.empty()) fail(dir.string(), ": no redness map (a name containing 'redness')");
  return in;
}

namespace {

void requireAnteraNetwork(const NnCascade& network, AnteraMode mode, const Lut& lut,
                          const SkinModel& model, const RigProfile& rig) {
  if (mode != AnteraMode::Augmented)
    fail("the antera network estimates βm and Che given Cm and Ch: use mode augmented");
  if (network.input != NnInput::Antera)
    fail(network.source, ": trained for ", nnInputName(network.input), " input, not antera");
  if (network.condition != lut.condition)
    fail(network.source, ": trained on condition '", network.condition, "', this import uses '",
         lut.condition, "'");
  network.requireCompatible(model, rig, network.source);
}

Image readAlbedo(const std::string& path) {
  Image albedo = readImage(path);
  if (albedo.channels < 3)
    fail(path, ": the albedo has ", albedo.channels,
         albedo.channels == 1 ? " channel (a grey image)" : " channels",
         "; the Antera albedo export is an RGB image");
  return albedo;
}

std::vector<float> readDeviceMap(const ScalarMapSpec& spec, const Image& albedo) {
  int w = 0, h = 0;
  std::vector<float> values = readScalarMap(spec, &w, &h);
  if (w != albedo.width || h != albedo.height)
    fail(spec.path, ": ", w, "x", h, " does not match the albedo (", albedo.width, "x",
         albedo.height, ")");
  return values;
}

// Linear remap of a device map to the mean and variance of the fitted values (paper §5.1).
LinearRemap remapToFitted(const std::vector<float>& device, const std::vector<float>& fitted,
                          const std::vector<float>& mask, const char* what) {
  std::vector<double> a, b;
  for (std::size_t p = 0; p < mask.size(); ++p)
    if (mask[p] > 0.5f && std::isfinite(device[p])) {
      a.push_back(device[p]);
      b.push_back(fitted[p]);
    }
  if (a.size() < 2) fail("Antera import: too few usable pixels to remap the ", what, " map");
  LinearRemap r;
  std::tie(r.mapMean, r.mapStd) = meanStd(a);
  std::tie(r.fittedMean, r.fittedStd) = meanStd(b);
  // A constant map has a standard deviation of rounding noise (1e-12 of its mean), which
  // would give a scale of 1e11: compare the spread with the values' own size.
  const auto [lo, hi] = std::minmax_element(a.begin(), a.end());
  if (!(*hi - *lo > 1e-6 * std::max(1.0, std::abs(r.mapMean))) || !(r.mapStd > 0))
    fail("Antera import: the ", what, " map is constant (", *lo, " to ", *hi,
         "); it cannot be remapped");
  r.scale = r.fittedStd / r.mapStd;
  r.offset = r.fittedMean - r.scale * r.mapMean;
  return r;
}

// What the augmented stages share: the device maps, the albedo's decoding and the maps written.
struct Augmented {
  const SkinModel& model;
  const RigProfile& rig;
  const Lut& lut;
  const NnCascade* network;
  std::vector<float> pig, red;
  DecodedImage decoded;
  MapBundle& maps;
  const LinearRemap &cm, &ch;

  bool usable(std::size_t p, const std::vector<float>& mask) const {
    // A device map without a value here (non-finite) leaves the pixel unfitted.
    return !(mask[p] < 0.5f) && decoded.mask[p] && std::isfinite(pig[p]) && std::isfinite(red[p]);
  }
};

// Cm and Ch from the remapped device maps; βm and Che searched among the LUT's bins at the
// nearest Cm and Ch bins, or (network) the pixels' CIELAB kept for the cascade.
std::vector<Vec3> searchWithCmChFixed(Augmented& g, const JobContext& ctx) {
  MapBundle& maps = g.maps;
  const Lut& lut = g.lut;
  const auto& mask = maps.channel("mask");
  const Colorimeter colorimeter(loadObserver("2", g.model.grid()),
                                loadIlluminant(g.rig.anteraIlluminant, g.model.grid()));
  const auto& cfg = g.model.config();
  const auto s = lut.axes.sizes();
  auto& cm = maps.channel("Cm");
  auto& betam = maps.channel("betam");
  auto& ch = maps.channel("Ch");
  auto& che = maps.channel("Che");
  auto& total = maps.channel("Che_total");
  auto& residual = maps.channel("residual_dE");
  const Vec3 white = colorimeter.white();
  const Mat3 toXyz = displaySrgbToXyzUnder(white, g.rig.cat);
  std::vector<Vec3> pixelLab(g.network ? mask.size() : 0);
  parallelFor(
      mask.size(),
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t p = begin; p < end; ++p) {
          if (!g.usable(p, mask)) continue;
          const double cmNew =
              std::clamp(g.cm.scale * g.pig[p] + g.cm.offset, cfg.cm.min, cfg.cm.max);
          const double chNew =
              std::clamp(g.ch.scale * g.red[p] + g.ch.offset, cfg.ch.min, cfg.ch.max);
          const Vec3 lab = xyzToLab(toXyz * g.decoded.rgb[p], white);
          cm[p] = static_cast<float>(cmNew);
          ch[p] = static_cast<float>(chNew);
          if (g.network) {  // estimated by estimateWithNetwork, all pixels at once
            pixelLab[p] = lab;
            continue;
          }
          const std::size_t probe = lut.nearestEntry({cmNew, 0.5, chNew, 0.0});
          const std::size_t i = probe / (s[1] * s[2] * s[3]), k = (probe / s[3]) % s[2];
          double bestD = INFINITY;
          std::size_t bestE = 0;
          for (std::size_t j = 0; j < s[1]; ++j)
            for (std::size_t l = 0; l < s[3]; ++l) {
              const std::size_t e = lut.index(i, j, k, l);
              const auto f2 = lut.featuresAt(e);
              const double d = (Vec3(f2[0], f2[1], f2[2]) - lab).squaredNorm();
              if (d < bestD) {
                bestD = d;
                bestE = e;
              }
            }
          const SkinParameters hit = lut.parametersAt(bestE);
          const auto f2 = lut.featuresAt(bestE);
          betam[p] = static_cast<float>(hit.betam);
          che[p] = static_cast<float>(hit.che);
          total[p] = static_cast<float>(hit.che * chNew);
          residual[p] = static_cast<float>(deltaE2000(lab, Vec3(f2[0], f2[1], f2[2])));
        }
      },
      ctx);
  return pixelLab;
}

// βm and Che by the antera cascade from (L, a, b, Cm, Ch) per pixel (paper §6).
void estimateWithNetwork(Augmented& g, const std::vector<Vec3>& pixelLab, const JobContext& ctx) {
  MapBundle& maps = g.maps;
  const auto& mask = maps.channel("mask");
  auto& cm = maps.channel("Cm");
  auto& betam = maps.channel("betam");
  auto& ch = maps.channel("Ch");
  auto& che = maps.channel("Che");
  auto& total = maps.channel("Che_total");
  auto& residual = maps.channel("residual_dE");
  std::vector<std::size_t> pixels;
  std::vector<double> features;
  for (std::size_t p = 0; p < mask.size(); ++p) {
    if (!g.usable(p, mask)) continue;
    pixels.push_back(p);
    features.insert(features.end(), {pixelLab[p][0], pixelLab[p][1], pixelLab[p][2], cm[p], ch[p]});
  }
  const auto est = g.network->predict(features, pixels.size(), ctx);
  parallelFor(
      pixels.size(),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t k = b; k < e; ++k) {
          const std::size_t p = pixels[k];
          const Vec3& lab = pixelLab[p];
          SkinParameters q = est[k];
          q.cm = cm[p];
          q.ch = ch[p];
          betam[p] = static_cast<float>(q.betam);
          che[p] = static_cast<float>(q.che);
          total[p] = static_cast<float>(q.che * q.ch);
          const auto f2 = g.lut.interpolate(q);
          residual[p] = static_cast<float>(deltaE2000(lab, Vec3(f2[0], f2[1], f2[2])));
        }
      },
      ctx);
  maps.metadata["network"] = {{"input", "antera"},
                              {"condition", g.network->condition},
                              {"sha256", sha256Hex(g.network->toJson().dump())},
                              {"hashes", g.network->hashes}};
}

nlohmann::json remapJson(const LinearRemap& r) {
  return {{"scale", r.scale},
          {"offset", r.offset},
          {"fitted_mean", r.fittedMean},
          {"fitted_std", r.fittedStd}};
}

// The 2D fit of the albedo, the remap of the device maps onto it, then βm and Che with Cm and Ch
// fixed.
AnteraResult importAugmented(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                             const AnteraInputs& in, const Image& albedo, FitOptions o,
                             const JobContext& ctx, const NnCascade* network) {
  o.mode = FitMode::TwoD;
  FitResult f = fitImages(model, rig, lut, albedo, nullptr, nullptr, o, ctx);
  AnteraResult result;
  MapBundle& maps = f.maps;
  Augmented g{model,
              rig,
              lut,
              network,
              readDeviceMap(in.pigmentation, albedo),
              readDeviceMap(in.redness, albedo),
              {},
              maps,
              result.cm,
              result.ch};
  const auto& mask = maps.channel("mask");
  result.cm = remapToFitted(g.pig, maps.channel("Cm"), mask, "pigmentation");
  result.ch = remapToFitted(g.red, maps.channel("Ch"), mask, "redness");
  // Pixel CIELAB is needed again: recompute it the same way fitImages does, from the albedo.
  g.decoded = decodeImage(albedo, o.pixels, rig.gamma, nullptr, "albedo");
  const std::vector<Vec3> pixelLab = searchWithCmChFixed(g, ctx);
  if (network) estimateWithNetwork(g, pixelLab, ctx);
  maps.metadata["antera_remap"] = {{"cm", remapJson(result.cm)}, {"ch", remapJson(result.ch)}};
  maps.channels["pigmentation"] = std::move(g.pig);
  maps.channels["redness"] = std::move(g.red);
  result.maps = std::move(maps);
  result.stats = f.stats;
  return result;
}

// The height map (an image or an OBJ mesh), in millimetres, at the albedo's size.
std::vector<float> readHeight(const std::string& path, double scale, const Image& albedo) {
  std::vector<float> height;
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".obj") {
    height = rasteriseObjHeight(path, albedo.width, albedo.height);
    for (float& v : height) v = static_cast<float>(v * scale);
  } else {
    const Image h = readImage(path);
    if (h.width != albedo.width || h.height != albedo.height)
      fail(path, ": size does not match the albedo");
    height.resize(h.pixelCount());
    for (std::size_t p = 0; p < height.size(); ++p)
      height[p] = static_cast<float>(h.at(p, 0) * scale);
  }
  return height;
}

}  // namespace

AnteraResult importAntera(const SkinModel& model, const RigProfile& rig, const Lut& lut,
                          const AnteraInputs& in, AnteraMode mode, const JobContext& ctx,
                          const NnCascade* network) {
  if (network) requireAnteraNetwork(*network, mode, lut, model, rig);
  in.check();
  const Image albedo = readAlbedo(in.albedo);
  FitOptions o;
  o.illuminant = rig.anteraIlluminant;
  o.pixels.encoding = in.albedoEncoding;
  o.pixels.saturation = 1.01;  // an albedo map has no sensor clipping; keep its whites
  AnteraResult result;
  if (mode == AnteraMode::AlbedoOnly) {
    o.mode = FitMode::Broadband;
    FitResult f = fitImages(model, rig, lut, albedo, nullptr, nullptr, o, ctx);
    result.maps = std::move(f.maps);
    result.stats = f.stats;
  } else {
    result = importAugmented(model, rig, lut, in, albedo, o, ctx, network);
  }
  if (in.height) result.maps.channels["height_mm"] = readHeight(*in.height, in.heightScale, albedo);
  result.maps.metadata["source"] = "antera";
  result.maps.metadata["antera_mode"] = std::string(anteraModeName(mode));
  result.maps.metadata["pixel_pitch_mm"] = in.pitchMm;
  return result;
}

RegionStats regionStats(const MapBundle& maps, const std::string& channel, int x, int y, int w,
                        int h) {
  if (w <= 0 || h <= 0 || x < 0 || y < 0 || x + w > maps.width || y + h > maps.height)
    fail("region ", x, ",", y, ",", w, ",", h, " is not inside the ", maps.width, "x", maps.height,
         " maps");
  const auto& v = maps.channel(channel);
  const auto& mask = maps.channel("mask");
  std::vector<double> values;
  for (int yy = y; yy < y + h; ++yy)
    for (int xx = x; xx < x + w; ++xx) {
      const std::size_t p = static_cast<std::size_t>(yy) * static_cast<std::size_t>(maps.width) +
                            static_cast<std::size_t>(xx);
      if (mask[p] > 0.5f) values.push_back(v[p]);
    }
  RegionStats s;
  s.pixels = values.size();
  if (values.empty()) return s;
  std::tie(s.mean, s.stddev) = meanStd(values);
  s.relativeVariation = s.mean != 0 ? s.stddev / std::abs(s.mean) : 0.0;
  s.min = *std::min_element(values.begin(), values.end());
  s.max = *std::max_element(values.begin(), values.end());
  return s;
}

}  // namespace skin

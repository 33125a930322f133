#include "core/sim/subject.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <tuple>

#include "core/skin/model_config.h"
#include "core/skin/skin_model.h"
#include "core/util/error.h"

namespace skin {

namespace {

// Seeded lattice value noise with smooth interpolation: deterministic, resolution independent.
class ValueNoise {
 public:
  explicit ValueNoise(std::uint64_t seed) : seed_(seed) {}
  double at(double x, double y) const {  // in [-1, 1]
    const double fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
    const double tx = smooth(x - fx), ty = smooth(y - fy);
    const double a = lattice(ix, iy), b = lattice(ix + 1, iy), c = lattice(ix, iy + 1),
                 d = lattice(ix + 1, iy + 1);
    return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
  }
  // Octaves of halving amplitude from `scale` (lattice cells per unit).
  double fractal(double x, double y, double scale, int octaves) const {
    double sum = 0, amplitude = 1, norm = 0;
    for (int o = 0; o < octaves; ++o) {
      sum += amplitude * at(x * scale + 17.0 * o, y * scale - 31.0 * o);
      norm += amplitude;
      amplitude *= 0.5;
      scale *= 2;
    }
    return sum / norm;
  }

 private:
  static double smooth(double t) { return t * t * (3 - 2 * t); }
  double lattice(std::int64_t x, std::int64_t y) const {
    std::uint64_t h = seed_ ^ (static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull) ^
                      (static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full);
    h ^= h >> 33;
    h *= 0xFF51AFD7ED558CCDull;
    h ^= h >> 33;
    h *= 0xC4CEB9FE1A85EC53ull;
    h ^= h >> 33;
    return static_cast<double>(h >> 11) * 0x1p-52 - 1.0;
  }
  std::uint64_t seed_;
};

double gaussian(double dx, double dy, double radius) {
  return std::exp(-(dx * dx + dy * dy) / (2 * radius * radius));
}

// Each Gaussian feature is cut where its change to a channel falls below this fraction of the
// channel's value (reach σ·sqrt(2 ln(A / 2^-24)), 5.4σ to 6.1σ for the seeded features): half a
// float32 ulp, so the stored maps stay those of summing every feature at every pixel to within
// about one ulp (issue 26: measured at most 1.5e-7 of a channel's range, the normals 6e-6).
constexpr double kNegligible = 0x1p-24;
// Features are listed per tile of kTile × kTile pixels: a pixel only visits its tile's list.
constexpr int kTile = 32;

void checkGenerated(const SubjectSpec& s) {
  if (s.width < 8 || s.height < 8 || s.width > 16384 || s.height > 16384)
    fail("subject size ", s.width, "x", s.height, ": expected 8 to 16384 pixels a side");
  if (s.kind == "face") {
    if (s.vein || s.tattoo) fail("vein and tattoo regions are for the patch subject");
    return;
  }
  if (s.kind == "patch") return;
  if (s.kind.rfind("maps:", 0) == 0) fail("subject '", s.kind, "' has no generated features");
  fail("subject '", s.kind, "': expected face, patch or maps:FILE");
}

// Pixels per subject unit and the pixel coordinates of the unit square's centre: a face's unit
// is half its shorter side, a patch's half its longer one (28 mm).
struct Frame {
  double scale, cx, cy;
};
Frame frameOf(const SubjectSpec& s) {
  const double side = s.kind == "face" ? std::min(s.width, s.height) : std::max(s.width, s.height);
  return {0.5 * side, 0.5 * s.width - 0.5, 0.5 * s.height - 0.5};
}

// `count` features uniformly in [-extent, extent]² subject units, converted to pixels.
void scatter(std::vector<SubjectFeature>& out, std::mt19937_64& rng, const Frame& f,
             FeatureKind kind, int count, double rMin, double rMax, double sMin, double sMax,
             double extent) {
  std::uniform_real_distribution<double> pos(-extent, extent), rad(rMin, rMax), str(sMin, sMax);
  for (int i = 0; i < count; ++i) {
    const double u = pos(rng), v = pos(rng), r = rad(rng), strength = str(rng);
    out.push_back({kind, f.cx + u * f.scale, f.cy + v * f.scale, r * f.scale, strength});
  }
}

// A feature ready for the pixel loop, and each tile's features in their order (CSR lists).
struct Prepared {
  FeatureKind kind;
  double x, y, twoSigma2, reach2, strength;
};
struct FeatureGrid {
  int tilesX = 0;
  std::vector<Prepared> features;
  std::vector<std::size_t> start;  // tile t's features: index[start[t] .. start[t + 1])
  std::vector<std::uint32_t> index;
};

FeatureGrid gridOf(const std::vector<SubjectFeature>& features, int width, int height) {
  if (features.size() > UINT32_MAX) fail("subject: ", features.size(), " features; at most 2^32");
  FeatureGrid g;
  g.tilesX = (width + kTile - 1) / kTile;
  const int tilesY = (height + kTile - 1) / kTile;
  // Each feature's clipped tile box (x0, y0, x1, y1); x0 > x1 when it misses the image.
  std::vector<std::array<int, 4>> boxes;
  std::vector<std::size_t> count(static_cast<std::size_t>(g.tilesX) * tilesY + 1, 0);
  for (std::size_t i = 0; i < features.size(); ++i) {
    const SubjectFeature& f = features[i];
    if (!std::isfinite(f.x) || !std::isfinite(f.y) || !std::isfinite(f.strength) ||
        !std::isfinite(f.sigma) || !(f.sigma > 0))
      fail("subject feature ", i, ": position, sigma and strength must be finite, sigma > 0");
    const double reach = featureReach(f);
    g.features.push_back({f.kind, f.x, f.y, 2 * f.sigma * f.sigma, reach * reach, f.strength});
    // The pixel box, clipped to the image (never wrapped), in double so a huge reach is safe;
    // then its tiles. An empty box (x0 > x1) when the feature misses the image.
    const double x0 = std::max(0.0, std::floor(f.x - reach)),
                 x1 = std::min(width - 1.0, std::ceil(f.x + reach)),
                 y0 = std::max(0.0, std::floor(f.y - reach)),
                 y1 = std::min(height - 1.0, std::ceil(f.y + reach));
    std::array<int, 4> box{1, 1, 0, 0};
    if (reach > 0 && x0 <= x1 && y0 <= y1)
      box = {static_cast<int>(x0) / kTile, static_cast<int>(y0) / kTile,
             static_cast<int>(x1) / kTile, static_cast<int>(y1) / kTile};
    boxes.push_back(box);
    for (int ty = box[1]; ty <= box[3]; ++ty)
      for (int tx = box[0]; tx <= box[2]; ++tx)
        ++count[static_cast<std::size_t>(ty) * g.tilesX + tx + 1];
  }
  for (std::size_t t = 1; t < count.size(); ++t) count[t] += count[t - 1];
  if (count.back() > (std::size_t{1} << 30))
    fail("subject: the features overlap ", count.back(), " tiles; at most 2^30");
  g.start = count;
  g.index.resize(count.back());
  for (std::size_t i = 0; i < boxes.size(); ++i)  // in feature order: each list stays ordered
    for (int ty = boxes[i][1]; ty <= boxes[i][3]; ++ty)
      for (int tx = boxes[i][0]; tx <= boxes[i][2]; ++tx)
        g.index[count[static_cast<std::size_t>(ty) * g.tilesX + tx]++] =
            static_cast<std::uint32_t>(i);
  return g;
}

// Applies the features of pixel (x, y)'s tile in their order; those out of reach are skipped.
void applyFeatures(const FeatureGrid& g, int x, int y, SkinParameters& v, double& height) {
  const std::size_t t = static_cast<std::size_t>(y / kTile) * g.tilesX + x / kTile;
  for (std::size_t k = g.start[t]; k < g.start[t + 1]; ++k) {
    const Prepared& f = g.features[g.index[k]];
    const double dx = x - f.x, dy = y - f.y, d2 = dx * dx + dy * dy;
    if (d2 > f.reach2) continue;
    const double w = std::exp(-d2 / f.twoSigma2);
    switch (f.kind) {
      case FeatureKind::Spot:
        v.cm *= 1 + (f.strength - 1) * w;
        break;
      case FeatureKind::Mole:
        v.cm *= 1 + (f.strength - 1) * w;
        v.betam += (0.97 - v.betam) * w;
        break;
      case FeatureKind::Pore:
        v.cm *= 1 + f.strength * w;
        height -= 0.05 * w;
        break;
      case FeatureKind::Blemish:
        v.ch += f.strength * w;
        v.che += (0.5 - v.che) * w;
        break;
    }
  }
}

// The bundle's channels, looked up once: the pixel loops write through these.
struct Out {
  float *cm, *betam, *ch, *che, *cheTotal, *mask, *height, *vein = nullptr, *tattoo = nullptr;
};
Out outOf(MapBundle& m) {
  m.channels["height"].assign(m.pixelCount(), 0.0f);
  return {m.channel("Cm").data(),    m.channel("betam").data(),     m.channel("Ch").data(),
          m.channel("Che").data(),   m.channel("Che_total").data(), m.channel("mask").data(),
          m.channel("height").data()};
}

void addNormals(MapBundle& m, double pixelMm, const JobContext& ctx) {
  const float* h = m.channel("height").data();
  auto &nx = m.channels["normal_x"], &ny = m.channels["normal_y"], &nz = m.channels["normal_z"];
  const auto w = static_cast<std::size_t>(m.width), hgt = static_cast<std::size_t>(m.height);
  nx.assign(m.pixelCount(), 0.0f);
  ny.assign(m.pixelCount(), 0.0f);
  nz.assign(m.pixelCount(), 1.0f);
  parallelFor(
      hgt,
      [&](std::size_t y0, std::size_t y1) {
        for (std::size_t y = y0; y < y1; ++y)
          for (std::size_t x = 0; x < w; ++x) {
            const std::size_t p = y * w + x;
            const std::size_t xl = x ? x - 1 : x, xr = x + 1 < w ? x + 1 : x;
            const std::size_t yu = y ? y - 1 : y, yd = y + 1 < hgt ? y + 1 : y;
            const double gx =
                (h[y * w + xr] - h[y * w + xl]) / (pixelMm * static_cast<double>(xr - xl));
            const double gy =
                (h[yd * w + x] - h[yu * w + x]) / (pixelMm * static_cast<double>(yd - yu));
            const double n = std::sqrt(gx * gx + gy * gy + 1);
            nx[p] = static_cast<float>(-gx / n);
            ny[p] = static_cast<float>(-gy / n);
            nz[p] = static_cast<float>(1 / n);
          }
      },
      ctx);
}

// One skin pixel, its parameters clamped to the model's default ranges.
void storeSkin(const Out& o, std::size_t p, const SkinParameters& v, double height) {
  static const SkinModelConfig config;
  o.cm[p] = static_cast<float>(std::clamp(v.cm, config.cm.min, config.cm.max));
  o.betam[p] = static_cast<float>(std::clamp(v.betam, config.betam.min, config.betam.max));
  o.ch[p] = static_cast<float>(std::clamp(v.ch, config.ch.min, config.ch.max));
  o.che[p] = static_cast<float>(std::clamp(v.che, config.che.min, config.che.max));
  o.cheTotal[p] = o.che[p] * o.ch[p];
  o.mask[p] = 1;
  o.height[p] = static_cast<float>(height);
}

// Runs pixel(x, y, p) over every pixel, rows in parallel: each pixel is computed by one thread
// from its own inputs, so the maps do not depend on the thread count.
template <class Pixel>
void forEachPixel(const SubjectSpec& s, const JobContext& ctx, const Pixel& pixel) {
  parallelFor(
      static_cast<std::size_t>(s.height),
      [&](std::size_t y0, std::size_t y1) {
        for (std::size_t y = y0; y < y1; ++y)
          for (int x = 0; x < s.width; ++x)
            pixel(x, static_cast<int>(y),
                  y * static_cast<std::size_t>(s.width) + static_cast<std::size_t>(x));
      },
      ctx);
}

MapBundle face(const SubjectSpec& s, const FeatureGrid& grid, const JobContext& ctx) {
  MapBundle m = MapBundle::create(s.width, s.height);
  const Out out = outOf(m);
  const SkinTypeRange type = skinTypeRange(s.skinType);
  const ValueNoise noise(s.seed);
  const double cmBase = std::sqrt(type.cmMin * type.cmMax);
  const double betamBase = 0.5 * (type.betamMin + type.betamMax);
  // Face width is 160 mm across the image's shorter side.
  const double aspect = static_cast<double>(s.width) / s.height;
  const double pixelMm = 160.0 / std::min(s.width, s.height);
  forEachPixel(s, ctx.sub(0, 0.9), [&](int x, int y, std::size_t p) {
    // u, v in [-1, 1] on the shorter side, face ellipse 0.75 × 0.95.
    const double u = ((x + 0.5) / s.width * 2 - 1) * std::max(1.0, aspect),
                 v = ((y + 0.5) / s.height * 2 - 1) * std::max(1.0, 1 / aspect);
    const double e = (u * u) / (0.75 * 0.75) + (v * v) / (0.95 * 0.95);
    if (e >= 1) return;
    const double texture = noise.fractal(u, v, 6, 5), fine = noise.fractal(u, v, 60, 3);
    double cm = cmBase * (1 + 0.15 * texture + 0.05 * fine);
    double betam = betamBase + 0.5 * (type.betamMax - type.betamMin) * texture;
    double ch = 0.035 * (1 + 0.2 * noise.fractal(u + 3, v, 8, 4));
    double che = 0.22 + 0.05 * noise.fractal(u, v + 5, 5, 3);
    if (v < -0.45) ch *= 0.85;  // forehead: less blood
    for (const double side : {-1.0, 1.0}) {
      const double cheek = gaussian(u - side * 0.42, v - 0.15, 0.2);
      ch += 0.05 * cheek;
      che += 0.25 * cheek;  // the flush is superficial
      const double lid = gaussian((u - side * 0.33) / 2.5, v + 0.15, 0.035);
      ch += 0.02 * lid;
      cm *= 1 + 0.3 * lid;
      const double brow = gaussian((u - side * 0.33) / 3.0, v + 0.33, 0.03);
      cm *= 1 + 0.6 * brow;
      betam += (0.98 - betam) * brow;
    }
    const double lips = gaussian(u / 3.5, (v - 0.6), 0.05);
    ch += 0.1 * lips;
    che += (0.55 - che) * lips;
    if (v > 0.45 && std::abs(u) < 0.6) {  // beard area
      const double beard = std::min(1.0, (v - 0.45) / 0.15) * (1 - lips);
      betam += (0.95 - betam) * 0.7 * beard;
      cm *= 1 + 0.2 * beard;
    }
    SkinParameters skin{cm, betam, ch, che};
    double height = 40 * std::sqrt(1 - e) + 12 * gaussian(u, v - 0.1, 0.12);  // mm
    applyFeatures(grid, x, y, skin, height);
    storeSkin(out, p, skin, height);
  });
  addNormals(m, pixelMm, ctx.sub(0.9, 1));
  m.metadata["pixel_mm"] = pixelMm;
  return m;
}

MapBundle patch(const SubjectSpec& s, const FeatureGrid& grid, const JobContext& ctx) {
  MapBundle m = MapBundle::create(s.width, s.height);
  Out out = outOf(m);
  for (const auto& [wanted, name, to] :
       {std::tuple{s.vein, "vein", &out.vein}, std::tuple{s.tattoo, "tattoo", &out.tattoo}})
    if (wanted) {
      m.channels[name].assign(m.pixelCount(), 0.0f);
      *to = m.channel(name).data();
    }
  const SkinTypeRange type = skinTypeRange(s.skinType);
  const ValueNoise noise(s.seed);
  const double cmBase = std::sqrt(type.cmMin * type.cmMax);
  const double betamBase = 0.5 * (type.betamMin + type.betamMax);
  const double pixelMm = 56.0 / std::max(s.width, s.height);  // the Antera's 56 mm field
  forEachPixel(s, ctx.sub(0, 0.9), [&](int x, int y, std::size_t p) {
    // u, v in units of 28 mm (half the field) from the centre: square pixels on any aspect.
    const double u = (x + 0.5 - 0.5 * s.width) * pixelMm / 28.0,
                 v = (y + 0.5 - 0.5 * s.height) * pixelMm / 28.0;
    const double texture = noise.fractal(u, v, 5, 5);
    const double cm = cmBase * (1 + 0.12 * texture);
    const double ch = 0.04 * (1 + 0.25 * noise.fractal(u - 7, v, 9, 4));
    const double che = 0.25 + 0.05 * noise.fractal(u, v - 2, 4, 3);
    const double betam = betamBase + 0.4 * (type.betamMax - type.betamMin) * texture;
    SkinParameters skin{cm, betam, ch, che};
    double relief = 0.04 * noise.fractal(u, v, 40, 3);  // skin micro-relief: fine furrows (mm)
    applyFeatures(grid, x, y, skin, relief);
    storeSkin(out, p, skin, relief);
    if (out.vein) {  // a sinuous vein across the patch, 1.5 mm wide
      const double centre = 0.25 * std::sin(3.0 * u) - 0.3;
      out.vein[p] = static_cast<float>(std::exp(-std::pow((v - centre) / (1.5 / 56.0), 2)));
    }
    if (out.tattoo) {                                          // a filled ring of ink, 12 mm across
      const double r = std::hypot(u - 0.45, v - 0.45) * 28.0;  // mm
      out.tattoo[p] = static_cast<float>(r > 3 && r < 6 ? 1.0 : 0.0);
    }
  });
  addNormals(m, pixelMm, ctx.sub(0.9, 1));
  m.metadata["pixel_mm"] = pixelMm;
  return m;
}

}  // namespace

SkinTypeRange skinTypeRange(int type) {
  // Plausible melanin volume fractions and eumelanin blends per type (lighter types carry more
  // pheomelanin); within the model's ranges (docs/simulator.md).
  static const SkinTypeRange ranges[6] = {{0.003, 0.02, 0.45, 0.65}, {0.01, 0.04, 0.55, 0.75},
                                          {0.03, 0.08, 0.65, 0.85},  {0.06, 0.15, 0.75, 0.9},
                                          {0.12, 0.3, 0.8, 0.95},    {0.25, 0.45, 0.85, 1.0}};
  if (type < 1 || type > 6) fail("skin type ", type, ": expected 1 to 6 (I to VI)");
  return ranges[type - 1];
}

SubjectSpec parseSubject(const std::string& text) {
  SubjectSpec s;
  if (text == "face" || text == "patch" || text.rfind("maps:", 0) == 0) {
    s.kind = text;
    if (text == "maps:") fail("subject 'maps:' needs a file: maps:FILE");
    return s;
  }
  fail("subject '", text, "': expected face, patch or maps:FILE");
}

std::vector<SubjectFeature> subjectFeatures(const SubjectSpec& s) {
  checkGenerated(s);
  const Frame frame = frameOf(s);
  std::vector<SubjectFeature> out;
  if (s.kind == "face") {
    std::mt19937_64 rng(s.seed * 7919 + 1);
    scatter(out, rng, frame, FeatureKind::Spot, 90, 0.006, 0.014, 1.6, 2.8, 0.7);  // freckles
    scatter(out, rng, frame, FeatureKind::Mole, 4, 0.012, 0.02, 4.0, 8.0, 0.6);
    scatter(out, rng, frame, FeatureKind::Pore, 1500, 0.002, 0.004, 0.1, 0.25, 0.8);
  } else {
    std::mt19937_64 rng(s.seed * 104729 + 3);
    scatter(out, rng, frame, FeatureKind::Blemish, 6, 0.03, 0.08, 0.03, 0.08, 0.8);
    scatter(out, rng, frame, FeatureKind::Spot, 10, 0.01, 0.03, 1.5, 3.0, 0.85);
  }
  return out;
}

double featureReach(const SubjectFeature& f) {
  // The largest relative change g can make: to Cm (multiplicative), betam or Che (pulled towards
  // a target < 1 away), height (0.05 mm against a face's tens of mm, a patch's relief: taken as
  // 0.05) and Ch (added to a patch's Ch of at least 0.03).
  double amplitude = 0;
  switch (f.kind) {
    case FeatureKind::Spot:
      amplitude = std::abs(f.strength - 1);
      break;
    case FeatureKind::Mole:
      amplitude = std::max(std::abs(f.strength - 1), 1.0);
      break;
    case FeatureKind::Pore:
      amplitude = std::max(std::abs(f.strength), 0.05);
      break;
    case FeatureKind::Blemish:
      amplitude = std::max(std::abs(f.strength) / 0.03, 1.0);
      break;
  }
  if (!(amplitude > kNegligible)) return 0;
  return f.sigma * std::sqrt(2 * std::log(amplitude / kNegligible));
}

MapBundle makeSubject(const SubjectSpec& s, const JobContext& ctx) {
  if (s.kind.rfind("maps:", 0) == 0) return readMapBundle(s.kind.substr(5));
  return makeSubject(s, subjectFeatures(s), ctx);
}

MapBundle makeSubject(const SubjectSpec& s, const std::vector<SubjectFeature>& features,
                      const JobContext& ctx) {
  checkGenerated(s);
  const FeatureGrid grid = gridOf(features, s.width, s.height);
  return s.kind == "face" ? face(s, grid, ctx) : patch(s, grid, ctx);
}

}  // namespace skin

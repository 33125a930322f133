#include "core/sim/subject.h"

#include <algorithm>
#include <cmath>
#include <random>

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

struct Spot {
  double x, y, radius, strength;
};

std::vector<Spot> scatter(std::mt19937_64& rng, int count, double rMin, double rMax, double sMin,
                          double sMax, double extent) {
  std::uniform_real_distribution<double> pos(-extent, extent), rad(rMin, rMax), str(sMin, sMax);
  std::vector<Spot> out;
  for (int i = 0; i < count; ++i) out.push_back({pos(rng), pos(rng), rad(rng), str(rng)});
  return out;
}

void addNormals(MapBundle& m, double pixelMm) {
  auto& h = m.channel("height");
  auto &nx = m.channels["normal_x"], &ny = m.channels["normal_y"], &nz = m.channels["normal_z"];
  const auto w = static_cast<std::size_t>(m.width), hgt = static_cast<std::size_t>(m.height);
  nx.assign(m.pixelCount(), 0.0f);
  ny.assign(m.pixelCount(), 0.0f);
  nz.assign(m.pixelCount(), 1.0f);
  for (std::size_t y = 0; y < hgt; ++y)
    for (std::size_t x = 0; x < w; ++x) {
      const std::size_t p = y * w + x;
      const std::size_t xl = x ? x - 1 : x, xr = x + 1 < w ? x + 1 : x;
      const std::size_t yu = y ? y - 1 : y, yd = y + 1 < hgt ? y + 1 : y;
      const double gx = (h[y * w + xr] - h[y * w + xl]) / (pixelMm * static_cast<double>(xr - xl));
      const double gy = (h[yd * w + x] - h[yu * w + x]) / (pixelMm * static_cast<double>(yd - yu));
      const double n = std::sqrt(gx * gx + gy * gy + 1);
      nx[p] = static_cast<float>(-gx / n);
      ny[p] = static_cast<float>(-gy / n);
      nz[p] = static_cast<float>(1 / n);
    }
}

// One skin pixel, its parameters clamped to the model's default ranges.
void storeSkin(MapBundle& m, std::size_t p, const SkinParameters& v, double height) {
  static const SkinModelConfig config;
  m.channel("Cm")[p] = static_cast<float>(std::clamp(v.cm, config.cm.min, config.cm.max));
  m.channel("betam")[p] =
      static_cast<float>(std::clamp(v.betam, config.betam.min, config.betam.max));
  m.channel("Ch")[p] = static_cast<float>(std::clamp(v.ch, config.ch.min, config.ch.max));
  m.channel("Che")[p] = static_cast<float>(std::clamp(v.che, config.che.min, config.che.max));
  m.channel("mask")[p] = 1;
  m.channel("height")[p] = static_cast<float>(height);
}

void finish(MapBundle& m) {
  for (std::size_t p = 0; p < m.pixelCount(); ++p)
    m.channel("Che_total")[p] = m.channel("Che")[p] * m.channel("Ch")[p];
}

MapBundle face(const SubjectSpec& s) {
  MapBundle m = MapBundle::create(s.width, s.height);
  m.channels["height"].assign(m.pixelCount(), 0.0f);
  const SkinTypeRange type = skinTypeRange(s.skinType);
  const ValueNoise noise(s.seed);
  std::mt19937_64 rng(s.seed * 7919 + 1);
  const auto freckles = scatter(rng, 90, 0.006, 0.014, 1.6, 2.8, 0.7);
  const auto moles = scatter(rng, 4, 0.012, 0.02, 4.0, 8.0, 0.6);
  const auto pores = scatter(rng, 1500, 0.002, 0.004, 0.1, 0.25, 0.8);
  const double cmBase = std::sqrt(type.cmMin * type.cmMax);
  const double betamBase = 0.5 * (type.betamMin + type.betamMax);
  // Face width is 160 mm across the image's shorter side.
  const double aspect = static_cast<double>(s.width) / s.height;
  const double pixelMm = 160.0 / std::min(s.width, s.height);
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(s.width) +
                            static_cast<std::size_t>(x);
      // u, v in [-1, 1] on the shorter side, face ellipse 0.75 × 0.95.
      const double u = ((x + 0.5) / s.width * 2 - 1) * std::max(1.0, aspect),
                   v = ((y + 0.5) / s.height * 2 - 1) * std::max(1.0, 1 / aspect);
      const double e = (u * u) / (0.75 * 0.75) + (v * v) / (0.95 * 0.95);
      if (e >= 1) continue;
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
      for (const Spot& f : freckles)
        cm *= 1 + (f.strength - 1) * gaussian(u - f.x, v - f.y, f.radius);
      for (const Spot& mo : moles) {
        const double g = gaussian(u - mo.x, v - mo.y, mo.radius);
        cm *= 1 + (mo.strength - 1) * g;
        betam += (0.97 - betam) * g;
      }
      double height = 40 * std::sqrt(1 - e) + 12 * gaussian(u, v - 0.1, 0.12);  // mm
      for (const Spot& po : pores) {
        const double g = gaussian(u - po.x, v - po.y, po.radius);
        cm *= 1 + po.strength * g;
        height -= 0.05 * g;
      }
      storeSkin(m, p, {cm, betam, ch, che}, height);
    }
  addNormals(m, pixelMm);
  finish(m);
  m.metadata["pixel_mm"] = pixelMm;
  return m;
}

MapBundle patch(const SubjectSpec& s) {
  MapBundle m = MapBundle::create(s.width, s.height);
  m.channels["height"].assign(m.pixelCount(), 0.0f);
  if (s.vein) m.channels["vein"].assign(m.pixelCount(), 0.0f);
  if (s.tattoo) m.channels["tattoo"].assign(m.pixelCount(), 0.0f);
  const SkinTypeRange type = skinTypeRange(s.skinType);
  const ValueNoise noise(s.seed);
  std::mt19937_64 rng(s.seed * 104729 + 3);
  const auto blemishes = scatter(rng, 6, 0.03, 0.08, 0.03, 0.08, 0.8);
  const auto spots = scatter(rng, 10, 0.01, 0.03, 1.5, 3.0, 0.85);
  const double cmBase = std::sqrt(type.cmMin * type.cmMax);
  const double betamBase = 0.5 * (type.betamMin + type.betamMax);
  const double pixelMm = 56.0 / std::max(s.width, s.height);  // the Antera's 56 mm field
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(s.width) +
                            static_cast<std::size_t>(x);
      // u, v in units of 28 mm (half the field) from the centre: square pixels on any aspect.
      const double u = (x + 0.5 - 0.5 * s.width) * pixelMm / 28.0,
                   v = (y + 0.5 - 0.5 * s.height) * pixelMm / 28.0;
      const double texture = noise.fractal(u, v, 5, 5);
      double cm = cmBase * (1 + 0.12 * texture);
      double ch = 0.04 * (1 + 0.25 * noise.fractal(u - 7, v, 9, 4));
      double che = 0.25 + 0.05 * noise.fractal(u, v - 2, 4, 3);
      const double betam = betamBase + 0.4 * (type.betamMax - type.betamMin) * texture;
      for (const Spot& b : blemishes) {
        const double g = gaussian(u - b.x, v - b.y, b.radius);
        ch += b.strength * g;
        che += (0.5 - che) * g;
      }
      for (const Spot& sp : spots)
        cm *= 1 + (sp.strength - 1) * gaussian(u - sp.x, v - sp.y, sp.radius);
      // Skin micro-relief: fine furrows (mm).
      const double relief = 0.04 * noise.fractal(u, v, 40, 3);
      storeSkin(m, p, {cm, betam, ch, che}, relief);
      if (s.vein) {  // a sinuous vein across the patch, 1.5 mm wide
        const double centre = 0.25 * std::sin(3.0 * u) - 0.3;
        m.channel("vein")[p] =
            static_cast<float>(std::exp(-std::pow((v - centre) / (1.5 / 56.0), 2)));
      }
      if (s.tattoo) {  // a filled ring of ink, 12 mm across
        const double r = std::hypot(u - 0.45, v - 0.45) * 28.0;  // mm
        m.channel("tattoo")[p] = static_cast<float>(r > 3 && r < 6 ? 1.0 : 0.0);
      }
    }
  addNormals(m, pixelMm);
  finish(m);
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

MapBundle makeSubject(const SubjectSpec& s) {
  if (s.kind.rfind("maps:", 0) == 0) return readMapBundle(s.kind.substr(5));
  if (s.width < 8 || s.height < 8 || s.width > 16384 || s.height > 16384)
    fail("subject size ", s.width, "x", s.height, ": expected 8 to 16384 pixels a side");
  if (s.kind == "face") {
    if (s.vein || s.tattoo) fail("vein and tattoo regions are for the patch subject");
    return face(s);
  }
  if (s.kind == "patch") return patch(s);
  fail("subject '", s.kind, "': expected face, patch or maps:FILE");
}

}  // namespace skin

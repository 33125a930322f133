#include "core/render/render.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "core/color/colorimetry.h"
#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"

namespace skin {

namespace {

constexpr std::pair<RenderEffect, std::string_view> kEffectNames[] = {
    {RenderEffect::Subsurface, "sss"},      {RenderEffect::Shading, "shading"},
    {RenderEffect::Shadows, "shadows"},     {RenderEffect::Specular, "specular"},
    {RenderEffect::AmbientOcclusion, "ao"},
};

constexpr double kF0 = 0.028;  // skin, n ≈ 1.4

using Vec3d = Eigen::Vector3d;
using Vec3f = Eigen::Vector3f;

double schlick(double cosTheta) {
  const double m = std::clamp(1 - cosTheta, 0.0, 1.0);
  return kF0 + (1 - kF0) * m * m * m * m * m;
}

// The specular BRDF × cos θl for unit vectors (n, l, v); 0 below the horizon.
double specularTerm(const std::string& model, double roughness, const Vec3d& n, const Vec3d& l,
                    const Vec3d& v) {
  const double nl = n.dot(l), nv = n.dot(v);
  if (nl <= 0 || nv <= 0) return 0;
  const Vec3d h = (l + v).normalized();
  const double nh = std::max(0.0, n.dot(h)), vh = std::max(0.0, v.dot(h));
  const double alpha = std::max(1e-3, roughness * roughness);
  const double f = schlick(vh);
  if (model == "blinn-phong") {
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

// The specular reflection of a uniform sphere of light of radiance 1: the BRDF's directional
// albedo ∫ f cos θl dω, tabulated on first use over cos θv and roughness (interpolated
// linearly). Stratified over GGX's distribution of half vectors (importance sampling, with the
// sampling density divided out), so even a near-mirror lobe is resolved.
class DirectionalAlbedo {
 public:
  explicit DirectionalAlbedo(const std::string& model) {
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
  double operator()(double mu, double roughness) const {
    const double x = std::clamp(mu * kMu - 0.5, 0.0, kMu - 1.0);
    const double y = std::clamp(roughness, 0.0, 1.0) * (kRough - 1);
    const int i = std::min(static_cast<int>(x), kMu - 2),
              j = std::min(static_cast<int>(y), kRough - 2);
    const double tx = x - i, ty = y - j;
    auto at = [&](int a, int b) { return table_[static_cast<std::size_t>(a * kRough + b)]; };
    return (1 - tx) * ((1 - ty) * at(i, j) + ty * at(i, j + 1)) +
           tx * ((1 - ty) * at(i + 1, j) + ty * at(i + 1, j + 1));
  }

 private:
  static constexpr int kMu = 32, kRough = 17;
  std::vector<double> table_;
};

// Offsets of a gather kernel at one texel size: each entry adds `fraction` × the density of
// `shell` (per mm²) × texel area; shell −1 is the centre texel, whose weight is the energy
// within the disk of its area (the profile's peak is integrated, not sampled). Texels within
// two of the centre are supersampled 4 × 4.
struct GatherTap {
  std::int16_t dx, dy, shell;
  float fraction;
};

std::vector<GatherTap> gatherTaps(const ProfileTable& table, double texelMm, int maxRadius) {
  const double reach = table.edges().back();
  const int radius = std::min(maxRadius, static_cast<int>(std::ceil(reach / texelMm)));
  std::vector<GatherTap> taps;
  taps.push_back({0, 0, -1, 1.0f});
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx) {
      if (dx == 0 && dy == 0) continue;
      const auto x = static_cast<std::int16_t>(dx), y = static_cast<std::int16_t>(dy);
      if (std::max(std::abs(dx), std::abs(dy)) <= 2) {
        std::map<int, int> counts;
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const int k =
                table.shellOf(std::hypot(dx - 0.375 + sx * 0.25, dy - 0.375 + sy * 0.25) * texelMm);
            if (k >= 0) ++counts[k];
          }
        for (const auto& [k, n] : counts)
          taps.push_back({x, y, static_cast<std::int16_t>(k), static_cast<float>(n / 16.0)});
        continue;
      }
      const int k = table.shellOf(std::hypot(dx, dy) * texelMm);
      if (k >= 0) taps.push_back({x, y, static_cast<std::int16_t>(k), 1.0f});
    }
  return taps;
}

// A Gaussian blur of a masked field: large widths are blurred on a reduced copy (a factor of
// two per octave above 4 texels) and interpolated back, which keeps the cost per texel bounded.
cv::Mat gaussianBlur(const cv::Mat& src, double sigmaPx) {
  cv::Mat out;
  int factor = 1;
  while (sigmaPx / (factor * 2) >= 4 && std::min(src.rows, src.cols) / (factor * 2) >= 8)
    factor *= 2;
  if (factor == 1) {
    cv::GaussianBlur(src, out, cv::Size(0, 0), sigmaPx, sigmaPx, cv::BORDER_REFLECT);
    return out;
  }
  cv::Mat small, blurred;
  cv::resize(src, small,
             cv::Size((src.cols + factor - 1) / factor, (src.rows + factor - 1) / factor), 0, 0,
             cv::INTER_AREA);
  // The box average already spread the signal by (factor² − 1)/12 texels² (variance).
  const double rest =
      std::sqrt(std::max(0.25, sigmaPx * sigmaPx - (factor * factor - 1) / 12.0)) / factor;
  cv::GaussianBlur(small, blurred, cv::Size(0, 0), rest, rest, cv::BORDER_REFLECT);
  cv::resize(blurred, out, src.size(), 0, 0, cv::INTER_LINEAR);
  return out;
}

// The albedo's share where light enters (sign-preserving √, so a slightly negative linear-sRGB
// albedo stays negative) and where it leaves: entering × leaving = the albedo.
float enteringShare(float albedo) {
  return std::copysign(std::sqrt(std::abs(albedo)), albedo);
}
float leaving(float albedo) {
  return std::sqrt(std::abs(albedo));
}

// Per texel and channel: the irradiance × the albedo's entering share.
std::vector<float> enteringLight(const Image& albedo, const std::vector<float>& e) {
  std::vector<float> out(albedo.pixelCount() * 3);
  for (std::size_t p = 0; p < albedo.pixelCount(); ++p)
    for (int c = 0; c < 3; ++c)
      out[p * 3 + static_cast<std::size_t>(c)] = enteringShare(albedo.at(p, c)) * e[p];
  return out;
}

// Texture-space geometry: per texel its position, normal, size and whether skin is there.
struct TexelGeometry {
  int width = 0, height = 0;
  std::vector<Vec3f> position, normal;  // empty when nothing needs them
  std::vector<float> texelMm;           // empty: constant `pitchMm`
  double pitchMm = 0.1;
  std::vector<float> heightMm;  // maps with a height field (for shadows and ao)
  Vec3d centre{0, 0, 0};
};

struct LightGroup {
  std::string spectrumName;
  Spectrum spectrum;
  std::vector<RenderLight> lights;
};

}  // namespace

RenderEffect parseRenderEffect(std::string_view name) {
  for (const auto& [e, n] : kEffectNames)
    if (n == name) return e;
  std::string names;
  for (const auto& [e, n] : kEffectNames) names += (names.empty() ? "" : ", ") + std::string(n);
  fail("unknown render effect '", name, "' (effects: ", names, ")");
}

std::string_view renderEffectName(RenderEffect e) {
  for (const auto& [x, n] : kEffectNames)
    if (x == e) return n;
  return "?";
}

std::set<RenderEffect> parseRenderEffects(std::string_view list) {
  std::set<RenderEffect> out;
  if (list == "none") return out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t end = std::min(list.find(',', start), list.size());
    const std::string_view item = list.substr(start, end - start);
    if (!item.empty()) out.insert(parseRenderEffect(item));
    start = end + 1;
  }
  return out;
}

ScatteringMethod parseScatteringMethod(std::string_view name) {
  if (name == "exact") return ScatteringMethod::Exact;
  if (name == "gaussians") return ScatteringMethod::Gaussians;
  if (name == "homogeneous") return ScatteringMethod::Homogeneous;
  fail("unknown scattering method '", name, "' (methods: exact, gaussians, homogeneous)");
}

std::string_view scatteringMethodName(ScatteringMethod m) {
  switch (m) {
    case ScatteringMethod::Exact:
      return "exact";
    case ScatteringMethod::Gaussians:
      return "gaussians";
    case ScatteringMethod::Homogeneous:
      return "homogeneous";
  }
  return "?";
}

RenderLight parseRenderLight(std::string_view text) {
  RenderLight light;
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find(':', start);
    parts.emplace_back(text.substr(start, end == std::string_view::npos ? end : end - start));
    if (end == std::string_view::npos) break;
    start = end + 1;
  }
  std::size_t next = 1;
  if (parts[0] == "point") {
    light.point = true;
    if (parts.size() < 2) fail("light '", text, "': a point light needs a position x,y,z in mm");
    const std::vector<double> xyz =
        parseNumberList(parts[1], ',', 3, "light '" + std::string(text) + "' position x,y,z (mm)");
    light.positionMm = Vec3d(xyz[0], xyz[1], xyz[2]);
    next = 2;
  } else if (parts[0] != "uniform") {
    fail("light '", text, "': expected uniform[:SPD[:I]] or point:x,y,z[:SPD[:I]]");
  }
  if (parts.size() > next) light.spectrum = parts[next];
  if (parts.size() > next + 1) {
    light.intensity = parseNumber(parts[next + 1], "light '" + std::string(text) + "' intensity");
    if (!(light.intensity >= 0)) fail("light '", text, "': the intensity must not be negative");
  }
  if (parts.size() > next + 2) fail("light '", text, "': too many ':' fields");
  return light;
}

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

std::shared_ptr<const ProfileTable> profileTableFor(
    const SkinModel& model, const Eigen::Matrix<double, 3, Eigen::Dynamic>& weights,
    const ProfileTableOptions& o, const JobContext& ctx, bool* built) {
  // Keyed by everything the table depends on: the model, the weights and the options.
  nlohmann::json key = {{"model", model.config().hash()},
                        {"bins", o.bins},
                        {"shells", o.shells},
                        {"inner", o.innerMm},
                        {"reach", o.reachMm},
                        {"q", o.qSamples},
                        {"sigmas", o.gaussianSigmasMm}};
  std::string bytes(reinterpret_cast<const char*>(weights.data()),
                    static_cast<std::size_t>(weights.size()) * sizeof(double));
  const std::string id = sha256Hex(jsonText(key) + bytes);
  static std::mutex mutex;
  static std::vector<std::pair<std::string, std::shared_ptr<const ProfileTable>>> cache;
  {
    std::lock_guard lock(mutex);
    for (const auto& [k, t] : cache)
      if (k == id) {
        if (built) *built = false;
        return t;
      }
  }
  auto table = std::make_shared<const ProfileTable>(ProfileTable::build(model, weights, o, ctx));
  std::lock_guard lock(mutex);
  cache.emplace_back(id, table);
  if (cache.size() > 8) cache.erase(cache.begin());
  if (built) *built = true;
  return table;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> renderWeights(const SkinModel& model,
                                                       const RigProfile& rig,
                                                       const RenderOptions& o,
                                                       const std::string& spectrum) {
  return xyzWeights(model,
                    resolveLight(spectrum.empty() ? o.illuminant : spectrum, rig, model.grid()));
}

namespace {

class Renderer {
 public:
  Renderer(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
           const RenderOptions& o, const JobContext& ctx)
      : model_(model), maps_(maps), rig_(rig), o_(o), ctx_(ctx) {}

  RenderResult run();

 private:
  bool has(RenderEffect e) const { return o_.effects.count(e) > 0; }
  void ran(RenderEffect e) { ++result_.counters.effectsRun[std::string(renderEffectName(e))]; }
  void setUpGeometry();
  std::vector<float> irradiance(const LightGroup& g, std::vector<std::vector<float>>* visibility);
  Image scatter(const ProfileTable& table, const Image& albedo, const std::vector<float>& e);
  Image scatterExact(const ProfileTable& table, const Image& albedo, const std::vector<float>& e);
  Image scatterGaussians(const ProfileTable& table, const Image& albedo,
                         const std::vector<float>& e);
  Image scatterHomogeneous(const ProfileTable& table, const Image& albedo,
                           const std::vector<float>& e);
  double texelMm(std::size_t p) const {
    return geo_.texelMm.empty() ? geo_.pitchMm : geo_.texelMm[p];
  }
  bool skin(std::size_t p) const { return mask_[p] >= 0.5f; }
  SkinParameters parametersAt(std::size_t p) const {
    return model_.checkParameters({maps_.channel("Cm")[p], maps_.channel("betam")[p],
                                   maps_.channel("Ch")[p], maps_.channel("Che")[p]},
                                  RangePolicy::Clamp);
  }
  double roughnessAt(std::size_t p) const {
    const auto it = maps_.channels.find("roughness");
    return it == maps_.channels.end() ? o_.specular.roughness : it->second[p];
  }
  double specularScaleAt(std::size_t p) const {
    const auto it = maps_.channels.find("specular");
    return o_.specular.intensity * (it == maps_.channels.end() ? 1.0 : it->second[p]);
  }
  void stage(const std::string& what, double fraction) {
    if (ctx_.progress) ctx_.progress(fraction, what);
    if (ctx_.cancelled()) throw Cancelled();
  }
  // A stage's context: its progress fills [spanLo_, spanHi_] of the whole render, so the bar
  // and its ETA move forward across the stages.
  JobContext sub(const std::string& what) const {
    JobContext c = ctx_;
    c.stage = what;
    if (ctx_.progress) {
      const double lo = spanLo_, hi = spanHi_;
      const auto outer = ctx_.progress;
      c.progress = [outer, lo, hi](double f, const std::string& stage) {
        outer(lo + (hi - lo) * f, stage);
      };
    }
    return c;
  }
  void span(double lo, double hi) {
    spanLo_ = lo;
    spanHi_ = hi;
  }
  double spanLo_ = 0, spanHi_ = 1;

  const SkinModel& model_;
  const MapBundle& maps_;
  const RigProfile& rig_;
  const RenderOptions& o_;
  const JobContext& ctx_;
  TexelGeometry geo_;
  std::vector<float> mask_;
  std::optional<MeshBvh> bvh_;
  RenderResult result_;
};

void Renderer::setUpGeometry() {
  geo_.width = maps_.width;
  geo_.height = maps_.height;
  const std::size_t n = maps_.pixelCount();
  mask_ = maps_.channel("mask");
  double pitch = o_.pitchMm;
  if (pitch <= 0) pitch = maps_.metadata.value("pixel_mm", 0.1);
  if (!(pitch > 0) || !std::isfinite(pitch))
    fail("the pixel pitch must be positive, got ", pitch, " mm");
  geo_.pitchMm = pitch;
  const bool needsGeometry = has(RenderEffect::Shading) || has(RenderEffect::Shadows) ||
                             has(RenderEffect::Specular) || has(RenderEffect::AmbientOcclusion);
  if (o_.mesh) {
    const TextureBake bake =
        bakeTextureSpace(*o_.mesh, maps_.width, maps_.height, sub("baking the mesh"));
    geo_.texelMm = bake.texelMm;
    geo_.position = bake.position;
    geo_.normal = bake.normal;
    std::size_t covered = 0;
    for (std::size_t p = 0; p < n; ++p) {
      if (!bake.covered[p]) mask_[p] = 0;
      covered += bake.covered[p] ? 1 : 0;
    }
    if (covered == 0) fail("the mesh's UVs cover no texel of the maps");
    Vec3d lo = Vec3d::Constant(INFINITY), hi = -lo;
    for (const auto& v : o_.mesh->positions) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    geo_.centre = (lo + hi) / 2;
    if (has(RenderEffect::Shadows) || has(RenderEffect::AmbientOcclusion)) bvh_.emplace(*o_.mesh);
    return;
  }
  if (o_.heightMm) {
    if (o_.heightMm->size() != n)
      fail("the height map has ", o_.heightMm->size(), " pixels, the maps ", maps_.width, "x",
           maps_.height, " (", n, "); it must be the maps' size");
    geo_.heightMm = *o_.heightMm;
  } else if (needsGeometry && maps_.channels.count("height")) {
    geo_.heightMm = maps_.channel("height");
  }
  for (float v : geo_.heightMm)
    if (!std::isfinite(v)) fail("the height map has a value that is not finite");
  if (!needsGeometry) return;
  geo_.position.resize(n);
  geo_.normal.resize(n);
  const int w = maps_.width, h = maps_.height;
  auto height = [&](int x, int y) {
    if (geo_.heightMm.empty()) return 0.0;
    x = std::clamp(x, 0, w - 1);
    y = std::clamp(y, 0, h - 1);
    return static_cast<double>(
        geo_.heightMm[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                      static_cast<std::size_t>(x)]);
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t p =
          static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      geo_.position[p] =
          Vec3f(static_cast<float>((x + 0.5 - w / 2.0) * pitch),
                static_cast<float>((h / 2.0 - y - 0.5) * pitch), static_cast<float>(height(x, y)));
      const double dX = (height(x + 1, y) - height(x - 1, y)) / (2 * pitch);
      const double dY = (height(x, y - 1) - height(x, y + 1)) / (2 * pitch);
      geo_.normal[p] = Vec3d(-dX, -dY, 1).normalized().cast<float>();
    }
  result_.counters.effectBufferBytes += n * 6 * sizeof(float);
}

// Scalar irradiance per texel from a group's lights (the colour is in the group's albedo).
std::vector<float> Renderer::irradiance(const LightGroup& g,
                                        std::vector<std::vector<float>>* visibility) {
  const std::size_t n = maps_.pixelCount();
  std::vector<float> e(n, 0.0f);
  std::vector<float> occlusion;
  bool anyUniform = false;
  for (const auto& l : g.lights) anyUniform = anyUniform || !l.point;
  if (anyUniform && has(RenderEffect::AmbientOcclusion)) {
    ran(RenderEffect::AmbientOcclusion);
    if (o_.mesh) {
      // Twelve fixed cosine-distributed rays per texel within 10 mm, on every fourth texel of
      // each axis, interpolated by nearest: occlusion varies slowly.
      occlusion.assign(n, 1.0f);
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
                const Vec3d t = (std::abs(nn.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY())
                                    .cross(nn)
                                    .normalized();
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
          sub("ambient occlusion"), 1);
      result_.counters.shadowRays += 12 * n / static_cast<std::size_t>(step * step);
    } else if (!geo_.heightMm.empty()) {
      occlusion = heightFieldOcclusion(geo_.heightMm, maps_.width, maps_.height, geo_.pitchMm,
                                       o_.aoStrength);
    }
    result_.counters.effectBufferBytes += occlusion.size() * sizeof(float);
  }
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
    if (has(RenderEffect::Shadows)) {
      ran(RenderEffect::Shadows);
      vis.assign(n, 1.0f);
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
                vis[p] = bvh_->occluded(pos + 0.01 * geo_.normal[p].cast<double>(), dir, dist)
                             ? 0.0f
                             : 1.0f;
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
                if (geo_.heightMm[static_cast<std::size_t>(iy) *
                                      static_cast<std::size_t>(maps_.width) +
                                  static_cast<std::size_t>(ix)] > q.z() + 1e-4) {
                  vis[p] = 0.0f;
                  break;
                }
              }
            }
          },
          sub("shadows"));
      result_.counters.shadowRays += n;
      result_.counters.effectBufferBytes += n * sizeof(float);
    }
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

Image Renderer::scatter(const ProfileTable& table, const Image& albedo,
                        const std::vector<float>& e) {
  ran(RenderEffect::Subsurface);
  switch (o_.scattering) {
    case ScatteringMethod::Exact:
      return scatterExact(table, albedo, e);
    case ScatteringMethod::Gaussians:
      return scatterGaussians(table, albedo, e);
    case ScatteringMethod::Homogeneous:
      return scatterHomogeneous(table, albedo, e);
  }
  return albedo;
}

// out_c(x) = √A_c(x) · Σ_y K_{x,c}(y) √A_c(y) E(y) M(y) / Σ_y K_{x,c}(y) M(y): the receiving
// texel's own profile K_x (its shape), normalised within the skin M so that light neither leaves
// the skin nor darkens its rim, with the albedo A split between where light enters and where it
// leaves (the epidermis is crossed twice; "pre- and post-scatter texturing", d'Eon & Luebke,
// GPU Gems 3 ch. 14): pigment edges soften with the diffusion length, and a uniform patch under
// uniform light returns its albedo exactly.
Image Renderer::scatterExact(const ProfileTable& table, const Image& albedo,
                             const std::vector<float>& e) {
  const int w = maps_.width, h = maps_.height, shells = table.shells();
  const std::size_t n = maps_.pixelCount();
  Image out = albedo;
  // Tap lists per texel size: one for maps; for meshes, sizes quantised to 1 % steps.
  std::mutex tapsMutex;
  std::map<int, std::shared_ptr<const std::vector<GatherTap>>> tapsBySize;
  auto tapsFor = [&](double size) {
    const int level = static_cast<int>(std::lround(std::log(size) / std::log(1.01)));
    std::lock_guard lock(tapsMutex);
    auto& t = tapsBySize[level];
    if (!t)
      t = std::make_shared<const std::vector<GatherTap>>(
          gatherTaps(table, std::pow(1.01, level), 256));
    return std::make_pair(t, geo_.texelMm.empty() ? size : std::pow(1.01, level));
  };
  const std::vector<float> entering = enteringLight(albedo, e);
  std::atomic<std::size_t> taps{0};
  parallelFor(
      static_cast<std::size_t>(h),
      [&](std::size_t b, std::size_t en) {
        std::vector<float> shape(3 * static_cast<std::size_t>(shells));
        std::vector<double> density(3 * static_cast<std::size_t>(shells));
        std::size_t visited = 0;
        for (std::size_t y = b; y < en; ++y)
          for (int x = 0; x < w; ++x) {
            const std::size_t p = y * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
            if (!skin(p)) continue;
            const auto [tapList, size] =
                geo_.texelMm.empty() ? tapsFor(geo_.pitchMm) : tapsFor(texelMm(p));
            table.shape(parametersAt(p), shape);
            const double area = size * size;
            double centre[3];
            for (int c = 0; c < 3; ++c) {
              const std::span<const float> s(&shape[static_cast<std::size_t>(c * shells)],
                                             static_cast<std::size_t>(shells));
              for (int k = 0; k < shells; ++k)
                density[static_cast<std::size_t>(c * shells + k)] = table.shellDensity(s, k) * area;
              centre[c] = table.energyWithin(s, size / std::sqrt(std::numbers::pi));
            }
            double num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
            for (const GatherTap& t : *tapList) {
              const int xx = x + t.dx, yy = static_cast<int>(y) + t.dy;
              if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
              const std::size_t q = static_cast<std::size_t>(yy) * static_cast<std::size_t>(w) +
                                    static_cast<std::size_t>(xx);
              if (!skin(q)) continue;
              for (int c = 0; c < 3; ++c) {
                const double wt =
                    t.shell < 0
                        ? centre[c]
                        : t.fraction * density[static_cast<std::size_t>(c * shells + t.shell)];
                num[c] += wt * entering[q * 3 + static_cast<std::size_t>(c)];
                den[c] += wt;
              }
              ++visited;
            }
            for (int c = 0; c < 3; ++c)
              out.at(p, c) = den[c] > 0
                                 ? static_cast<float>(leaving(albedo.at(p, c)) * num[c] / den[c])
                                 : albedo.at(p, c) * e[p];
          }
        taps += visited;
      },
      sub("scattering (exact)"), 1);
  result_.counters.gatherTaps += taps.load();
  result_.counters.effectBufferBytes += n * 3 * sizeof(float);
  return out;
}

Image Renderer::scatterGaussians(const ProfileTable& table, const Image& albedo,
                                 const std::vector<float>& e) {
  const int w = maps_.width, h = maps_.height;
  const std::size_t n = maps_.pixelCount();
  const auto& sigmas = table.options().gaussianSigmasMm;
  const std::size_t gs = sigmas.size();
  // Blur widths in texels: each Gaussian's width at the map's pitch; for a mesh, a ladder of
  // widths a factor √2 apart covering every texel's size, blended per texel in log width.
  double sizeLo = geo_.pitchMm, sizeHi = geo_.pitchMm;
  if (!geo_.texelMm.empty()) {
    sizeLo = INFINITY;
    sizeHi = 0;
    for (std::size_t p = 0; p < n; ++p)
      if (skin(p)) {
        sizeLo = std::min(sizeLo, static_cast<double>(geo_.texelMm[p]));
        sizeHi = std::max(sizeHi, static_cast<double>(geo_.texelMm[p]));
      }
  }
  std::vector<double> ladder;
  if (geo_.texelMm.empty()) {
    for (double s : sigmas) ladder.push_back(s / geo_.pitchMm);
  } else {
    const double lo = sigmas.front() / sizeHi, hi = sigmas.back() / sizeLo;
    for (double s = lo / 1.0001; s < hi * std::sqrt(2.0); s *= std::sqrt(2.0)) ladder.push_back(s);
  }
  // The entering light per channel, within the skin, as one 3-channel image; the mask alone.
  std::vector<float> em = enteringLight(albedo, e), m(n);
  for (std::size_t p = 0; p < n; ++p) {
    m[p] = skin(p) ? 1.0f : 0.0f;
    for (int c = 0; c < 3; ++c) em[p * 3 + static_cast<std::size_t>(c)] *= m[p];
  }
  const cv::Mat emMat(h, w, CV_32FC3, em.data()), mMat(h, w, CV_32F, m.data());
  // Normalised blur per ladder width: B[EM]/B[M] (identity below a third of a texel).
  std::vector<cv::Mat> level(ladder.size());
  parallelFor(
      ladder.size(),
      [&](std::size_t b, std::size_t en) {
        for (std::size_t i = b; i < en; ++i) {
          if (ladder[i] < 0.33) {
            level[i] = emMat.clone();
            continue;
          }
          const cv::Mat num = gaussianBlur(emMat, ladder[i]), den = gaussianBlur(mMat, ladder[i]);
          cv::Mat den3;
          cv::merge(std::vector<cv::Mat>{den, den, den}, den3);
          level[i] = num / cv::max(den3, 1e-6);
        }
      },
      sub("scattering (blurs)"), 1);
  for (double sigmaPx : ladder) result_.counters.blurs += sigmaPx < 0.33 ? 0 : 2;
  result_.counters.effectBufferBytes += (3 * ladder.size() + 4) * n * sizeof(float);
  Image out = albedo;
  parallelFor(
      n,
      [&](std::size_t b, std::size_t en) {
        std::vector<float> weights(3 * gs);
        for (std::size_t p = b; p < en; ++p) {
          if (!skin(p)) continue;
          table.gaussianWeights(parametersAt(p), weights);
          const int y = static_cast<int>(p / static_cast<std::size_t>(w)),
                    x = static_cast<int>(p % static_cast<std::size_t>(w));
          double blurred[3] = {0, 0, 0};
          for (std::size_t j = 0; j < gs; ++j) {
            cv::Vec3f value;
            if (geo_.texelMm.empty()) {
              value = level[j].at<cv::Vec3f>(y, x);
            } else {
              const double sPx = sigmas[j] / texelMm(p);
              const double t = std::clamp(std::log(sPx / ladder[0]) / std::log(std::sqrt(2.0)), 0.0,
                                          static_cast<double>(ladder.size() - 1));
              const std::size_t i =
                  ladder.size() == 1 ? 0 : std::min(static_cast<std::size_t>(t), ladder.size() - 2);
              const float f =
                  ladder.size() == 1 ? 0.0f : static_cast<float>(t - static_cast<double>(i));
              value = (1 - f) * level[i].at<cv::Vec3f>(y, x);
              if (ladder.size() > 1) value += f * level[i + 1].at<cv::Vec3f>(y, x);
            }
            for (int c = 0; c < 3; ++c)
              blurred[c] += weights[static_cast<std::size_t>(c) * gs + j] * value[c];
          }
          for (int c = 0; c < 3; ++c)
            out.at(p, c) = static_cast<float>(leaving(albedo.at(p, c)) * blurred[c]);
        }
      },
      sub("scattering (blend)"));
  return out;
}

Image Renderer::scatterHomogeneous(const ProfileTable& table, const Image& albedo,
                                   const std::vector<float>& e) {
  const int w = maps_.width, h = maps_.height, shells = table.shells();
  const std::size_t n = maps_.pixelCount();
  // One profile: at the mean parameters over the skin (mean of the cube roots for Cm and Ch,
  // the table's coordinates), at the median texel size.
  double u = 0, b = 0, v = 0, c = 0;
  std::size_t count = 0;
  std::vector<float> sizes;
  for (std::size_t p = 0; p < n; ++p)
    if (skin(p)) {
      const SkinParameters q = parametersAt(p);
      u += std::cbrt(q.cm);
      b += q.betam;
      v += std::cbrt(q.ch);
      c += q.che;
      ++count;
      if (!geo_.texelMm.empty()) sizes.push_back(geo_.texelMm[p]);
    }
  if (count == 0) return albedo;
  u /= static_cast<double>(count);
  v /= static_cast<double>(count);
  const SkinParameters mean{u * u * u, b / static_cast<double>(count), v * v * v,
                            c / static_cast<double>(count)};
  double size = geo_.pitchMm;
  if (!sizes.empty()) {
    std::nth_element(sizes.begin(), sizes.begin() + static_cast<std::ptrdiff_t>(sizes.size() / 2),
                     sizes.end());
    size = sizes[sizes.size() / 2];
  }
  std::vector<float> shape(3 * static_cast<std::size_t>(shells));
  table.shape(mean, shape);
  const auto taps = gatherTaps(table, size, 256);
  int radius = 0;
  for (const auto& t : taps)
    radius = std::max({radius, std::abs(static_cast<int>(t.dx)), std::abs(static_cast<int>(t.dy))});
  const std::vector<float> entering = enteringLight(albedo, e);
  std::vector<float> em(n), m(n);
  for (std::size_t p = 0; p < n; ++p) m[p] = skin(p) ? 1.0f : 0.0f;
  const cv::Mat emMat(h, w, CV_32F, em.data()), mMat(h, w, CV_32F, m.data());
  Image out = albedo;
  for (int ch = 0; ch < 3; ++ch) {
    for (std::size_t p = 0; p < n; ++p)
      em[p] = m[p] * entering[p * 3 + static_cast<std::size_t>(ch)];
    const std::span<const float> s(&shape[static_cast<std::size_t>(ch * shells)],
                                   static_cast<std::size_t>(shells));
    cv::Mat kernel = cv::Mat::zeros(2 * radius + 1, 2 * radius + 1, CV_32F);
    for (const auto& t : taps)
      kernel.at<float>(t.dy + radius, t.dx + radius) += static_cast<float>(
          t.shell < 0 ? table.energyWithin(s, size / std::sqrt(std::numbers::pi))
                      : t.fraction * table.shellDensity(s, t.shell) * size * size);
    cv::Mat num, den;
    cv::filter2D(emMat, num, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    cv::filter2D(mMat, den, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    for (std::size_t p = 0; p < n; ++p) {
      if (!skin(p)) continue;
      const int y = static_cast<int>(p / static_cast<std::size_t>(w)),
                x = static_cast<int>(p % static_cast<std::size_t>(w));
      const float d = den.at<float>(y, x);
      out.at(p, ch) =
          d > 1e-9f ? leaving(albedo.at(p, ch)) * num.at<float>(y, x) / d : albedo.at(p, ch) * e[p];
    }
  }
  result_.counters.effectBufferBytes += 7 * n * sizeof(float);
  return out;
}

RenderResult Renderer::run() {
  const auto start = std::chrono::steady_clock::now();
  if (maps_.width <= 0 || maps_.height <= 0) fail("the maps are empty");
  if (o_.lights.empty()) fail("a render needs at least one light");
  if (!(o_.aoStrength >= 0 && o_.aoStrength <= 1))
    fail("ao strength must be within 0..1, got ", o_.aoStrength);
  if (o_.specular.model != "ggx" && o_.specular.model != "blinn-phong")
    fail("unknown specular model '", o_.specular.model, "' (models: ggx, blinn-phong)");
  if (!(o_.specular.roughness > 0 && o_.specular.roughness <= 1))
    fail("specular roughness must be within (0, 1], got ", o_.specular.roughness);
  const bool pointLights =
      std::any_of(o_.lights.begin(), o_.lights.end(), [](const RenderLight& l) { return l.point; });
  if (has(RenderEffect::Shadows) && !pointLights)
    fail("shadows need a point light (--light point:x,y,z)");
  span(0, 0);  // the bake is quick: its progress stays at the start
  setUpGeometry();
  const WavelengthGrid& grid = model_.grid();
  const Spectrum primary = resolveLight(o_.illuminant, rig_, grid);
  // Lights grouped by spectrum: each spectrum has its own profiles (scattering depends on
  // wavelength) and albedo; the render is their sum.
  std::vector<LightGroup> groups;
  for (const auto& l : o_.lights) {
    const std::string name = l.spectrum.empty() ? o_.illuminant : l.spectrum;
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const LightGroup& g) { return g.spectrumName == name; });
    if (it == groups.end()) {
      groups.push_back({name, l.spectrum.empty() ? primary : resolveLight(name, rig_, grid), {}});
      it = groups.end() - 1;
    }
    it->lights.push_back(l);
    if (l.point && !o_.mesh && l.positionMm.z() <= 0)
      fail("a point light must be above the skin (z > 0 mm), got z = ", l.positionMm.z());
  }
  const std::size_t n = maps_.pixelCount();
  Image diffuse;
  diffuse.width = maps_.width;
  diffuse.height = maps_.height;
  diffuse.channels = 3;
  diffuse.channelNames = {"R", "G", "B"};
  diffuse.pixels.assign(n * 3, 0.0f);
  // Everything is lit and scattered in CIE XYZ, white-balanced to linear sRGB at the end.
  const Mat3 toSrgb = whiteBalanceToSrgb(
      model_,
      resolveLight(o_.whiteBalance == "illuminant" ? o_.illuminant : o_.whiteBalance, rig_, grid),
      rig_.cat);
  double exposure = 1;
  if (o_.exposeForWhite) {
    const auto w = xyzWeights(model_, primary);
    const Vec3 white = toSrgb * Vec3(w.row(0).sum(), w.row(1).sum(), w.row(2).sum());
    if (white.maxCoeff() > 0) exposure = 1 / white.maxCoeff();
  }
  std::vector<Vec3d> specularColour;
  std::vector<std::vector<std::vector<float>>> visibility(groups.size());
  nlohmann::json profileInfo = nlohmann::json::array();
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    const LightGroup& g = groups[gi];
    // Of each light's share of 90 %: albedo 10 %, irradiance 10 %, profiles 50 %, scattering 30 %.
    const double g0 = 0.9 * static_cast<double>(gi) / static_cast<double>(groups.size());
    const double gw = 0.9 / static_cast<double>(groups.size());
    stage("lighting " + g.spectrumName, g0);
    span(g0, g0 + 0.1 * gw);
    const auto weights = renderWeights(model_, rig_, o_, g.spectrumName);
    Vec3d white = Vec3d::Zero();
    for (Eigen::Index i = 0; i < weights.cols(); ++i) white += weights.col(i);
    specularColour.push_back(exposure * toSrgb * white);  // a perfect white, balanced, exposed
    const Image albedo = albedoImage(model_, maps_, weights, sub("albedo"));
    span(g0 + 0.1 * gw, g0 + 0.2 * gw);
    const std::vector<float> e =
        irradiance(g, has(RenderEffect::Specular) ? &visibility[gi] : nullptr);
    Image lit;
    if (has(RenderEffect::Subsurface)) {
      bool built = false;
      span(g0 + 0.2 * gw, g0 + 0.7 * gw);
      const auto table =
          profileTableFor(model_, weights, o_.profiles, sub("scattering profiles"), &built);
      if (built) result_.counters.profileNodes += table->nodes();
      profileInfo.push_back({{"light", g.spectrumName},
                             {"nodes", table->nodes()},
                             {"gaussian_fit_error_max", table->maxFitError()},
                             {"gaussian_fit_error_mean", table->meanFitError()},
                             {"build_seconds", built ? table->buildSeconds() : 0.0}});
      span(g0 + 0.7 * gw, g0 + gw);
      lit = scatter(*table, albedo, e);
    } else {
      lit = albedo;
      for (std::size_t p = 0; p < n; ++p)
        for (int c = 0; c < 3; ++c) lit.at(p, c) *= e[p];
    }
    for (std::size_t i = 0; i < lit.pixels.size(); ++i) diffuse.pixels[i] += lit.pixels[i];
  }
  for (std::size_t p = 0; p < n; ++p) {
    const Vec3 rgb = exposure * toSrgb * Vec3(diffuse.at(p, 0), diffuse.at(p, 1), diffuse.at(p, 2));
    for (int c = 0; c < 3; ++c) diffuse.at(p, c) = static_cast<float>(rgb[c]);
  }
  stage("composing", 0.9);
  span(0.9, 1.0);
  // The view: texture space for maps (orthographic from +z), the camera for a mesh.
  ViewRaster raster;
  const bool viewIsTexture = !o_.mesh;
  if (!viewIsTexture) raster = rasterizeView(*o_.mesh, o_.camera, sub("rasterising"));
  const int outW = viewIsTexture ? maps_.width : raster.width;
  const int outH = viewIsTexture ? maps_.height : raster.height;
  const std::size_t outN = static_cast<std::size_t>(outW) * static_cast<std::size_t>(outH);
  std::vector<float> diffuseView(outN * 3, 0.0f), specularView;
  std::vector<std::size_t> texelOf(outN, SIZE_MAX);
  for (std::size_t q = 0; q < outN; ++q) {
    if (viewIsTexture) {
      if (skin(q)) texelOf[q] = q;
      continue;
    }
    if (!raster.covered[q]) continue;
    const double fx = std::clamp(static_cast<double>(raster.uv[q].x()) * maps_.width - 0.5, 0.0,
                                 maps_.width - 1.0);
    const double fy = std::clamp((1 - static_cast<double>(raster.uv[q].y())) * maps_.height - 0.5,
                                 0.0, maps_.height - 1.0);
    const std::size_t t =
        static_cast<std::size_t>(std::lround(fy)) * static_cast<std::size_t>(maps_.width) +
        static_cast<std::size_t>(std::lround(fx));
    if (skin(t)) texelOf[q] = t;
  }
  for (std::size_t q = 0; q < outN; ++q) {
    if (texelOf[q] == SIZE_MAX) continue;
    if (viewIsTexture) {
      for (int c = 0; c < 3; ++c)
        diffuseView[q * 3 + static_cast<std::size_t>(c)] = diffuse.at(q, c);
      continue;
    }
    // Bilinear within the skin: texels outside the mask do not bleed in.
    const double fx = std::clamp(static_cast<double>(raster.uv[q].x()) * maps_.width - 0.5, 0.0,
                                 maps_.width - 1.0);
    const double fy = std::clamp((1 - static_cast<double>(raster.uv[q].y())) * maps_.height - 0.5,
                                 0.0, maps_.height - 1.0);
    const int x0 = std::min(static_cast<int>(fx), maps_.width - 2 < 0 ? 0 : maps_.width - 2);
    const int y0 = std::min(static_cast<int>(fy), maps_.height - 2 < 0 ? 0 : maps_.height - 2);
    double sum[3] = {0, 0, 0}, wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int xx = std::min(x0 + dx, maps_.width - 1), yy = std::min(y0 + dy, maps_.height - 1);
        const std::size_t t = static_cast<std::size_t>(yy) * static_cast<std::size_t>(maps_.width) +
                              static_cast<std::size_t>(xx);
        if (!skin(t)) continue;
        const double wt = (dx ? fx - x0 : 1 - (fx - x0)) * (dy ? fy - y0 : 1 - (fy - y0));
        for (int c = 0; c < 3; ++c) sum[c] += wt * diffuse.at(t, c);
        wsum += wt;
      }
    for (int c = 0; c < 3; ++c)
      diffuseView[q * 3 + static_cast<std::size_t>(c)] =
          static_cast<float>(wsum > 0 ? sum[c] / wsum : diffuse.at(texelOf[q], c));
  }
  if (has(RenderEffect::Specular)) {
    ran(RenderEffect::Specular);
    specularView.assign(outN * 3, 0.0f);
    const bool anyUniform = std::any_of(o_.lights.begin(), o_.lights.end(),
                                        [](const RenderLight& l) { return !l.point; });
    std::optional<DirectionalAlbedo> uniformAlbedo;
    if (anyUniform) uniformAlbedo.emplace(o_.specular.model);
    result_.counters.effectBufferBytes += outN * 3 * sizeof(float);
    parallelFor(
        outN,
        [&](std::size_t b, std::size_t en) {
          for (std::size_t q = b; q < en; ++q) {
            const std::size_t t = texelOf[q];
            if (t == SIZE_MAX) continue;
            const Vec3d pos =
                viewIsTexture ? geo_.position[t].cast<double>() : raster.position[q].cast<double>();
            const Vec3d nrm =
                viewIsTexture ? geo_.normal[t].cast<double>() : raster.normal[q].cast<double>();
            const Vec3d v = viewIsTexture
                                ? Vec3d::UnitZ()
                                : (o_.camera.fovYDeg > 0
                                       ? Vec3d((o_.camera.eye - pos).normalized())
                                       : Vec3d((o_.camera.eye - o_.camera.target).normalized()));
            const double rough = std::clamp(roughnessAt(t), 0.02, 1.0), scale = specularScaleAt(t);
            Vec3d s = Vec3d::Zero();
            for (std::size_t gi = 0; gi < groups.size(); ++gi) {
              double amount = 0;
              for (std::size_t li = 0; li < groups[gi].lights.size(); ++li) {
                const RenderLight& l = groups[gi].lights[li];
                const auto& vis = visibility[gi][li];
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
              s += amount * specularColour[gi];
            }
            for (int c = 0; c < 3; ++c)
              specularView[q * 3 + static_cast<std::size_t>(c)] = static_cast<float>(scale * s[c]);
          }
        },
        sub("specular"));
  }
  Image& img = result_.image;
  img.width = outW;
  img.height = outH;
  img.channelNames = {"R", "G", "B"};
  if (o_.layers) {
    for (const char* c : {"diffuse.R", "diffuse.G", "diffuse.B"}) img.channelNames.emplace_back(c);
    if (has(RenderEffect::Specular))
      for (const char* c : {"specular.R", "specular.G", "specular.B"})
        img.channelNames.emplace_back(c);
  }
  img.channels = static_cast<int>(img.channelNames.size());
  img.pixels.assign(outN * static_cast<std::size_t>(img.channels), 0.0f);
  for (std::size_t q = 0; q < outN; ++q)
    for (int c = 0; c < 3; ++c) {
      const float d = diffuseView[q * 3 + static_cast<std::size_t>(c)];
      const float s =
          specularView.empty() ? 0.0f : specularView[q * 3 + static_cast<std::size_t>(c)];
      img.at(q, c) = d + s;
      if (o_.layers) {
        img.at(q, 3 + c) = d;
        if (!specularView.empty()) img.at(q, 6 + c) = s;
      }
    }
  if (o_.mesh) result_.texture = diffuse;
  nlohmann::json lights = nlohmann::json::array();
  for (const auto& l : o_.lights)
    lights.push_back({{"type", l.point ? "point" : "uniform"},
                      {"position_mm", l.point ? nlohmann::json{l.positionMm.x(), l.positionMm.y(),
                                                               l.positionMm.z()}
                                              : nlohmann::json(nullptr)},
                      {"spectrum", l.spectrum.empty() ? o_.illuminant : l.spectrum},
                      {"intensity", l.intensity}});
  nlohmann::json effects = nlohmann::json::array();
  for (RenderEffect e : o_.effects) effects.push_back(renderEffectName(e));
  result_.info = {
      {"illuminant", o_.illuminant},
      {"white_balance", o_.whiteBalance},
      {"lights", lights},
      {"effects", effects},
      {"scattering", scatteringMethodName(o_.scattering)},
      {"pitch_mm", geo_.pitchMm},
      {"geometry", o_.mesh ? "mesh" : (geo_.heightMm.empty() ? "flat" : "height")},
      {"profiles", profileInfo},
      {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()}};
  stage("done", 1.0);
  return std::move(result_);
}

}  // namespace

RenderResult renderMaps(const SkinModel& model, const MapBundle& maps, const RigProfile& rig,
                        const RenderOptions& options, const JobContext& ctx) {
  Renderer r(model, maps, rig, options, ctx);
  return r.run();
}

}  // namespace skin

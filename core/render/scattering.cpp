// Subsurface scattering in texture space (paper §7.1, docs/rendering.md "Scattering methods"):
// the exact per-texel gather, the blended Gaussian blurs, and the homogeneous shortcut.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <mutex>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "core/render/renderer.h"

namespace skin::render_detail {

namespace {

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

// One width of the blur ladder: the entering light (XYZ) and the mask blurred together as one
// 4-channel image. Widths up to 4 texels are blurred band by band of rows as the blend needs
// them (no full-size level is kept: on this machine touching fresh memory costs as much as the
// blurs); larger widths are blurred on a reduced copy (a factor of two per octave above 4
// texels) that the blend samples bilinearly, as cv::resize would upsample it; below a third of
// a texel: the light itself.
struct BlurLevel {
  enum Kind { Identity, Band, Reduced } kind = Identity;
  double sigmaPx = 0;
  cv::Mat data;  // Reduced: CV_32FC4 at 1/factor of the map's size
  int factor = 1;
  std::vector<int> x0, y0;  // bilinear taps of each map column and row (Reduced)
  std::vector<float> tx, ty;
};

// cv::resize's INTER_LINEAR source position of a destination index (half-pixel centres).
void linearTaps(int dst, int src, std::vector<int>& i0, std::vector<float>& t) {
  const double scale = static_cast<double>(src) / dst;
  i0.resize(static_cast<std::size_t>(dst));
  t.resize(static_cast<std::size_t>(dst));
  for (int d = 0; d < dst; ++d) {
    const double f = (d + 0.5) * scale - 0.5;
    int k = static_cast<int>(std::floor(f));
    float u = static_cast<float>(f - k);
    if (k < 0) k = 0, u = 0;
    if (k >= src - 1) k = src - 1, u = 0;
    i0[static_cast<std::size_t>(d)] = k;
    t[static_cast<std::size_t>(d)] = u;
  }
}

// Rows [r0, r1) of a blur of `src` into `dst`: a band reads the rows around it from its parent
// image, so bands join without seams (bit-identical to blurring the whole image).
void blurRows(const cv::Mat& src, int r0, int r1, double sigmaPx, cv::Mat& dst) {
  cv::Mat out = dst.rowRange(0, r1 - r0);
  cv::GaussianBlur(src.rowRange(r0, r1), out, cv::Size(0, 0), sigmaPx, sigmaPx, cv::BORDER_REFLECT);
}

constexpr int kBandRows = 64;  // rows per band: the kernel's halo is re-filtered per band

// A whole blur on all cores, band by band (OpenCV's float filters run on one thread).
cv::Mat blurBands(const cv::Mat& src, double sigmaPx, const JobContext& ctx) {
  cv::Mat out(src.size(), src.type());
  const int bands = (src.rows + kBandRows - 1) / kBandRows;
  parallelFor(
      static_cast<std::size_t>(bands),
      [&](std::size_t b, std::size_t e) {
        for (std::size_t i = b; i < e; ++i) {
          const int r0 = static_cast<int>(i) * kBandRows, r1 = std::min(src.rows, r0 + kBandRows);
          cv::Mat dst = out.rowRange(r0, r1);
          blurRows(src, r0, r1, sigmaPx, dst);
        }
      },
      ctx, 1);
  return out;
}

BlurLevel blurLevel(const cv::Mat& src, double sigmaPx, const JobContext& ctx) {
  BlurLevel level;
  level.sigmaPx = sigmaPx;
  if (sigmaPx < 0.33) return level;
  while (sigmaPx / (level.factor * 2) >= 4 &&
         std::min(src.rows, src.cols) / (level.factor * 2) >= 8)
    level.factor *= 2;
  const int f = level.factor;
  if (f == 1) {
    level.kind = BlurLevel::Band;
    return level;
  }
  level.kind = BlurLevel::Reduced;
  cv::Mat small;
  cv::resize(src, small, cv::Size((src.cols + f - 1) / f, (src.rows + f - 1) / f), 0, 0,
             cv::INTER_AREA);
  // The box average already spread the signal by (factor² − 1)/12 texels² (variance).
  const double rest = std::sqrt(std::max(0.25, sigmaPx * sigmaPx - (f * f - 1) / 12.0)) / f;
  level.data = blurBands(small, rest, ctx);
  linearTaps(src.cols, small.cols, level.x0, level.tx);
  linearTaps(src.rows, small.rows, level.y0, level.ty);
  return level;
}

// The ladder's levels along one row y: level i's blurred (light X, Y, Z, mask) at column x.
struct RowLevels {
  struct Row {
    BlurLevel::Kind kind;
    const cv::Vec4f *a, *b;  // the row (Identity, Band) or the two reduced rows
    float fy;
    const BlurLevel* level;
  };
  std::vector<Row> rows;
  cv::Vec4f at(std::size_t i, int x) const {
    const Row& r = rows[i];
    if (r.kind != BlurLevel::Reduced) return r.a[x];
    const auto ux = static_cast<std::size_t>(x);
    const int x0 = r.level->x0[ux], x1 = std::min(x0 + 1, r.level->data.cols - 1);
    const float fx = r.level->tx[ux];
    return (1 - r.fy) * ((1 - fx) * r.a[x0] + fx * r.a[x1]) +
           r.fy * ((1 - fx) * r.b[x0] + fx * r.b[x1]);
  }
};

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

// The blur ladder of a render: each Gaussian's width at the map's pitch; for a mesh, widths a
// factor √2 apart covering every texel's size, blended per texel in log width.
struct BlurLadder {
  std::vector<double> widthsPx;
  std::vector<BlurLevel> levels;
  bool perTexel = false;
  // Gaussian j (σ mm) at a texel of `sizeMm`: ladder entry i and the weight of entry i + 1.
  std::pair<std::size_t, float> position(std::size_t j, double sigmaMm, double sizeMm) const {
    if (!perTexel) return {j, 0.0f};
    if (widthsPx.size() == 1) return {0, 0.0f};
    const double t = std::clamp(std::log(sigmaMm / sizeMm / widthsPx[0]) / std::log(std::sqrt(2.0)),
                                0.0, static_cast<double>(widthsPx.size() - 1));
    const std::size_t i = std::min(static_cast<std::size_t>(t), widthsPx.size() - 2);
    return {i, static_cast<float>(t - static_cast<double>(i))};
  }
};

std::vector<double> ladderWidths(const std::vector<double>& sigmas, const TexelGeometry& geo,
                                 const std::vector<float>& mask) {
  std::vector<double> ladder;
  if (geo.texelMm.empty()) {
    for (double s : sigmas) ladder.push_back(s / geo.pitchMm);
    return ladder;
  }
  double sizeLo = INFINITY, sizeHi = 0;
  for (std::size_t p = 0; p < mask.size(); ++p)
    if (mask[p] >= 0.5f) {
      sizeLo = std::min(sizeLo, static_cast<double>(geo.texelMm[p]));
      sizeHi = std::max(sizeHi, static_cast<double>(geo.texelMm[p]));
    }
  const double lo = sigmas.front() / sizeHi, hi = sigmas.back() / sizeLo;
  for (double s = lo / 1.0001; s < hi * std::sqrt(2.0); s *= std::sqrt(2.0)) ladder.push_back(s);
  return ladder;
}

// Per texel: the irradiance × the albedo's entering share within the skin (X, Y, Z) and the
// skin mask, as one 4-channel image, so that one blur spreads both.
std::vector<cv::Vec4f> enteringLightAndMask(const Image& albedo, const std::vector<float>& e,
                                            const std::vector<float>& mask, const JobContext& ctx) {
  std::vector<cv::Vec4f> out(albedo.pixelCount());
  parallelFor(
      out.size(),
      [&](std::size_t b, std::size_t en) {
        for (std::size_t p = b; p < en; ++p) {
          const float m = mask[p] >= 0.5f ? 1.0f : 0.0f;
          for (int c = 0; c < 3; ++c) out[p][c] = enteringShare(albedo.at(p, c)) * e[p] * m;
          out[p][3] = m;
        }
      },
      ctx);
  return out;
}

// The ladder's blurs, each one separable blur of the 4-channel light-and-mask image `em`.
BlurLadder blurLadder(const std::vector<double>& sigmas, const TexelGeometry& geo,
                      const std::vector<float>& mask, const std::vector<cv::Vec4f>& em,
                      RenderCounters& counters, const JobContext& span) {
  BlurLadder ladder;
  ladder.perTexel = !geo.texelMm.empty();
  ladder.widthsPx = ladderWidths(sigmas, geo, mask);
  const cv::Mat emMat(geo.height, geo.width, CV_32FC4, const_cast<cv::Vec4f*>(em.data()));
  ladder.levels.resize(ladder.widthsPx.size());
  for (std::size_t i = 0; i < ladder.widthsPx.size(); ++i) {
    ladder.levels[i] = blurLevel(emMat, ladder.widthsPx[i], span);
    if (ladder.levels[i].kind == BlurLevel::Identity) continue;
    ++counters.blurs;
    counters.effectBufferBytes += ladder.levels[i].data.total() * sizeof(cv::Vec4f);
  }
  counters.effectBufferBytes += em.size() * sizeof(cv::Vec4f);
  return ladder;
}

// Runs blend(y, levels) for every row, in bands of rows on all cores; each band first blurs
// its rows of the full-size widths into buffers of its own, reused band after band.
void blendInBands(const BlurLadder& ladder, const std::vector<cv::Vec4f>& em, int w, int h,
                  const std::function<void(int, const RowLevels&)>& blend, RenderCounters& counters,
                  const JobContext& ctx) {
  const cv::Mat emMat(h, w, CV_32FC4, const_cast<cv::Vec4f*>(em.data()));
  const std::size_t bands = static_cast<std::size_t>((h + kBandRows - 1) / kBandRows);
  const auto threads = static_cast<std::size_t>(ctx.threads > 0 ? ctx.threads : hardwareThreads());
  const std::size_t grain = std::max<std::size_t>(1, bands / (2 * threads));
  const std::size_t nl = ladder.levels.size();
  std::size_t bandLevels = 0;
  for (const auto& l : ladder.levels) bandLevels += l.kind == BlurLevel::Band ? 1 : 0;
  counters.effectBufferBytes += std::min(bands, 2 * threads) * bandLevels *
                                static_cast<std::size_t>(kBandRows * w) * sizeof(cv::Vec4f);
  parallelFor(
      bands,
      [&](std::size_t b, std::size_t e) {
        std::vector<cv::Mat> buffers(nl);
        RowLevels row;
        row.rows.resize(nl);
        for (std::size_t band = b; band < e; ++band) {
          const int r0 = static_cast<int>(band) * kBandRows, r1 = std::min(h, r0 + kBandRows);
          for (std::size_t i = 0; i < nl; ++i) {
            if (ladder.levels[i].kind != BlurLevel::Band) continue;
            if (buffers[i].empty()) buffers[i].create(kBandRows, w, CV_32FC4);
            blurRows(emMat, r0, r1, ladder.levels[i].sigmaPx, buffers[i]);
          }
          for (int y = r0; y < r1; ++y) {
            for (std::size_t i = 0; i < nl; ++i) {
              const BlurLevel& l = ladder.levels[i];
              RowLevels::Row& r = row.rows[i];
              r = {l.kind, nullptr, nullptr, 0.0f, &l};
              if (l.kind == BlurLevel::Identity) {
                r.a = &em[static_cast<std::size_t>(y) * static_cast<std::size_t>(w)];
              } else if (l.kind == BlurLevel::Band) {
                r.a = buffers[i].ptr<cv::Vec4f>(y - r0);
              } else {
                const int y0 = l.y0[static_cast<std::size_t>(y)];
                r.a = l.data.ptr<cv::Vec4f>(y0);
                r.b = l.data.ptr<cv::Vec4f>(std::min(y0 + 1, l.data.rows - 1));
                r.fy = l.ty[static_cast<std::size_t>(y)];
              }
            }
            blend(y, row);
          }
        }
      },
      ctx, grain);
}

}  // namespace

Image Renderer::scatter(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                        const JobContext& span) {
  ran(RenderEffect::Subsurface);
  switch (o_.scattering) {
    case ScatteringMethod::Exact:
      return scatterExact(table, std::move(albedo), e, span);
    case ScatteringMethod::Gaussians:
      return scatterGaussians(table, std::move(albedo), e, span);
    case ScatteringMethod::Homogeneous:
      return scatterHomogeneous(table, std::move(albedo), e, span);
  }
  return albedo;
}

// out_c(x) = √A_c(x) · Σ_y K_{x,c}(y) √A_c(y) E(y) M(y) / Σ_y K_{x,c}(y) M(y): the receiving
// texel's own profile K_x (its shape), normalised within the skin M so that light neither leaves
// the skin nor darkens its rim, with the albedo A split between where light enters and where it
// leaves (the epidermis is crossed twice; "pre- and post-scatter texturing", d'Eon & Luebke,
// GPU Gems 3 ch. 14): pigment edges soften with the diffusion length, and a uniform patch under
// uniform light returns its albedo exactly.
Image Renderer::scatterExact(const ProfileTable& table, Image albedo, const std::vector<float>& e,
                             const JobContext& span) {
  const int w = maps_.width, h = maps_.height, shells = table.shells();
  const std::size_t n = maps_.pixelCount();
  Image& out = albedo;  // in place: a texel's output needs only its own albedo and `entering`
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
      span.sub(0, 1, "scattering (exact)"), 1);
  result_.counters.gatherTaps += taps.load();
  result_.counters.effectBufferBytes += n * 3 * sizeof(float);  // `entering`
  return albedo;
}

// Each texel's own fitted sum of Gaussians (Jimenez et al. 2015, "Separable Subsurface
// Scattering", with per-texel weights): out_c = √A_c · Σ_j w_{c,j} B_j[√A_c E M] / B_j[M], the
// weights interpolated from the table at the texel's parameters.
Image Renderer::scatterGaussians(const ProfileTable& table, Image albedo,
                                 const std::vector<float>& e, const JobContext& span) {
  const int w = maps_.width, h = maps_.height;
  const auto& sigmas = table.options().gaussianSigmasMm;
  const std::size_t gs = sigmas.size();
  auto t = std::chrono::steady_clock::now();
  const std::vector<cv::Vec4f> em = enteringLightAndMask(albedo, e, mask_, span.sub(0, 0.1));
  const BlurLadder ladder = blurLadder(sigmas, geo_, mask_, em, result_.counters,
                                       span.sub(0.1, 0.3, "scattering (blurs)"));
  t = timed("scattering.reduced_blurs", t);
  // Written in place: a texel's output needs only its own albedo besides the blurred light.
  blendInBands(
      ladder, em, w, h,
      [&](int y, const RowLevels& levels) {
        thread_local std::vector<float> weights;
        weights.resize(3 * gs);
        for (int x = 0; x < w; ++x) {
          const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                                static_cast<std::size_t>(x);
          if (!skin(p)) continue;
          table.gaussianWeights(parametersAt(p), weights);
          auto level = [&](std::size_t i) {
            const cv::Vec4f v = levels.at(i, x);
            const float d = std::max(v[3], 1e-6f);
            return cv::Vec3f(v[0] / d, v[1] / d, v[2] / d);
          };
          double blurred[3] = {0, 0, 0};
          for (std::size_t j = 0; j < gs; ++j) {
            const auto [i, f] = ladder.position(j, sigmas[j], texelMm(p));
            cv::Vec3f value = level(i);
            if (f > 0) value = (1 - f) * value + f * level(i + 1);
            for (int c = 0; c < 3; ++c)
              blurred[c] += weights[static_cast<std::size_t>(c) * gs + j] * value[c];
          }
          for (int c = 0; c < 3; ++c)
            albedo.at(p, c) = static_cast<float>(leaving(albedo.at(p, c)) * blurred[c]);
        }
      },
      result_.counters, span.sub(0.3, 1, "scattering (blurs and blend)"));
  timed("scattering.bands", t);
  return albedo;
}

// The mean parameters over the skin (mean of the cube roots for Cm and Ch, the table's
// coordinates): the homogeneous method's one profile.
SkinParameters Renderer::meanParameters() const {
  double u = 0, b = 0, v = 0, c = 0;
  std::size_t count = 0;
  for (std::size_t p = 0; p < maps_.pixelCount(); ++p)
    if (skin(p)) {
      const SkinParameters q = parametersAt(p);
      u += std::cbrt(q.cm);
      b += q.betam;
      v += std::cbrt(q.ch);
      c += q.che;
      ++count;
    }
  if (count == 0) return model_.checkParameters({}, RangePolicy::Clamp);
  const double k = static_cast<double>(count);
  u /= k;
  v /= k;
  return {u * u * u, b / k, v * v * v, c / k};
}

// One profile for the whole map (the one-node table at the mean parameters), as its fitted sum
// of Gaussians on the same separable blurs, normalised by the whole kernel within the skin:
// out_c = √A_c · Σ_j w_{c,j} B_j[√A_c E M] / Σ_j w_{c,j} B_j[M].
Image Renderer::scatterHomogeneous(const ProfileTable& table, Image albedo,
                                   const std::vector<float>& e, const JobContext& span) {
  const int w = maps_.width, h = maps_.height;
  const auto& sigmas = table.options().gaussianSigmasMm;
  const std::size_t gs = sigmas.size();
  std::vector<float> weights(3 * gs);
  table.gaussianWeights(table.parametersAt(0), weights);
  auto t = std::chrono::steady_clock::now();
  const std::vector<cv::Vec4f> em = enteringLightAndMask(albedo, e, mask_, span.sub(0, 0.1));
  const BlurLadder ladder = blurLadder(sigmas, geo_, mask_, em, result_.counters,
                                       span.sub(0.1, 0.3, "scattering (blurs)"));
  t = timed("scattering.reduced_blurs", t);
  blendInBands(
      ladder, em, w, h,
      [&](int y, const RowLevels& levels) {
        for (int x = 0; x < w; ++x) {
          const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                                static_cast<std::size_t>(x);
          if (!skin(p)) continue;
          double num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
          for (std::size_t j = 0; j < gs; ++j) {
            const auto [i, f] = ladder.position(j, sigmas[j], texelMm(p));
            cv::Vec4f v = levels.at(i, x);
            if (f > 0) v = (1 - f) * v + f * levels.at(i + 1, x);
            for (int c = 0; c < 3; ++c) {
              const double wt = weights[static_cast<std::size_t>(c) * gs + j];
              num[c] += wt * v[c];
              den[c] += wt * v[3];
            }
          }
          for (int c = 0; c < 3; ++c)
            albedo.at(p, c) = den[c] > 1e-9
                                  ? static_cast<float>(leaving(albedo.at(p, c)) * num[c] / den[c])
                                  : albedo.at(p, c) * e[p];
        }
      },
      result_.counters, span.sub(0.3, 1, "scattering (blurs and blend)"));
  timed("scattering.bands", t);
  return albedo;
}

}  // namespace skin::render_detail

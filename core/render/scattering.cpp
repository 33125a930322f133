// Subsurface scattering in texture space (paper §7.1, docs/rendering.md "Scattering methods"):
// the exact per-texel gather, the blended Gaussian blurs, and the homogeneous shortcut.
#include <algorithm>
#include <atomic>
#include <cmath>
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

}  // namespace

Image Renderer::scatter(const ProfileTable& table, const Image& albedo, const std::vector<float>& e,
                        const JobContext& span) {
  ran(RenderEffect::Subsurface);
  switch (o_.scattering) {
    case ScatteringMethod::Exact:
      return scatterExact(table, albedo, e, span);
    case ScatteringMethod::Gaussians:
      return scatterGaussians(table, albedo, e, span);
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
                             const std::vector<float>& e, const JobContext& span) {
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
      span.sub(0, 1, "scattering (exact)"), 1);
  result_.counters.gatherTaps += taps.load();
  result_.counters.effectBufferBytes += n * 3 * sizeof(float);
  return out;
}

Image Renderer::scatterGaussians(const ProfileTable& table, const Image& albedo,
                                 const std::vector<float>& e, const JobContext& span) {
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
      span.sub(0, 1, "scattering (blurs)"), 1);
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
      span.sub(0, 1, "scattering (blend)"));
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

}  // namespace skin::render_detail

#include "core/render/spectral_profiles.h"

#include <array>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>

#include "core/skin/diffusion.h"
#include "core/util/error.h"

namespace skin {

namespace {

// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n from the Chebyshev guesses).
template <int N>
struct GaussLegendre {
  std::array<double, N> x{}, w{};
  GaussLegendre() {
    for (int i = 0; i < N; ++i) {
      double z = std::cos(std::numbers::pi * (i + 0.75) / (N + 0.5)), dp = 1;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1, p1 = z;
        for (int k = 2; k <= N; ++k) {
          const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = N * (z * p1 - p0) / (z * z - 1);
        const double step = p1 / dp;
        z -= step;
        if (std::abs(step) < 1e-15) break;
      }
      x[static_cast<std::size_t>(i)] = z;
      w[static_cast<std::size_t>(i)] = 2 / ((1 - z * z) * dp * dp);
    }
  }
};

// ∫ J0 over [a, b] for b ≤ 25: J0 has at most four periods there, which 32 nodes integrate to
// round-off; short pieces need fewer.
double integralJ0Near(double a, double b) {
  static const GaussLegendre<32> g32;
  static const GaussLegendre<8> g8;
  const double half = (b - a) / 2, mid = (a + b) / 2;
  double sum = 0;
  if (b - a <= 2) {
    for (int i = 0; i < 8; ++i)
      sum += g8.w[static_cast<std::size_t>(i)] *
             besselJ0(mid + half * g8.x[static_cast<std::size_t>(i)]);
  } else {
    for (int i = 0; i < 32; ++i)
      sum += g32.w[static_cast<std::size_t>(i)] *
             besselJ0(mid + half * g32.x[static_cast<std::size_t>(i)]);
  }
  return sum * half;
}

// ∫ₓ^∞ J0 for x ≥ 25 by repeated integration by parts (J0 = J1' + J1/t, J1 = −J0'):
// −J1 + J0/x + J1/x² − 3 J0/x³ − 9 J1/x⁴ + 45 J0/x⁵ + 225 J1/x⁶ − …; the first omitted term is
// below 1575/25⁷ · 0.16 ≈ 4e-8.
double integralJ0Tail(double x) {
  const double j0 = std::cyl_bessel_j(0.0, x), j1 = std::cyl_bessel_j(1.0, x);
  const double u = 1 / x;
  return -j1 + u * (j0 + u * (j1 + u * (-3 * j0 + u * (-9 * j1 + u * (45 * j0 + u * 225 * j1)))));
}

// The kernel depends only on the frequencies and the edges: shared by every node and, for the
// last few (spacing, edges), by every build in the process (it costs tens of milliseconds, as
// much as a one-node table).
std::shared_ptr<const std::vector<double>> sharedKernel(double spacing, std::span<const double> q,
                                                        std::span<const double> edges) {
  struct Entry {
    double spacing;
    std::vector<double> edges;
    std::shared_ptr<const std::vector<double>> kernel;
  };
  static std::mutex mutex;
  static std::vector<Entry> entries;
  {
    std::lock_guard lock(mutex);
    for (const auto& e : entries)
      if (e.spacing == spacing &&
          std::equal(e.edges.begin(), e.edges.end(), edges.begin(), edges.end()))
        return e.kernel;
  }
  auto kernel = std::make_shared<const std::vector<double>>(hankelShellKernel(q, edges));
  std::lock_guard lock(mutex);
  entries.push_back({spacing, {edges.begin(), edges.end()}, kernel});
  if (entries.size() > 4) entries.erase(entries.begin());
  return kernel;
}

}  // namespace

double meanBesselJ0(double a, double b) {
  constexpr double kSplit = 25;
  if (!(b > a)) return besselJ0(a);
  double integral;
  if (b <= kSplit)
    integral = integralJ0Near(a, b);
  else if (a >= kSplit)
    integral = integralJ0Tail(a) - integralJ0Tail(b);
  else
    integral = integralJ0Near(a, kSplit) + integralJ0Tail(kSplit) - integralJ0Tail(b);
  return integral / (b - a);
}

std::vector<double> hankelFrequencies(double spacing) {
  if (!(spacing > 0) || spacing > 0.5)
    fail("the Hankel frequency spacing must be within (0, 0.5], got ", spacing);
  // Below the knee the transforms are flat to first order (even in q), so a uniform step that
  // matches the geometric one at the knee keeps the widest profiles' outer shells exact.
  std::vector<double> q;
  const int uniform = static_cast<int>(std::ceil(1 / spacing));
  for (int j = 0; j < uniform; ++j) q.push_back(kHankelKnee * j / uniform);
  for (double v = kHankelKnee; v < kMaxHankelFrequency * (1 + spacing); v *= 1 + spacing)
    q.push_back(v);
  return q;
}

// Per piece j (q_j to q_{j+1}) with the transform linear there, ∫ R̂ b J1(qb) dq =
// R̂_j (J0(x_j) − D_j) + R̂_{j+1} (D_j − J0(x_{j+1})), x = qb, D_j the mean of J0 over the
// piece (integration by parts, d/dq J0(qb) = −b J1(qb)); the J0 terms cancel between pieces.
std::vector<double> hankelShellKernel(std::span<const double> q, std::span<const double> edges) {
  const std::size_t f = q.size();
  if (f < 2) fail("the Hankel shell kernel needs at least two frequencies");
  std::vector<double> w(edges.size() * f, 0.0);
  std::vector<double> mean(f - 1);
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const double b = edges[k];
    for (std::size_t j = 0; j + 1 < f; ++j) mean[j] = meanBesselJ0(q[j] * b, q[j + 1] * b);
    double* row = &w[k * f];
    row[0] = besselJ0(q[0] * b) - mean[0];
    for (std::size_t j = 1; j + 1 < f; ++j) row[j] = mean[j - 1] - mean[j];
    row[f - 1] = mean[f - 2] - besselJ0(q[f - 1] * b);
  }
  return w;
}

SpectralProfiles SpectralProfiles::fromData(std::size_t nodes, std::size_t wavelengths,
                                            std::size_t shells, std::vector<double> energy,
                                            std::vector<double> albedo) {
  if (energy.size() != nodes * wavelengths * shells || albedo.size() != nodes * wavelengths)
    fail("spectral profiles: ", energy.size(), " energies and ", albedo.size(),
         " albedos do not fit ", nodes, " nodes × ", wavelengths, " wavelengths × ", shells,
         " shells");
  SpectralProfiles s;
  s.nodes_ = nodes;
  s.wavelengths_ = wavelengths;
  s.shells_ = shells;
  s.energy_ = std::move(energy);
  s.albedo_ = std::move(albedo);
  return s;
}

SpectralProfiles SpectralProfiles::build(const SkinModel& model, const LutAxes& axes,
                                         std::span<const double> edges, double spacing,
                                         const JobContext& ctx) {
  const auto start = std::chrono::steady_clock::now();
  if (edges.size() < 2 || edges[0] != 0) fail("spectral profiles need shell edges from 0");
  const std::vector<double> q = hankelFrequencies(spacing);
  const auto shared = sharedKernel(spacing, q, edges.subspan(1));
  const std::vector<double>& kernel = *shared;
  SpectralProfiles s;
  s.nodes_ = axes.entries();
  s.wavelengths_ = model.grid().size();
  s.shells_ = edges.size() - 1;
  s.frequencies_ = q.size();
  s.energy_.assign(s.nodes_ * s.wavelengths_ * s.shells_, 0.0);
  s.albedo_.assign(s.nodes_ * s.wavelengths_, 0.0);
  std::vector<std::size_t> evaluated(s.nodes_, 0);
  JobContext work = ctx;
  if (work.stage.empty()) work.stage = "spectral scattering profiles";
  const std::size_t f = q.size(), shells = s.shells_;
  parallelFor(
      s.nodes_,
      [&](std::size_t b, std::size_t e) {
        std::vector<double> transform(f), within(shells);
        for (std::size_t node = b; node < e; ++node) {
          const SkinParameters p = axes.parametersAt(node);
          model.reflectance(p,
                            std::span<double>(&s.albedo_[node * s.wavelengths_], s.wavelengths_));
          for (std::size_t i = 0; i < s.wavelengths_; ++i) {
            const std::size_t used = model.profileTransform(p, i, q, transform);
            evaluated[node] += used;
            for (std::size_t k = 0; k < shells; ++k) {
              const double* row = &kernel[k * f];
              double sum = 0;
              for (std::size_t j = 0; j < used; ++j) sum += row[j] * transform[j];
              within[k] = sum;
            }
            double* out = &s.energy_[(node * s.wavelengths_ + i) * shells];
            out[0] = within[0];
            for (std::size_t k = 1; k < shells; ++k) out[k] = within[k] - within[k - 1];
          }
        }
      },
      work, 1);
  for (std::size_t v : evaluated) s.transforms_ += v;
  s.buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

}  // namespace skin

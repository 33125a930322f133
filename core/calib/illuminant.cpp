#include "core/calib/illuminant.h"

#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/calib/calibration.h"
#include "core/color/cct.h"
#include "core/color/colorimetry.h"
#include "core/util/error.h"

namespace skin {
namespace {

using Mat3N = Eigen::Matrix<double, 3, Eigen::Dynamic>;

// Uniform clamped cubic B-splines: K functions over [0, N-1] sample positions; non-negative and a
// partition of unity, so non-negative coefficients give a non-negative spectrum.
Eigen::MatrixXd bsplineBasis(int N, int K) {
  const int degree = 3, segments = K - degree;
  std::vector<double> knots;
  for (int i = 0; i <= degree; ++i) knots.push_back(0);
  for (int i = 1; i < segments; ++i) knots.push_back(static_cast<double>(i) / segments);
  for (int i = 0; i <= degree; ++i) knots.push_back(1);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(N, K);
  for (int s = 0; s < N; ++s) {
    const double t = N == 1 ? 0 : static_cast<double>(s) / (N - 1);
    std::vector<double> basis(knots.size() - 1, 0.0);
    for (std::size_t i = 0; i + 1 < knots.size(); ++i)
      if ((t >= knots[i] && t < knots[i + 1]) ||
          (t == 1.0 && knots[i] < 1.0 && knots[i + 1] == 1.0))
        basis[i] = 1;
    for (int d = 1; d <= degree; ++d)
      for (std::size_t i = 0; i + d + 1 < knots.size(); ++i) {
        double v = 0;
        if (knots[i + d] > knots[i]) v += (t - knots[i]) / (knots[i + d] - knots[i]) * basis[i];
        if (knots[i + d + 1] > knots[i + 1])
          v += (knots[i + d + 1] - t) / (knots[i + d + 1] - knots[i + 1]) * basis[i + 1];
        basis[i] = v;
      }
    for (int k = 0; k < K; ++k) B(s, k) = basis[static_cast<std::size_t>(k)];
  }
  return B;
}

Eigen::MatrixXd secondDifferences(int K) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(std::max(0, K - 2), K);
  for (int i = 0; i + 2 < K; ++i) D.row(i).segment(i, 3) << 1, -2, 1;
  return D;
}

// The chart's linear map: for Luther, G_n = CMF ∘ R_n per patch (camera value = M G_n S); for a
// known camera, the stacked 72 × N matrix A (camera value = gain · A S).
struct ChartModel {
  bool luther = true;
  std::vector<Mat3N> G;  // luther
  Eigen::MatrixXd A;     // known camera
  Eigen::VectorXd y;     // 72 decoded values, white's peak = 1
  Eigen::Matrix<double, 3, 24> Y;

  Mat3 fitM(const Eigen::VectorXd& S, Eigen::Matrix<double, 3, 24>* Z = nullptr) const {
    Eigen::Matrix<double, 3, 24> z;
    for (int n = 0; n < 24; ++n) z.col(n) = G[static_cast<std::size_t>(n)] * S;
    if (Z) *Z = z;
    // M zᵀ... solved as zᵀ Mᵀ = Yᵀ by QR (not the normal equations: a spiky candidate makes z
    // nearly rank-deficient); rank below 3 means no colorimetric camera explains the chart.
    Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 24, 3>> qr(z.transpose());
    qr.setThreshold(1e-10);
    if (qr.rank() < 3) return Mat3::Zero();
    return qr.solve(Y.transpose()).transpose();
  }
  // Squared residual of the best M (or gain) for S.
  double residual(const Eigen::VectorXd& S) const {
    if (luther) {
      Eigen::Matrix<double, 3, 24> z;
      const Mat3 M = fitM(S, &z);
      return (Y - M * z).squaredNorm();
    }
    const Eigen::VectorXd p = A * S;
    const double pp = p.squaredNorm();
    if (!(pp > 0)) return y.squaredNorm();
    return (y - (p.dot(y) / pp) * p).squaredNorm();
  }
  // The stacked 72 × N map for a given M (luther) or the camera's own.
  Eigen::MatrixXd linearMap(const Mat3& M) const {
    if (!luther) return A;
    Eigen::MatrixXd out(72, G.front().cols());
    for (int n = 0; n < 24; ++n) out.middleRows(3 * n, 3) = M * G[static_cast<std::size_t>(n)];
    return out;
  }
};

double roughness(const Eigen::VectorXd& s) {
  if (s.size() < 3) return 0;
  const Eigen::VectorXd d = s.tail(s.size() - 1) - s.head(s.size() - 1);
  const double mean = d.mean();
  return std::sqrt((d.array() - mean).square().mean());
}

// Decodes the patches to linear, scaled so the white patch's peak is 1; refuses values far below
// the black level and counts those within the noise; and (Luther) refuses a chart whose
// channels do not vary independently, with its condition number.
void decodePatches(const std::vector<Vec3>& rgb, const IlluminantOptions& o,
                   Eigen::Matrix<double, 3, 24>& Y, IlluminantResult& out) {
  for (int n = 0; n < 24; ++n)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(rgb[static_cast<std::size_t>(n)][c]))
        fail("illuminant recovery: patch ", n + 1, " is not finite");
  const double whiteRaw = (rgb[18] - Vec3::Constant(o.blackLevel)).maxCoeff();
  if (!(whiteRaw > 0)) fail("illuminant recovery: the white patch (19) holds no signal");
  const char* channel[3] = {"R", "G", "B"};
  for (int n = 0; n < 24; ++n)
    for (int c = 0; c < 3; ++c) {
      const double v = rgb[static_cast<std::size_t>(n)][c] - o.blackLevel;
      if (v < -kNegativeNoise * whiteRaw)
        fail("illuminant recovery: patch ", n + 1, " ", channel[c], " = ", v,
             " after the black level ", o.blackLevel, ", more than noise (", kNegativeNoise * 100,
             " % of the white patch's ", whiteRaw, ") below zero: check the black level");
      if (v < 0) ++out.negativeValuesClamped;
      Y(c, n) = std::pow(std::max(0.0, v), 1.0 / o.gamma[c]);
    }
  Y /= Y.col(18).maxCoeff();
  if (out.negativeValuesClamped > 0)
    out.warnings.push_back(concat(out.negativeValuesClamped,
                                  out.negativeValuesClamped == 1 ? " patch value" : " patch values",
                                  " below the black level ", o.blackLevel,
                                  " (within the noise), taken as 0"));
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix<double, 3, 24>>(Y).singularValues();
  out.patchSingularValues = {sv[0], sv[1], sv[2]};
  const double condition = sv[2] > 0 ? sv[0] / sv[2] : std::numeric_limits<double>::infinity();
  if (o.camera == "luther" && !(condition <= kMaxPatchCondition))
    fail(
        "illuminant recovery: the chart's colours do not determine a colorimetric camera: the "
        "condition number of its 24 patch values is ",
        // Beyond 1e12 the third value is rounding noise: its digits mean nothing.
        condition > 1e12 ? std::string("over 1e12 (rank below 3)") : concat(condition),
        " (at most ", kMaxPatchCondition,
        "), the three channels do not vary independently (a grey or single-colour chart?)");
}

}  // namespace

nlohmann::json IlluminantResult::toJson() const {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    m.push_back({lutherMatrix(r, 0), lutherMatrix(r, 1), lutherMatrix(r, 2)});
  return {{"method", method},
          {"camera", camera},
          {"grid", spectrum.grid.toString()},
          {"spectrum", spectrum.values},
          {"luther_matrix", camera == "luther" ? m : nlohmann::json(nullptr)},
          {"rms_residual", rmsResidual},
          {"singular_values", singularValues},
          {"determinable_at_1_percent", determinableAt1Percent},
          {"evaluations", evaluations},
          {"patch_singular_values", patchSingularValues},
          {"negative_values_clamped", negativeValuesClamped},
          {"warnings", warnings}};
}

void IlluminantOptions::check() const {
  if (method != "basis" && method != "ga")
    fail("illuminant recovery: method '", method, "' is not basis or ga");
  if (camera.empty()) fail("illuminant recovery: the camera is empty (luther, a name or a file)");
  grid.validate();
  const int N = static_cast<int>(grid.size());
  if (method == "basis" && (basisSize < 4 || basisSize > N))
    fail("illuminant recovery: the basis size (basisSize) must be 4..", N, ", got ", basisSize);
  if (method == "basis" && alternations < 1)
    fail("illuminant recovery: alternations = ", alternations, ": expected at least 1");
  if (method == "ga" && (population < 8 || generations < 1))
    fail("illuminant recovery: the GA needs a population of at least 8 and one generation, got ",
         "population = ", population, ", generations = ", generations);
  for (int c = 0; c < 3; ++c)
    if (!(gamma[c] > 0) || !std::isfinite(gamma[c]))
      fail("illuminant recovery: the response gamma must be finite and positive, got ", gamma[c]);
  if (!std::isfinite(blackLevel))
    fail("illuminant recovery: blackLevel = ", blackLevel, ": expected a finite level");
  if (!(smoothness >= 0) || !std::isfinite(smoothness))
    fail("illuminant recovery: smoothness must be finite and >= 0, got ", smoothness);
  if (!(roughnessScale > 0) || !std::isfinite(roughnessScale))
    fail("illuminant recovery: the roughness scale (roughnessScale) must be > 0, got ",
         roughnessScale);
}

namespace {

// "basis": the spectrum in the cubic B-spline basis with a second-difference penalty, by
// alternating least squares (M in closed form, the coefficients by exact NNLS), from several
// starts when the camera is Luther's.
Eigen::VectorXd recoverByBasis(const ChartModel& model, const IlluminantOptions& o, int N,
                               const JobContext& ctx, IlluminantResult& out) {
  const Eigen::MatrixXd B = bsplineBasis(N, o.basisSize);
  const Eigen::MatrixXd D = secondDifferences(o.basisSize);
  auto solveSpectrum = [&](const Eigen::MatrixXd& map, double* objective) {
    const Eigen::MatrixXd AB = map * B;
    const double lambda = o.smoothness * AB.squaredNorm() / std::max(D.squaredNorm(), 1e-300);
    Eigen::MatrixXd stacked(AB.rows() + D.rows(), o.basisSize);
    stacked << AB, std::sqrt(lambda) * D;
    Eigen::VectorXd target = Eigen::VectorXd::Zero(stacked.rows());
    target.head(72) = model.y;
    const Eigen::VectorXd c = lawsonHansonNnls(stacked, target);
    if (objective) *objective = (stacked * c - target).squaredNorm();
    return c;
  };
  // With a Luther camera the problem is bilinear (M and S) and alternation can stall in the
  // valley of (M, S) pairs that explain the chart alike, so it starts from several lights
  // (equal energy and blackbodies from 2500 K to 10000 K) and keeps the lowest objective.
  std::vector<Eigen::VectorXd> starts;
  starts.push_back(Eigen::VectorXd::Ones(N));
  if (model.luther)
    for (double kelvin : {2500.0, 4000.0, 6500.0, 10000.0}) {
      Eigen::VectorXd p(N);
      for (int i = 0; i < N; ++i)
        p[i] = planckRadiance(o.grid.at(static_cast<std::size_t>(i)), kelvin);
      starts.push_back(p / p.maxCoeff());
    }
  const int rounds = model.luther ? o.alternations : 1;
  double bestObjective = 1e300;
  Eigen::VectorXd bestC;
  for (std::size_t st = 0; st < starts.size(); ++st) {
    // Coefficients that reproduce the start spectrum (B has full column rank).
    Eigen::VectorXd c = lawsonHansonNnls(B, starts[st]);
    double objective = 1e300;
    for (int it = 0; it < rounds; ++it) {
      if (ctx.cancelled()) throw Cancelled();
      const Mat3 M = model.luther ? model.fitM(B * c) : Mat3::Identity();
      const Eigen::VectorXd next = solveSpectrum(model.linearMap(M), &objective);
      const double top = (B * next).maxCoeff();
      if (!(top > 0)) break;
      const Eigen::VectorXd scaled = next / top;
      const double change = (scaled - c).norm() / std::max(c.norm(), 1e-300);
      c = scaled;
      ++out.evaluations;
      if (change < 1e-10) break;
    }
    // Objective for the peak-1 spectrum (the data term is invariant to the scale M absorbs).
    if (objective < bestObjective && (B * c).maxCoeff() > 0) {
      const Mat3 M = model.luther ? model.fitM(B * c) : Mat3::Identity();
      solveSpectrum(model.linearMap(M), &objective);
      if (objective < bestObjective) {
        bestObjective = objective;
        bestC = c;
      }
    }
    ctx.report(static_cast<double>(st + 1) / static_cast<double>(starts.size()));
  }
  if (bestC.size() == 0)
    fail("illuminant recovery: the fit found no light that explains the chart");
  return B * bestC;
}

// "ga": the paper's genetic algorithm (Appendix C) over the spectrum's samples.
Eigen::VectorXd recoverByGa(const ChartModel& model, const IlluminantOptions& o, int N,
                            const JobContext& ctx, IlluminantResult& out) {
  // Genetic algorithm (Appendix C): real-coded genomes of the samples in [0, 1]; tournament
  // selection, blend or two-point crossover, per-gene and smooth-bump mutation, elitism.
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 1);
  const int P = o.population;
  std::vector<Eigen::VectorXd> pop(static_cast<std::size_t>(P), Eigen::VectorXd(N));
  for (auto& g : pop)
    for (int i = 0; i < N; ++i) g[i] = u01(rng);
  std::vector<double> fitness(static_cast<std::size_t>(P));
  auto evaluate = [&](std::vector<Eigen::VectorXd>& genomes, std::vector<double>& f) {
    JobContext inner;
    inner.cancel = ctx.cancel;
    inner.threads = ctx.threads;
    parallelFor(
        genomes.size(),
        [&](std::size_t begin, std::size_t end) {
          for (std::size_t i = begin; i < end; ++i) {
            const double top = genomes[i].maxCoeff();
            if (!(top > 0)) {
              f[i] = 1e300;
              continue;
            }
            const Eigen::VectorXd s = genomes[i] / top;
            f[i] = model.residual(s) * (1 + roughness(s) / o.roughnessScale);  // Eq. 10, 11
          }
        },
        inner, 16);
    out.evaluations += genomes.size();
  };
  evaluate(pop, fitness);
  const double width = std::max(1.0, 20.0 / o.grid.step);
  for (int gen = 0; gen < o.generations; ++gen) {
    if (ctx.cancelled()) throw Cancelled();
    std::vector<int> order(static_cast<std::size_t>(P));
    for (int i = 0; i < P; ++i) order[static_cast<std::size_t>(i)] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      return fitness[static_cast<std::size_t>(a)] < fitness[static_cast<std::size_t>(b)];
    });
    auto pick = [&]() {
      int best = static_cast<int>(u01(rng) * P) % P;
      for (int t = 0; t < 2; ++t) {
        const int c = static_cast<int>(u01(rng) * P) % P;
        if (fitness[static_cast<std::size_t>(c)] < fitness[static_cast<std::size_t>(best)])
          best = c;
      }
      return best;
    };
    const int elite = std::max(2, P / 40);
    std::vector<Eigen::VectorXd> next;
    for (int e = 0; e < elite; ++e)
      next.push_back(pop[static_cast<std::size_t>(order[static_cast<std::size_t>(e)])]);
    const double sigma = 0.15 * std::pow(0.02, static_cast<double>(gen) / o.generations);
    while (static_cast<int>(next.size()) < P) {
      const Eigen::VectorXd& a = pop[static_cast<std::size_t>(pick())];
      const Eigen::VectorXd& b = pop[static_cast<std::size_t>(pick())];
      Eigen::VectorXd child(N);
      if (u01(rng) < 0.5) {
        const double w = -0.25 + 1.5 * u01(rng);
        child = w * a + (1 - w) * b;
      } else {
        int lo = static_cast<int>(u01(rng) * N) % N, hi = static_cast<int>(u01(rng) * N) % N;
        if (lo > hi) std::swap(lo, hi);
        child = a;
        child.segment(lo, hi - lo + 1) = b.segment(lo, hi - lo + 1);
      }
      for (int i = 0; i < N; ++i)
        if (u01(rng) < 2.0 / N) child[i] += sigma * gauss(rng);
      if (u01(rng) < 0.5) {  // a smooth bump: moves a whole band, as a peak would move
        const double centre = u01(rng) * (N - 1), w = width * (0.5 + 2 * u01(rng));
        const double amp = 2 * sigma * gauss(rng);
        for (int i = 0; i < N; ++i)
          child[i] += amp * std::exp(-0.5 * std::pow((i - centre) / w, 2));
      }
      next.push_back(child.cwiseMax(0.0).cwiseMin(1.0));
    }
    pop = std::move(next);
    evaluate(pop, fitness);
    ctx.report(static_cast<double>(gen + 1) / o.generations);
  }
  const auto best = std::min_element(fitness.begin(), fitness.end()) - fitness.begin();
  return pop[static_cast<std::size_t>(best)] / pop[static_cast<std::size_t>(best)].maxCoeff();
}

}  // namespace

IlluminantResult recoverIlluminant(const std::vector<Vec3>& rgb, const IlluminantOptions& o,
                                   const JobContext& ctx) {
  if (rgb.size() != 24) fail("illuminant recovery needs 24 chart patches, got ", rgb.size());
  o.check();
  const int N = static_cast<int>(o.grid.size());
  const Eigen::MatrixXd R = chartReflectances(o.grid);
  ChartModel model;
  model.luther = o.camera == "luther";
  Eigen::Matrix<double, 3, Eigen::Dynamic> C;
  if (model.luther) {
    const auto cmf = colourMatching(o.grid);
    for (int n = 0; n < 24; ++n) model.G.push_back(cmf * R.row(n).asDiagonal());
  } else {
    C = cameraSensitivities(CameraModel::load(o.camera, o.grid));
    model.A.resize(72, N);
    for (int n = 0; n < 24; ++n) model.A.middleRows(3 * n, 3) = C * R.row(n).asDiagonal();
  }
  IlluminantResult out;
  decodePatches(rgb, o, model.Y, out);
  model.y = Eigen::Map<const Eigen::VectorXd>(model.Y.data(), 72);

  out.method = o.method;
  out.camera = o.camera;
  Eigen::VectorXd S = o.method == "basis" ? recoverByBasis(model, o, N, ctx, out)
                                          : recoverByGa(model, o, N, ctx, out);
  S /= S.maxCoeff();
  out.spectrum = {"recovered (" + o.method + ")", o.grid,
                  std::vector<double>(S.data(), S.data() + S.size())};
  if (model.luther) out.lutherMatrix = model.fitM(S);
  out.rmsResidual = std::sqrt(model.residual(S) / 72.0);
  const Eigen::MatrixXd map = model.linearMap(out.lutherMatrix);
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(map).singularValues();
  for (Eigen::Index i = 0; i < sv.size(); ++i) {
    out.singularValues.push_back(sv[i] / sv[0]);
    if (sv[i] / sv[0] > 0.01) ++out.determinableAt1Percent;
  }
  return out;
}

IlluminantScore scoreIlluminant(const Spectrum& recovered, const Spectrum& truth) {
  const WavelengthGrid& g = recovered.grid;
  const std::vector<double> t =
      resampleLinear(truth.grid.wavelengths(), truth.values, g, OutsideRange::Zero, truth.name);
  const Observer obs = loadObserver("2", g);
  Spectrum tr{truth.name, g, t};
  const double yr = emitterXyz(obs, recovered)[1], yt = emitterXyz(obs, tr)[1];
  if (!(yr > 0) || !(yt > 0)) fail("illuminant score: a spectrum has no luminance");
  for (double& v : tr.values) v *= yr / yt;
  IlluminantScore s;
  double sq = 0, top = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    sq += std::pow(recovered.values[i] - tr.values[i], 2);
    top = std::max(top, tr.values[i]);
  }
  s.spectralRmse = std::sqrt(sq / static_cast<double>(g.size())) / top;
  const Vec3 a = emitterXyz(obs, recovered), b = emitterXyz(obs, tr);
  s.chromaticityError =
      std::hypot(a[0] / a.sum() - b[0] / b.sum(), a[1] / a.sum() - b[1] / b.sum());
  const Colorimeter cr(obs, recovered), ct(obs, tr);
  const Eigen::MatrixXd R = chartReflectances(g);
  for (int n = 0; n < 24; ++n) {
    std::vector<double> r(R.cols());
    for (Eigen::Index i = 0; i < R.cols(); ++i) r[static_cast<std::size_t>(i)] = R(n, i);
    const double d = deltaE2000(xyzToLab(cr.xyz(r), cr.white()), xyzToLab(ct.xyz(r), ct.white()));
    s.meanDeltaE00 += d / 24;
    s.maxDeltaE00 = std::max(s.maxDeltaE00, d);
  }
  return s;
}

std::vector<Vec3> renderChartPatches(const Spectrum& light,
                                     const Eigen::Matrix<double, 3, Eigen::Dynamic>& css,
                                     const Vec3& gamma, double noise, std::uint64_t seed) {
  if (css.cols() != static_cast<Eigen::Index>(light.values.size()))
    fail("chart patches: the camera has ", css.cols(), " samples, the light ", light.values.size());
  const Eigen::MatrixXd R = chartReflectances(light.grid);
  const Eigen::Map<const Eigen::VectorXd> S(light.values.data(),
                                            static_cast<Eigen::Index>(light.values.size()));
  std::vector<Vec3> lin(24);
  for (int n = 0; n < 24; ++n)
    lin[static_cast<std::size_t>(n)] = css * S.cwiseProduct(R.row(n).transpose());
  const double scale = 0.8 / std::max(lin[18].maxCoeff(), 1e-300);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::vector<Vec3> out(24);
  for (int n = 0; n < 24; ++n)
    for (int c = 0; c < 3; ++c)
      out[static_cast<std::size_t>(n)][c] = std::pow(
          std::clamp(scale * lin[static_cast<std::size_t>(n)][c] + noise * gauss(rng), 0.0, 1.0),
          gamma[c]);
  return out;
}

}  // namespace skin

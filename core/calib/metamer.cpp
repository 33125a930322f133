#include "core/calib/metamer.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/calib/calibration.h"
#include "core/color/cct.h"
#include "core/color/colorimetry.h"
#include "core/util/error.h"

namespace skin {

nlohmann::json MetamerResult::toJson() const {
  return {{"leds", leds},
          {"weights", weights},
          {"drive", drive},
          {"delta_e00", {{"mean", meanDeltaE00}, {"max", maxDeltaE00}, {"patches", deltaE00}}},
          {"camera_rms", cameraRms},
          {"camera_term", cameraTerm},
          {"perceptual_term", perceptualTerm},
          {"objective", objective},
          {"cct_kelvin", cctKelvin},
          {"duv", duv},
          {"converged", converged},
          {"multistart",
           {{"starts", starts},
            {"agreeing", startsAgreeing},
            {"weight_spread", weightSpread},
            {"worst_excess", worstStartExcess}}},
          {"blue_mix",
           {{"delta", recommendedDelta},
            {"blue_drive", recommendedBlueDrive},
            {"blue_weight", recommendedBlueWeight},
            {"white_peak", mixWhitePeak}}},
          {"warnings", warnings}};
}

void MetamerOptions::check() const {
  if (leds.empty()) fail("metamer: no LEDs to mix");
  for (std::size_t i = 0; i < leds.size(); ++i)
    for (std::size_t j = i + 1; j < leds.size(); ++j)
      if (leds[i] == leds[j])
        fail("metamer: LED '", leds[i], "' is listed twice; the fit cannot split a weight ",
             "between two copies of one LED");
  auto weight = [](double w, const char* name) {
    if (!(w >= 0 && w <= kMaxWeight))
      fail("metamer: weight ", name, " = ", w, ": expected 0 to ", kMaxWeight,
           " (only the ratio of the weights matters)");
  };
  weight(cameraWeight, "w_c");
  weight(perceptualWeight, "w_h");
  if (!(cameraWeight + perceptualWeight > 0))
    fail("metamer: the weights w_c, w_h must be >= 0 and not both 0, got ", cameraWeight, ", ",
         perceptualWeight);
  if (starts < 0 || starts > kMaxStarts)
    fail("metamer: starts = ", starts, ": expected 0 to ", kMaxStarts);
  if (!(whiteLevel > 0 && whiteLevel <= 1))
    fail("metamer: white level = ", whiteLevel, ": expected a level in (0, 1]");
  if (!(headroom > 0 && headroom <= 1))
    fail("metamer: headroom = ", headroom, ": expected a level in (0, 1]");
}

namespace {

// The fit's fixed data (Eq. 4-6): the chart under true D65 through the camera and the observer,
// and every patch under each LED.
struct MetamerProblem {
  WavelengthGrid grid;
  Eigen::Matrix<double, 3, Eigen::Dynamic> C, cmf;  // camera sensitivities, CIE 1931 2°
  Eigen::MatrixXd R;                                // 24 chart reflectances
  Eigen::Index n = 0;                               // wavelengths
  int K = 0;                                        // LEDs
  Vec3 gamma;                                       // the camera's response
  Eigen::VectorXd D;            // true D65, the camera's perfect-white green = 1
  double k = 0;                 // XYZ scale: the perfect white under D65 has Y = 100
  Vec3 white;                   // its XYZ
  Eigen::MatrixXd targetDg;     // 24 × 3 recorded camera values under D65
  std::vector<Vec3> targetLab;  // 24 CIELAB under D65
  Eigen::MatrixXd P, X, S;      // per LED: linear camera values (72), XYZ (72), spectrum (n)
  double wc = 0, wh = 0;        // square roots of the weights (wh per patch)

  std::vector<double> deltaEs(const Eigen::VectorXd& a) const {
    std::vector<double> out(24);
    const Eigen::VectorXd xyz = X * a;
    for (int j = 0; j < 24; ++j)
      out[static_cast<std::size_t>(j)] = deltaE2000(targetLab[static_cast<std::size_t>(j)],
                                                    xyzToLab(xyz.segment<3>(3 * j), white));
    return out;
  }
  Eigen::VectorXd residuals(const Eigen::VectorXd& a) const {
    Eigen::VectorXd r(96);
    const Eigen::VectorXd lin = P * a;
    for (int i = 0; i < 72; ++i)
      r[i] = wc * (targetDg(i / 3, i % 3) - std::pow(std::max(0.0, lin[i]), gamma[i % 3]));
    const auto de = deltaEs(a);
    for (int j = 0; j < 24; ++j) r[72 + j] = wh * de[static_cast<std::size_t>(j)];
    return r;
  }
};

// The mixed LEDs must exist, and have intensities on one reference either all or none: drive
// levels divide by α.
void requireLeds(const RigProfile& rig, const MetamerOptions& o) {
  int calibrated = 0;
  for (const auto& led : o.leds) {
    if (!rig.leds.count(led)) fail("metamer: the rig has no LED named '", led, "'");
    calibrated += static_cast<int>(rig.ledIntensities.count(led));
  }
  if (calibrated != 0 && calibrated != static_cast<int>(o.leds.size()))
    fail("metamer: the rig profile has LED intensities for only ", calibrated, " of the ",
         o.leds.size(), " LEDs to mix; calibrate the response with all of them");
}

MetamerProblem metamerProblem(const RigProfile& rig, const MetamerOptions& o) {
  MetamerProblem m;
  const WavelengthGrid& grid = m.grid;
  m.C = cameraSensitivities(CameraModel::load(rig.camera, grid));
  m.cmf = colourMatching(grid);
  m.R = chartReflectances(grid);
  m.n = static_cast<Eigen::Index>(grid.size());
  m.K = static_cast<int>(o.leds.size());
  m.gamma = rig.gamma;
  const auto& C = m.C;
  const auto& cmf = m.cmf;
  const Eigen::MatrixXd& R = m.R;
  const Eigen::Index n = m.n;
  const int K = m.K;

  // True D65, scaled so that the camera's perfect-white green is 1.
  const Spectrum d65s = loadIlluminant("D65", grid);
  m.D = Eigen::Map<const Eigen::VectorXd>(d65s.values.data(), n);
  m.D /= C.row(1).dot(m.D);
  const Eigen::VectorXd& D = m.D;
  m.k = 100.0 / cmf.row(1).dot(D);
  m.white = m.k * cmf * D;
  m.targetDg.resize(24, 3);
  m.targetLab.resize(24);
  for (int j = 0; j < 24; ++j) {
    const Eigen::VectorXd lit = D.cwiseProduct(R.row(j).transpose());
    for (int c = 0; c < 3; ++c) m.targetDg(j, c) = std::pow(C.row(c).dot(lit), rig.gamma[c]);
    m.targetLab[static_cast<std::size_t>(j)] = xyzToLab(m.k * cmf * lit, m.white);
  }
  // Per LED: linear camera values P (72) and XYZ (72) of every patch.
  m.P.resize(72, K);
  m.X.resize(72, K);
  m.S.resize(n, K);
  for (int q = 0; q < K; ++q) {
    const Spectrum led = rig.ledSpectrum(o.leds[static_cast<std::size_t>(q)], grid);
    m.S.col(q) = Eigen::Map<const Eigen::VectorXd>(led.values.data(), n);
    for (int j = 0; j < 24; ++j) {
      const Eigen::VectorXd lit = m.S.col(q).cwiseProduct(R.row(j).transpose());
      for (int c = 0; c < 3; ++c) {
        m.P(3 * j + c, q) = C.row(c).dot(lit);
        m.X(3 * j + c, q) = m.k * cmf.row(c).dot(lit);
      }
    }
  }
  if (m.P.colwise().sum().maxCoeff() <= 0) fail("metamer: the camera sees none of the LEDs");
  m.wc = std::sqrt(o.cameraWeight);
  m.wh = std::sqrt(o.perceptualWeight / 24.0);
  return m;
}

// Linearised start (docs/calibration.md, "The D65 metamer"): camera rows in linear units and XYZ
// rows standing in for Lab, solved exactly over every LED subset.
Eigen::VectorXd linearStart(const MetamerProblem& m) {
  const int K = m.K;
  Eigen::MatrixXd A(144, K);
  Eigen::VectorXd b(144);
  A.topRows(72) = std::max(m.wc, 1e-3) * m.P;
  A.bottomRows(72) = std::max(m.wh, 1e-3) * m.X;
  for (int i = 0; i < 72; ++i) {
    b[i] = std::max(m.wc, 1e-3) * std::pow(m.targetDg(i / 3, i % 3), 1.0 / m.gamma[i % 3]);
    b[72 + i] = std::max(m.wh, 1e-3) * m.k *
                m.cmf.row(i % 3).dot(m.D.cwiseProduct(m.R.row(i / 3).transpose()));
  }
  const std::vector<double> nnls = nonNegativeLeastSquares(A, b);
  Eigen::VectorXd start = Eigen::Map<const Eigen::VectorXd>(nnls.data(), K);
  if (start.sum() <= 0)  // nothing fits linearly: equal amplitudes with patch 19's green at ~1
    start.setConstant(1.0 / std::max(m.P.row(3 * 18 + 1).sum(), 1e-300));
  return start;
}

// Bounded LM from the linear start, then Dirichlet starts with the same total amplitude
// (docs/calibration.md, "The D65 metamer"); the best run, and how well the restarts agree with
// it into `out`.
LmResult multiStart(const MetamerProblem& m, const Eigen::VectorXd& start, const MetamerOptions& o,
                    MetamerResult& out) {
  const int K = m.K;
  const auto residuals = [&m](const Eigen::VectorXd& a) { return m.residuals(a); };
  const Eigen::VectorXd lower = Eigen::VectorXd::Zero(K);
  LmResult best = boundedLevenbergMarquardt(residuals, start, lower);
  std::mt19937_64 rng(o.seed);
  std::gamma_distribution<double> gammaDist(1.0, 1.0);
  std::vector<LmResult> runs;
  for (int s = 0; s < o.starts; ++s) {
    Eigen::VectorXd x(K);
    for (int q = 0; q < K; ++q) x[q] = gammaDist(rng);
    x *= start.sum() / x.sum();
    runs.push_back(boundedLevenbergMarquardt(residuals, x, lower));
    if (runs.back().cost < best.cost) best = runs.back();
  }
  out.starts = o.starts;
  const double scale = std::max(best.x.maxCoeff(), 1e-300);
  for (const auto& run : runs) {
    const double spread = (run.x - best.x).cwiseAbs().maxCoeff() / scale;
    if (run.cost <= best.cost * (1 + 1e-6) + 1e-15 || spread < 1e-4) ++out.startsAgreeing;
    if (run.cost <= best.cost * (1 + 1e-3) + 1e-12)
      out.weightSpread = std::max(out.weightSpread, spread);
    out.worstStartExcess =
        std::max(out.worstStartExcess, run.cost / std::max(best.cost, 1e-300) - 1);
  }
  return best;
}

// Proportional spectra: any split of their total weight gives the same light.
void warnProportionalLeds(const MetamerProblem& m, const MetamerOptions& o, MetamerResult& out) {
  for (int q = 0; q < m.K; ++q)
    for (int r = q + 1; r < m.K; ++r) {
      const double norms = m.S.col(q).norm() * m.S.col(r).norm();
      if (norms > 0 && m.S.col(q).dot(m.S.col(r)) >= (1 - 1e-9) * norms)
        out.warnings.push_back(concat("LEDs ", o.leds[static_cast<std::size_t>(q)], " and ",
                                      o.leds[static_cast<std::size_t>(r)],
                                      " have proportional spectra: the fit cannot tell them ",
                                      "apart, so their split of the weight is arbitrary"));
    }
}

// Weights, drive levels (highest 1), the mix's spectrum, its ΔE00 and camera terms and its CCT;
// returns the highest drive before normalisation.
double describeMix(const MetamerProblem& m, const RigProfile& rig, const MetamerOptions& o,
                   const Eigen::VectorXd& a, MetamerResult& out) {
  double maxDrive = 0;
  for (int q = 0; q < m.K; ++q) {
    const std::string& led = o.leds[static_cast<std::size_t>(q)];
    out.weights[led] = a[q];
    const auto it = rig.ledIntensities.find(led);
    out.drive[led] = a[q] / (it == rig.ledIntensities.end() ? 1.0 : it->second);
    maxDrive = std::max(maxDrive, out.drive[led]);
  }
  for (auto& [led, d] : out.drive) d = maxDrive > 0 ? d / maxDrive : 0;
  out.spectrum = {"D65 metamer", m.grid, std::vector<double>(static_cast<std::size_t>(m.n))};
  const Eigen::VectorXd spd = m.S * a;
  for (Eigen::Index i = 0; i < m.n; ++i) out.spectrum.values[static_cast<std::size_t>(i)] = spd[i];
  out.deltaE00 = m.deltaEs(a);
  out.meanDeltaE00 = 0;
  for (double d : out.deltaE00) {
    out.meanDeltaE00 += d / 24.0;
    out.maxDeltaE00 = std::max(out.maxDeltaE00, d);
  }
  const Eigen::VectorXd lin = m.P * a;
  double camSq = 0;
  for (int i = 0; i < 72; ++i)
    camSq +=
        std::pow(m.targetDg(i / 3, i % 3) - std::pow(std::max(0.0, lin[i]), rig.gamma[i % 3]), 2);
  out.cameraTerm = camSq;
  out.cameraRms = std::sqrt(camSq / 72.0);
  out.perceptualTerm = 0;
  for (double d : out.deltaE00) out.perceptualTerm += d * d / 24.0;
  out.objective = o.cameraWeight * out.cameraTerm + o.perceptualWeight * out.perceptualTerm;
  if (spd.maxCoeff() > 0) {
    const CctResult cct = cctOfEmitter(out.spectrum, loadObserver("2", m.grid));
    out.cctKelvin = cct.cctKelvin;
    out.duv = cct.duv;
  }
  return maxDrive;
}

// The broadband+blue shot (Eq. 1): the broadband at δ of its drive plus added blue, in the
// broadband shot's exposure (its white's green at the white level). The added blue is at least
// the blue the broadband part already has, within the blue LED's range (δ·d_blue + b ≤ 1);
// both shrink together if the perfect white would pass the headroom.
void recommendBlueMix(const MetamerProblem& m, const RigProfile& rig, const MetamerOptions& o,
                      const Eigen::VectorXd& a, double maxDrive, MetamerResult& out) {
  const Spectrum blue = rig.ledSpectrum("Blue", m.grid);
  const auto bi = rig.ledIntensities.find("Blue");
  const double alphaBlue = bi == rig.ledIntensities.end() ? 1.0 : bi->second;
  const Eigen::VectorXd spd = m.S * a;
  const double green = m.C.row(1).dot(spd);
  const Eigen::Vector3d broad = o.whiteLevel * m.C * spd / green;
  // Drive 1 of LED k is amplitude α_k · maxDrive in the units of `a`.
  const Eigen::Vector3d blueFull =
      o.whiteLevel * alphaBlue * maxDrive / green *
      (m.C * Eigen::Map<const Eigen::VectorXd>(blue.values.data(), m.n));
  const auto own = out.drive.find("Blue");
  const double dBlue = own == out.drive.end() ? 0.0 : own->second;
  double delta = dBlue > 0 ? std::min(1.0, 0.5 / dBlue) : 1.0;
  double added = 1 - delta * dBlue;
  // The headroom is a recorded value: the linear white goes through the response γ.
  const Eigen::Vector3d mix = delta * broad + added * blueFull;
  double shrink = 1;
  for (int c = 0; c < 3; ++c)
    if (mix[c] > 0) shrink = std::min(shrink, std::pow(o.headroom, 1 / rig.gamma[c]) / mix[c]);
  delta *= shrink;
  added *= shrink;
  out.recommendedDelta = delta;
  out.recommendedBlueDrive = added;
  out.recommendedBlueWeight = added * alphaBlue * maxDrive / a.maxCoeff();
  for (int c = 0; c < 3; ++c)
    out.mixWhitePeak = std::max(out.mixWhitePeak, std::pow(shrink * mix[c], rig.gamma[c]));
}

}  // namespace

MetamerResult fitMetamer(const RigProfile& rig, const MetamerOptions& o) {
  o.check();
  requireLeds(rig, o);
  const MetamerProblem m = metamerProblem(rig, o);
  const Eigen::VectorXd start = linearStart(m);
  MetamerResult out;
  out.leds = o.leds;
  const LmResult best = multiStart(m, start, o, out);
  const Eigen::VectorXd& a = best.x;
  if (!a.allFinite() || !(a.maxCoeff() > 0))
    fail("metamer: the fit found no LED mix the camera sees (objective ", best.cost, ")");
  out.converged = best.converged;
  if (!out.converged)
    out.warnings.push_back(concat("the best run did not converge (objective ", best.cost,
                                  "); more --starts may find a better mix"));
  warnProportionalLeds(m, o, out);
  const double maxDrive = describeMix(m, rig, o, a, out);
  if (rig.leds.count("Blue") && maxDrive > 0) recommendBlueMix(m, rig, o, a, maxDrive, out);
  for (auto& [led, w] : out.weights) w /= a.maxCoeff();
  return out;
}

std::vector<MetamerResult> rankMetamerSubsets(const RigProfile& rig, MetamerOptions options) {
  std::vector<MetamerResult> out;
  const std::vector<std::vector<std::string>> subsets = {{kLedNames.begin(), kLedNames.end()},
                                                         {"W57", "Red", "Green", "Blue"},
                                                         {"W40", "Red", "Green", "Blue"},
                                                         {"W27", "Red", "Green", "Blue"}};
  for (const auto& s : subsets) {
    options.leds = s;
    out.push_back(fitMetamer(rig, options));
  }
  std::stable_sort(out.begin(), out.end(), [](const MetamerResult& a, const MetamerResult& b) {
    return a.meanDeltaE00 < b.meanDeltaE00;
  });
  return out;
}

}  // namespace skin

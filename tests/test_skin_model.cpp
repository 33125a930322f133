// Tests for core/skin: the diffusion solutions (dipole, multipole, their Hankel transforms), the
// four-parameter spectral skin model, its tabulated fast path and its JSON configuration, against
// docs/model.md (§2 coefficients, §3 diffusion and layer combination, §4 hard cases) and Jensen
// et al. 2001, Table 1.
#include <QByteArray>
#include <QObject>
#include <QRegularExpression>
#include <QString>
#include <QTemporaryDir>
#include <QTest>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <exception>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/skin/diffusion.h"
#include "core/skin/model_config.h"
#include "core/skin/skin_model.h"
#include "core/spectral/spectrum.h"
#include "core/util/error.h"
#include "tests/fresnel_reference.h"
#include "tests/test_support.h"

namespace {

using namespace skin::test;
using skin::EpidermisTotals;
using skin::LayerCombination;
using skin::Medium;
using skin::ModelDiagnostics;
using skin::PoleMode;
using skin::PoleOptions;
using skin::RangePolicy;
using skin::SkinModel;
using skin::SkinModelConfig;
using skin::SkinParameters;
using skin::SlabDiagnostics;
using skin::SlabTotals;
using skin::WavelengthGrid;

constexpr double kPi = std::numbers::pi;

// The default working grid: 380-780 nm at 5 nm, index i <-> 380 + 5 i nm.
constexpr std::size_t kGridSize = 81;
constexpr std::size_t k450 = 14, k545 = 33, k550 = 34, k575 = 39, k650 = 54;

std::size_t gridIndex(double nm) {
  return static_cast<std::size_t>(std::lround((nm - 380.0) / 5.0));
}

const SkinModel& defaultModel() {
  static const SkinModel model(SkinModelConfig{}, WavelengthGrid{});
  return model;
}

// The same model on Prahl's own 2 nm nodes: there the haemoglobin table is point-sampled
// (ResampleMethod::Auto picks Linear when the grid is not finer than the table).
const WavelengthGrid kFineGrid{380.0, 780.0, 2.0};
const SkinModel& fineModel() {
  static const SkinModel model(SkinModelConfig{}, kFineGrid);
  return model;
}

SkinModelConfig withCombination(LayerCombination c) {
  SkinModelConfig config;
  config.combination = c;
  return config;
}

// The two layer combinations explicitly (which one is the default is a configuration choice,
// docs/model.md §6, so tests that depend on the form name it).
const SkinModel& modelFor(LayerCombination c) {
  static const SkinModel directional(withCombination(LayerCombination::Directional),
                                     WavelengthGrid{});
  static const SkinModel symmetric(withCombination(LayerCombination::SymmetricDj05),
                                   WavelengthGrid{});
  return c == LayerCombination::Directional ? directional : symmetric;
}
constexpr std::array<LayerCombination, 2> kCombinations = {LayerCombination::Directional,
                                                           LayerCombination::SymmetricDj05};
QByteArray nameOf(LayerCombination c) {
  const std::string_view n = skin::layerCombinationName(c);
  return QByteArray(n.data(), static_cast<qsizetype>(n.size()));
}

// The skin faces of the epidermis (§5.1): air above (A(1.4)), index-matched dermis below (A = 1).
double aSkin() {
  return skin::boundaryA(1.4);
}

QByteArray str(const SkinParameters& p) {
  return "(Cm " + num(p.cm) + ", betam " + num(p.betam) + ", Ch " + num(p.ch) + ", Che " +
         num(p.che) + ")";
}
QByteArray str(const Medium& m) {
  return "(sigmaA " + num(m.sigmaA) + ", sigmaS' " + num(m.sigmaSPrime) + ")";
}

// |actual - expected| <= rel * |expected|.
void nearRel(double actual, double expected, double rel, const char* what) {
  near(actual, expected, rel * std::abs(expected), what);
}

// A table value printed with `decimals` decimals: within rel of it, or within its rounding.
void nearTable(double actual, double printed, int decimals, double rel, const char* what) {
  const double rounding = 0.5 * std::pow(10.0, -decimals) * (1.0 + 1e-9);
  near(actual, printed, std::max(rel * std::abs(printed), rounding), what);
}

// Finite and within [lo, hi].
void inRange(double v, double lo, double hi, const QByteArray& what) {
  if (std::isfinite(v) && v >= lo && v <= hi) return;
  const QByteArray msg =
      what + ": " + num(v) + " is not finite or not in [" + num(lo) + ", " + num(hi) + "]";
  QVERIFY2(false, msg.constData());
}

// A physically valid slab: R, T finite and non-negative, R + T <= 1.
void validSlab(const SlabTotals& s, const QByteArray& what) {
  CHECKED(inRange(s.R, 0.0, 1.0, what + " R"));
  CHECKED(inRange(s.T, 0.0, 1.0, what + " T"));
  CHECKED(inRange(s.R + s.T, 0.0, 1.0 + 1e-12, what + " R + T"));
}

// Runs fn and fails unless it throws skin::Error with a message matching the regular expression
// `pattern`. Any other exception is reported as a failure of this check instead of escaping.
template <class F>
void expectError(F&& fn, const QString& pattern, const QByteArray& what) {
  QString message;
  bool thrown = false;
  try {
    fn();
  } catch (const skin::Error& e) {
    thrown = true;
    message = QString::fromUtf8(e.what());
  } catch (const std::exception& e) {
    QFAIL((what + ": threw a non-skin::Error exception: " + e.what()).constData());
  }
  QVERIFY2(thrown, (what + ": no skin::Error was thrown").constData());
  const QRegularExpression re(pattern);
  QVERIFY2(re.match(message).hasMatch(),
           (what + ": message '" + message.toUtf8() + "' does not match /" + pattern.toUtf8() + "/")
               .constData());
}

// std::mt19937's output is fixed by the standard (std::uniform_real_distribution is not).
double uniform(std::mt19937& rng, double lo, double hi) {
  return lo + (hi - lo) * ((static_cast<double>(rng()) + 0.5) / 4294967296.0);
}

// n values uniform in cube root between lo and hi (docs/model.md §1), end points exact.
std::vector<double> cubeRootSpaced(double lo, double hi, int n) {
  std::vector<double> out;
  const double a = std::cbrt(lo), b = std::cbrt(hi);
  for (int k = 0; k < n; ++k) out.push_back(std::pow(a + (b - a) * k / (n - 1), 3.0));
  out.front() = lo;
  out.back() = hi;
  return out;
}

// Mean over [a, b] of the piecewise-linear interpolant through nodes start + k step.
double boxAverage(const std::vector<double>& nodes, double start, double step, double a, double b) {
  auto value = [&](double x) {
    const double t = (x - start) / step;
    const auto k = std::min(static_cast<std::size_t>(t), nodes.size() - 2);
    const double f = t - static_cast<double>(k);
    return nodes[k] + f * (nodes[k + 1] - nodes[k]);
  };
  std::vector<double> cuts{a};
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const double x = start + step * static_cast<double>(k);
    if (x > a && x < b) cuts.push_back(x);
  }
  cuts.push_back(b);
  double sum = 0;
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k)
    sum += 0.5 * (value(cuts[k]) + value(cuts[k + 1])) * (cuts[k + 1] - cuts[k]);
  return sum / (b - a);
}

// docs/model.md §2, convention A, mm⁻¹. The blood columns are point samples of Prahl's table;
// the default 5 nm grid box-averages it, which differs from the point value by the table's
// curvature over ±2.5 nm: ≤ 0.4 % except 450 nm deoxy (+9.0 %, the steep flank of the 430 nm
// Soret peak: 173 320 / 103 292 / 62 640 at 448 / 450 / 452 nm), 600 nm oxy (+7.4 %) and 600 nm
// deoxy (+2.8 %). Those three get a tolerance above their measured difference.
struct CoefficientRow {
  double nm;
  double eumelanin, pheomelanin, baseline, oxy, deoxy, scattering;
  double oxyTol5nm, deoxyTol5nm;  // relative, default grid against the point-sampled table
};

// clang-format off
const std::array<CoefficientRow, 7> kCoefficients = {{
    {400, 142.786, 126.652, 0.2319, 142.546, 119.574, 12.539, 0.03, 0.03},
    {450,  96.460,  72.383, 0.1219,  33.639,  55.316,  9.209, 0.03, 0.12},
    {500,  67.916,  43.882, 0.0702,  11.208,  11.170,  7.276, 0.03, 0.03},
    {550,  49.447,  27.905, 0.0459,  23.037,  28.600,  6.082, 0.03, 0.03},
    {600,  37.008,  18.458, 0.0345,   1.714,   7.861,  5.306, 0.10, 0.04},
    {650,  28.349,  12.620, 0.0292,   0.197,   2.008,  4.778, 0.03, 0.03},
    {700,  22.150,   8.875, 0.0266,   0.155,   0.961,  4.404, 0.03, 0.03},
}};
// clang-format on

// Jensen et al. 2001, Table 1, without Chicken1, mm⁻¹.
struct Material {
  const char* name;
  std::array<double, 3> sigmaS, sigmaA, published;
  double eta;
};

// clang-format off
const std::array<Material, 10> kJensen = {{
    {"Skin1",     {0.74, 0.88, 1.01}, {0.032, 0.17, 0.48},     {0.44, 0.22, 0.13}, 1.3},
    {"Skin2",     {1.09, 1.59, 1.79}, {0.013, 0.070, 0.145},   {0.63, 0.44, 0.34}, 1.3},
    {"Apple",     {2.29, 2.39, 1.97}, {0.0030, 0.0034, 0.046}, {0.85, 0.84, 0.53}, 1.3},
    {"Ketchup",   {0.18, 0.07, 0.03}, {0.061, 0.97, 1.45},     {0.16, 0.01, 0.00}, 1.3},
    {"Potato",    {0.68, 0.70, 0.55}, {0.0024, 0.009, 0.12},   {0.77, 0.62, 0.21}, 1.3},
    {"Skimmilk",  {0.70, 1.22, 1.90}, {0.0014, 0.0025, 0.0142}, {0.81, 0.81, 0.69}, 1.3},
    {"Wholemilk", {2.55, 3.21, 3.77}, {0.0011, 0.0024, 0.014}, {0.91, 0.88, 0.76}, 1.3},
    {"Cream",     {7.38, 5.47, 3.15}, {0.0002, 0.0028, 0.0163}, {0.98, 0.90, 0.73}, 1.3},
    {"Marble",    {2.19, 2.62, 3.00}, {0.0021, 0.0041, 0.0071}, {0.83, 0.79, 0.75}, 1.5},
    {"Chicken2",  {0.19, 0.25, 0.32}, {0.018, 0.088, 0.20},    {0.32, 0.16, 0.10}, 1.3},
}};
// clang-format on

// Parameter component by index: 0 Cm, 1 betam, 2 Ch, 3 Che.
double& component(SkinParameters& p, int index) {
  switch (index) {
    case 0:
      return p.cm;
    case 1:
      return p.betam;
    case 2:
      return p.ch;
    default:
      return p.che;
  }
}

}  // namespace

class TestSkinModel : public QObject {
  Q_OBJECT

 private slots:
  void poleOptionsCheckNamesTheFieldAndValue() {
    auto message = [](const PoleOptions& o) { return errorOf([&] { o.check(); }); };
    QVERIFY(message(PoleOptions{}).isEmpty());
    PoleOptions o;
    o.mode = PoleMode::Fixed;
    o.pairs = -2;
    QVERIFY(message(o).contains("pair count -2"));
    o = {};
    o.mode = PoleMode::Adaptive;
    o.tolerance = 2;
    QVERIFY(message(o).contains("tolerance 2"));
  }

  void besselJ0MatchesTheLibrary() {
    // Across both branches of the approximation and far into the oscillating tail.
    double worst = 0;
    for (double x = 0; x < 2000; x += 0.0137)
      worst = std::max(worst, std::abs(skin::besselJ0(x) - std::cyl_bessel_j(0.0, x)));
    QVERIFY2(worst < 1e-7, qPrintable(QString::number(worst)));
    skin::test::near(skin::besselJ0(0.0), 1.0, 1e-8, "J0(0)");
    skin::test::near(skin::besselJ0(-3.0), std::cyl_bessel_j(0.0, 3.0), 1e-8, "even function");
  }

  void coefficientsTable_data();
  void coefficientsTable();
  void fresnelAndBoundary();
  void jensenTable_data();
  void jensenTable();
  void directionalExample();
  void closedFormEqualsSummation_data();
  void closedFormEqualsSummation();
  void fixedPairsConverge_data();
  void fixedPairsConverge();
  void nearZeroAbsorption();
  void noScattering();
  void thinSlab();
  void indexMatchedAndBelowOne();
  void denseBoxIsStable_data();
  void denseBoxIsStable();
  void parameterRanges_data();
  void parameterRanges();
  void physics();
  void tabulatedMatchesExact();
  void profileIntegralEqualsTotal_data();
  void profileIntegralEqualsTotal();
  void profileQuadratureConverges();
  void hankelAtZeroIsTotal();
  void configJsonRoundTrip();
  void configJsonRejects_data();
  void configJsonRejects();
  void configJsonPoles_data();
  void configJsonPoles();
  void fresnelFitRange();
  void configRangeEndsGiveSaneSpectra_data();
  void configRangeEndsGiveSaneSpectra();
  void configFormulaOverflowIsRejected_data();
  void configFormulaOverflowIsRejected();
  void adaptivePolesAtVanishingAbsorption();
  void closedFormAtTinyAbsorption();
  void profileRequestBounds();
};

void TestSkinModel::coefficientsTable_data() {
  QTest::addColumn<int>("row");
  for (int r = 0; r < static_cast<int>(kCoefficients.size()); ++r)
    QTest::addRow("%d nm", static_cast<int>(kCoefficients[static_cast<std::size_t>(r)].nm)) << r;
}

void TestSkinModel::coefficientsTable() {
  QFETCH(int, row);
  const CoefficientRow& c = kCoefficients[static_cast<std::size_t>(row)];
  const SkinModel& model = defaultModel();
  QCOMPARE(model.grid().size(), kGridSize);
  const std::size_t i = gridIndex(c.nm);
  QCOMPARE(model.grid().at(i), c.nm);

  // Power laws and the baseline: 1e-3 relative (or the table's rounding, for 0.0266 and such).
  CHECKED(nearTable(model.eumelanin()[i], c.eumelanin, 3, 1e-3, "eumelanin sigma_a"));
  CHECKED(nearTable(model.pheomelanin()[i], c.pheomelanin, 3, 1e-3, "pheomelanin sigma_a"));
  CHECKED(nearTable(model.baseline()[i], c.baseline, 4, 1e-3, "baseline sigma_a"));
  CHECKED(nearTable(model.epidermalScattering()[i], c.scattering, 3, 1e-3, "epidermal sigma_s'"));
  const auto layers = model.layers(SkinParameters{});
  QVERIFY(layers.sigmaSEpidermis[i] == model.epidermalScattering()[i]);
  CHECKED(near(layers.sigmaSDermis[i], 0.5 * c.scattering, 0.5e-3 * c.scattering,
               "dermal sigma_s' = 0.5 x epidermal"));

  // Blood on Prahl's 2 nm nodes: the table's point values (units: ln10 · ε · 150 / 64500 / 10).
  const SkinModel& fine = fineModel();
  const std::size_t j = static_cast<std::size_t>(std::lround((c.nm - 380.0) / 2.0));
  QCOMPARE(fine.grid().at(j), c.nm);
  CHECKED(nearTable(fine.oxyBlood()[j], c.oxy, 3, 1e-3, "oxy blood sigma_a (2 nm nodes)"));
  CHECKED(nearTable(fine.deoxyBlood()[j], c.deoxy, 3, 1e-3, "deoxy blood sigma_a (2 nm nodes)"));

  // The 5 nm grid holds the exact mean of the linear interpolant over [λ - 2.5, λ + 2.5] ...
  const double a = c.nm - 2.5, b = c.nm + 2.5;
  const double oxyBox = boxAverage(fine.oxyBlood(), 380.0, 2.0, a, b);
  const double deoxyBox = boxAverage(fine.deoxyBlood(), 380.0, 2.0, a, b);
  CHECKED(nearRel(model.oxyBlood()[i], oxyBox, 1e-9, "oxy blood = 5 nm box mean of Prahl"));
  CHECKED(nearRel(model.deoxyBlood()[i], deoxyBox, 1e-9, "deoxy blood = 5 nm box mean of Prahl"));
  // ... which stays close to the point-sampled table (see kCoefficients for the tolerances).
  CHECKED(nearRel(model.oxyBlood()[i], c.oxy, c.oxyTol5nm, "oxy blood (5 nm) vs table"));
  CHECKED(nearRel(model.deoxyBlood()[i], c.deoxy, c.deoxyTol5nm, "deoxy blood (5 nm) vs table"));
  // Whole blood at the configured oxygenation 0.75.
  CHECKED(near(model.blood()[i], 0.75 * model.oxyBlood()[i] + 0.25 * model.deoxyBlood()[i],
               1e-12 * model.oxyBlood()[i], "blood = 0.75 oxy + 0.25 deoxy"));
}

void TestSkinModel::fresnelAndBoundary() {
  // docs/model.md §3 (Egan & Hilgeman's Fdr fits).
  CHECKED(near(skin::fresnelDiffuseReflectance(1.3), 0.4448, 1e-4, "Fdr(1.3)"));
  CHECKED(near(skin::boundaryA(1.3), 2.6021, 1e-4, "A(1.3)"));
  CHECKED(near(skin::fresnelDiffuseReflectance(1.4), 0.5295, 1e-4, "Fdr(1.4)"));
  CHECKED(near(skin::boundaryA(1.4), 3.2507, 1e-4, "A(1.4)"));
  // The η < 1 branch (a layer optically less dense than its neighbour).
  CHECKED(near(skin::fresnelDiffuseReflectance(1.0 / 1.4), 0.0780, 1e-4, "Fdr(1/1.4)"));
  const double below = skin::boundaryA(1.0 / 1.4);
  CHECKED(near(below, (1.0 + 0.0780) / (1.0 - 0.0780), 3e-4, "A(1/1.4)"));

  // Index-matched faces: exactly 0 and 1, not the fits' ≈0.0017 and ≈1.003 (§7.5).
  QVERIFY(skin::fresnelDiffuseReflectance(1.0) == 0.0);
  QVERIFY(skin::boundaryA(1.0) == 1.0);
  QVERIFY(skin::boundaryA(1.0 + 1e-9) == 1.0);
  QVERIFY(skin::boundaryA(1.0 - 1e-9) == 1.0);
  // The matched window is narrow: just outside it the fit applies again.
  const double outside = skin::boundaryA(1.001);
  QVERIFY2(outside > 1.0 && outside < 1.02, num(outside).constData());

  // Fdr grows with η on the η ≥ 1 branch over the useful range.
  double previous = skin::fresnelDiffuseReflectance(1.01);
  for (double eta = 1.05; eta <= 2.0 + 1e-12; eta += 0.05) {
    const double f = skin::fresnelDiffuseReflectance(eta);
    QVERIFY2(f > previous, ("Fdr increasing at eta " + num(eta)).constData());
    QVERIFY2(f < 1.0, ("Fdr < 1 at eta " + num(eta)).constData());
    previous = f;
  }

  for (double eta : {0.0, -1.0, -1e-300, kNaN, kInf, -kInf}) {
    const QByteArray what = "eta = " + num(eta);
    CHECKED(
        expectError([&] { skin::fresnelDiffuseReflectance(eta); }, "refraction", "Fdr " + what));
    CHECKED(expectError([&] { skin::boundaryA(eta); }, "refraction", "A " + what));
  }
}

void TestSkinModel::jensenTable_data() {
  QTest::addColumn<int>("material");
  for (int m = 0; m < static_cast<int>(kJensen.size()); ++m)
    QTest::newRow(kJensen[static_cast<std::size_t>(m)].name) << m;
}

void TestSkinModel::jensenTable() {
  QFETCH(int, material);
  const Material& mat = kJensen[static_cast<std::size_t>(material)];
  const double a = skin::boundaryA(mat.eta);
  constexpr std::array<const char*, 3> kChannel = {"R", "G", "B"};
  for (std::size_t c = 0; c < 3; ++c) {
    const Medium m{mat.sigmaA[c], mat.sigmaS[c]};
    const QByteArray what = QByteArray(mat.name) + " " + kChannel[c] + " R_d";
    const double rd = skin::dipoleTotal(m, a);
    // The published values are rounded to two decimals (§8.1).
    CHECKED(near(rd, mat.published[c], 0.01, what.constData()));
    // The multipole on a very thick slab with the same faces is the dipole.
    const SlabTotals thick = skin::multipoleTotals(m, 1000.0, a, a);
    CHECKED(near(thick.R, rd, 1e-9, (what + " = multipole R on a 1 m slab").constData()));
    CHECKED(near(thick.T, 0.0, 1e-9, (what + ": multipole T on a 1 m slab").constData()));
  }
}

void TestSkinModel::directionalExample() {
  // docs/model.md §3, directional combination: σa = 0.05, σs' = 3, d = 0.33.
  const Medium m{0.05, 3.0};
  const double d = 0.33;
  const SlabTotals down = skin::multipoleTotals(m, d, aSkin(), 1.0);
  const SlabTotals up = skin::multipoleTotals(m, d, 1.0, aSkin());
  CHECKED(near(down.T, 0.790, 1e-3, "T down"));
  CHECKED(near(up.T, 0.434, 1e-3, "T up"));
  CHECKED(validSlab(down, "down"));
  CHECKED(validSlab(up, "up"));

  const double r2 = skin::dipoleTotal(m, 1.0);
  const double directional = down.R + down.T * up.T * r2 / (1.0 - up.R * r2);
  const double reference = skin::dipoleTotal(m, aSkin());
  CHECKED(near(directional, 0.5382, 1e-3, "directional slab over half-space"));
  CHECKED(near(reference, 0.5447, 1e-3, "dipole with A(1.4)"));

  // SkinModel::combine implements both forms of §5.2 (and the optional entrance factor).
  const EpidermisTotals e{down.R, down.T, up.R, up.T};
  const SkinModel& symmetric = modelFor(LayerCombination::SymmetricDj05);
  CHECKED(near(modelFor(LayerCombination::Directional).combine(e, r2), directional, 1e-15,
               "combine (directional)"));
  CHECKED(near(symmetric.combine(e, r2), 0.658, 1e-3, "combine (symmetric-dj05, §5.2 table)"));
  SkinModelConfig fresnel = withCombination(LayerCombination::Directional);
  fresnel.entranceFresnel = true;
  const SkinModel withFresnel(fresnel, WavelengthGrid{});
  CHECKED(near(withFresnel.entranceTransmittance(), 1.0 - 0.16 / 5.76, 1e-15, "1 - F(0), 1.4"));
  CHECKED(near(withFresnel.combine(e, r2), directional * (1.0 - 0.16 / 5.76), 1e-15,
               "combine with the entrance factor"));

  // A slab of the same material over the half-space becomes the half-space as d grows.
  double previousGap = 1.0;
  for (double thickness : {0.33, 1.0, 2.0, 5.0, 10.0, 50.0}) {
    const SlabTotals sd = skin::multipoleTotals(m, thickness, aSkin(), 1.0);
    const SlabTotals su = skin::multipoleTotals(m, thickness, 1.0, aSkin());
    const double gap = std::abs(sd.R + sd.T * su.T * r2 / (1.0 - su.R * r2) - reference);
    const QByteArray what = "gap to the half-space at d = " + num(thickness) + ": " + num(gap);
    QVERIFY2(gap < previousGap, what.constData());
    previousGap = gap;
  }
  QVERIFY2(previousGap < 1e-6, num(previousGap).constData());
}

void TestSkinModel::closedFormEqualsSummation_data() {
  QTest::addColumn<double>("sigmaA");
  QTest::addColumn<double>("sigmaS");
  QTest::addColumn<double>("thickness");
  for (double sa : {1e-3, 0.05, 1.0, 10.0, 60.0})
    for (double ss : {0.5, 3.0, 12.0})
      for (double d : {0.33, 1.0, 5.0})
        QTest::addRow("sa=%g ss=%g d=%g", sa, ss, d) << sa << ss << d;
}

void TestSkinModel::closedFormEqualsSummation() {
  QFETCH(double, sigmaA);
  QFETCH(double, sigmaS);
  QFETCH(double, thickness);
  const Medium m{sigmaA, sigmaS};
  const std::array<std::array<double, 2>, 3> faces = {
      {{aSkin(), 1.0}, {1.0, aSkin()}, {skin::boundaryA(1.3), skin::boundaryA(1.3)}}};
  for (const auto& [a0, ad] : faces) {
    const QByteArray tag = str(m) + " d " + num(thickness) + " A0 " + num(a0) + " Ad " + num(ad);
    const SlabTotals closed = skin::multipoleTotals(m, thickness, a0, ad);
    CHECKED(validSlab(closed, "closed form " + tag));

    // 5000 explicit pairs are the whole series unless the damping per pair is tiny.
    const double D = m.diffusion();
    const double damping = m.sigmaTr() * 2.0 * (thickness + 2.0 * a0 * D + 2.0 * ad * D);
    if (damping * 5000 >= 30) {
      const SlabTotals fixed = skin::multipoleTotalsBySummation(m, thickness, a0, ad,
                                                                PoleOptions{PoleMode::Fixed, 5000});
      CHECKED(near(closed.R, fixed.R, 1e-10, ("R: infinite vs 5000 pairs, " + tag).constData()));
      CHECKED(near(closed.T, fixed.T, 1e-10, ("T: infinite vs 5000 pairs, " + tag).constData()));
    } else {
      qInfo("5000 pairs are too few for %s (damping %g per pair): skipped", tag.constData(),
            damping);
    }

    SlabDiagnostics diag;
    const PoleOptions adaptiveOptions{PoleMode::Adaptive};
    const SlabTotals adaptive =
        skin::multipoleTotalsBySummation(m, thickness, a0, ad, adaptiveOptions, &diag);
    CHECKED(near(closed.R, adaptive.R, 1e-6, ("R: infinite vs adaptive, " + tag).constData()));
    CHECKED(near(closed.T, adaptive.T, 1e-6, ("T: infinite vs adaptive, " + tag).constData()));
    QVERIFY2(diag.pairs >= 1, tag.constData());
    // multipoleTotals with a non-infinite mode is the explicit sum.
    const SlabTotals viaTotals = skin::multipoleTotals(m, thickness, a0, ad, adaptiveOptions);
    QVERIFY2(viaTotals.R == adaptive.R && viaTotals.T == adaptive.T, tag.constData());
  }
}

void TestSkinModel::fixedPairsConverge_data() {
  QTest::addColumn<double>("sigmaA");
  QTest::addColumn<double>("sigmaS");
  // Skin-like epidermis media at d = 0.33: red (weak absorption) and blue-green.
  QTest::newRow("red") << 0.05 << 4.0;
  QTest::newRow("blue-green") << 0.5 << 5.0;
}

void TestSkinModel::fixedPairsConverge() {
  QFETCH(double, sigmaA);
  QFETCH(double, sigmaS);
  const Medium m{sigmaA, sigmaS};
  const double d = 0.33;
  const std::array<std::array<double, 2>, 2> faces = {{{aSkin(), 1.0}, {1.0, aSkin()}}};
  for (const auto& [a0, ad] : faces) {
    const SlabTotals exact = skin::multipoleTotals(m, d, a0, ad);
    double previous = kInf;
    for (int pairs : {0, 1, 2, 5, 10}) {
      const SlabTotals s = skin::multipoleTotals(m, d, a0, ad, PoleOptions{PoleMode::Fixed, pairs});
      const double error = std::max(std::abs(s.R - exact.R), std::abs(s.T - exact.T));
      const QByteArray what = str(m) + " A0 " + num(a0) + ": " + QByteArray::number(pairs) +
                              " pairs, error " + num(error) + ", previous " + num(previous);
      // Strictly smaller until round-off is reached.
      QVERIFY2(error < previous || error <= 1e-14, what.constData());
      if (pairs == 0) QVERIFY2(error > 1e-3, ("a plain dipole on the slab is off: " + what).data());
      if (pairs == 10) QVERIFY2(error < 1e-6, what.constData());
      previous = error;
    }
  }
}

void TestSkinModel::nearZeroAbsorption() {
  struct Case {
    double sigmaS, d, a0, ad;
  };
  const std::array<Case, 3> cases = {{
      {2.0, 1.0, aSkin(), 1.0},
      {3.0, 0.33, aSkin(), 1.0},
      {0.5, 5.0, 1.0, 1.0},
  }};
  for (const Case& c : cases) {
    for (double sigmaA : {1e-8, 0.0}) {
      const Medium m{sigmaA, c.sigmaS};
      const QByteArray tag = str(m) + " d " + num(c.d) + " A0 " + num(c.a0);
      SlabDiagnostics diag;
      const SlabTotals s = skin::multipoleTotals(m, c.d, c.a0, c.ad, {}, &diag);
      CHECKED(validSlab(s, tag));
      CHECKED(near(s.R + s.T, m.albedo(), 1e-6, ("R + T = albedo, " + tag).constData()));
      SlabDiagnostics adaptiveDiag;
      const SlabTotals adaptive = skin::multipoleTotalsBySummation(
          m, c.d, c.a0, c.ad, PoleOptions{PoleMode::Adaptive}, &adaptiveDiag);
      CHECKED(validSlab(adaptive, "adaptive " + tag));
      CHECKED(near(s.R, adaptive.R, 1e-5, ("R: closed form vs adaptive, " + tag).constData()));
      CHECKED(near(s.T, adaptive.T, 1e-5, ("T: closed form vs adaptive, " + tag).constData()));
      if (sigmaA == 0.0) {
        // The exact linear-fluence limit: nothing is absorbed.
        QVERIFY2(diag.noAbsorptionLimit, tag.constData());
        QVERIFY2(adaptiveDiag.noAbsorptionLimit, tag.constData());
        CHECKED(near(s.R + s.T, 1.0, 1e-12, ("R + T = 1 at sigma_a = 0, " + tag).constData()));
      } else {
        QVERIFY2(!diag.noAbsorptionLimit, tag.constData());
        QVERIFY2(adaptiveDiag.pairs >= 1, tag.constData());
      }
    }
  }

  // §7.3: σa = 1e-4, σs' = 2, d = 1 (A(1.4) on both faces). Ten pairs split R/T wrongly although
  // R + T stays right; the full series splits evenly (the source sits at ℓ ≈ d / 2).
  const Medium m{1e-4, 2.0};
  const SlabTotals ten = skin::multipoleTotals(m, 1.0, aSkin(), aSkin(), {PoleMode::Fixed, 10});
  const SlabTotals full = skin::multipoleTotals(m, 1.0, aSkin(), aSkin());
  CHECKED(near(ten.R, 0.598, 2e-3, "R with 10 pairs (the known wrong split)"));
  CHECKED(near(ten.T, 0.402, 2e-3, "T with 10 pairs"));
  CHECKED(near(full.R, 0.4998, 2e-3, "R with the full series"));
  CHECKED(near(full.T, 0.4998, 2e-3, "T with the full series"));
  CHECKED(near(ten.R + ten.T, full.R + full.T, 1e-3, "R + T agrees anyway"));
  QVERIFY(PoleOptions{}.mode == PoleMode::Infinite);
  QVERIFY(SkinModelConfig{}.poleMode == PoleMode::Infinite);
}

void TestSkinModel::noScattering() {
  // σs' → 0: the albedo vanishes, the source sits a whole mean free path deep (often outside a
  // thin slab, which is clamped) and all totals are tiny but must stay finite and in [0, α'].
  for (double sigmaA : {1e-3, 0.1, 1.0, 10.0}) {
    const Medium m{sigmaA, 1e-9};
    const double albedo = m.albedo();
    CHECKED(inRange(skin::dipoleTotal(m, aSkin()), 0.0, albedo, "dipole " + str(m)));
    CHECKED(inRange(skin::dipoleTotal(m, 1.0), 0.0, albedo, "dipole A = 1 " + str(m)));
    for (double d : {0.1, 0.33, 5.0}) {
      const std::array<std::array<double, 2>, 3> faces = {
          {{aSkin(), 1.0}, {1.0, aSkin()}, {1.0, 1.0}}};
      for (const auto& [a0, ad] : faces) {
        const QByteArray tag = str(m) + " d " + num(d) + " A0 " + num(a0) + " Ad " + num(ad);
        for (const PoleOptions& poles :
             {PoleOptions{}, PoleOptions{PoleMode::Adaptive}, PoleOptions{PoleMode::Fixed, 10}}) {
          const SlabTotals s = skin::multipoleTotals(m, d, a0, ad, poles);
          CHECKED(inRange(s.R, 0.0, albedo, "R " + tag));
          CHECKED(inRange(s.T, 0.0, albedo, "T " + tag));
        }
      }
    }
  }

  // σs' = 0 (and other invalid media) are rejected with the value named.
  for (const Medium& bad : {Medium{0.1, 0.0}, Medium{0.0, 0.0}, Medium{0.1, -1.0},
                            Medium{0.1, kNaN}, Medium{0.1, kInf}}) {
    const QByteArray tag = "sigma_s' = " + num(bad.sigmaSPrime) + ", " + str(bad);
    const QString pattern = "scattering";
    CHECKED(expectError([&] { skin::validateMedium(bad); }, pattern, "validateMedium " + tag));
    CHECKED(expectError([&] { skin::dipoleTotal(bad, 1.0); }, pattern, "dipoleTotal " + tag));
    CHECKED(
        expectError([&] { skin::dipoleProfile(bad, 1.0, 0.1); }, pattern, "dipoleProfile " + tag));
    CHECKED(
        expectError([&] { skin::dipoleHankel(bad, 1.0, 1.0); }, pattern, "dipoleHankel " + tag));
    CHECKED(expectError([&] { skin::multipoleTotals(bad, 0.33, aSkin(), 1.0); }, pattern,
                        "multipoleTotals " + tag));
    CHECKED(expectError(
        [&] {
          skin::multipoleTotalsBySummation(bad, 0.33, aSkin(), 1.0, {PoleMode::Fixed, 5});
        },
        pattern, "multipoleTotalsBySummation " + tag));
    CHECKED(expectError([&] { skin::multipoleProfile(bad, 0.33, aSkin(), 1.0, 0.1); }, pattern,
                        "multipoleProfile " + tag));
    CHECKED(expectError([&] { skin::multipoleHankel(bad, 0.33, aSkin(), 1.0, 1.0); }, pattern,
                        "multipoleHankel " + tag));
  }
  for (const Medium& bad : {Medium{-1e-9, 1.0}, Medium{kNaN, 1.0}, Medium{-kInf, 1.0}}) {
    const QByteArray tag = "sigma_a = " + num(bad.sigmaA);
    CHECKED(expectError([&] { skin::dipoleTotal(bad, 1.0); }, "absorption", "dipoleTotal " + tag));
    CHECKED(expectError([&] { skin::multipoleTotals(bad, 0.33, aSkin(), 1.0); }, "absorption",
                        "multipoleTotals " + tag));
  }
}

void TestSkinModel::thinSlab() {
  // §7.2: σa = 0.1, σs' = 5, d = 0.1: ℓ = 1/5.1 ≈ 0.196 > d. Unclamped, T would be negative.
  const Medium m{0.1, 5.0};
  const double d = 0.1;
  QVERIFY(m.meanFreePath() > d);
  const std::array<std::array<double, 2>, 4> faces = {
      {{aSkin(), 1.0}, {1.0, aSkin()}, {1.0, 1.0}, {aSkin(), aSkin()}}};
  for (const auto& [a0, ad] : faces) {
    const QByteArray tag = "thin slab A0 " + num(a0) + " Ad " + num(ad);
    SlabDiagnostics diag;
    const SlabTotals s = skin::multipoleTotals(m, d, a0, ad, {}, &diag);
    QVERIFY2(diag.thinSlabClamped, tag.constData());
    CHECKED(validSlab(s, tag));
    SlabDiagnostics adaptiveDiag;
    const SlabTotals adaptive =
        skin::multipoleTotalsBySummation(m, d, a0, ad, {PoleMode::Adaptive}, &adaptiveDiag);
    QVERIFY2(adaptiveDiag.thinSlabClamped, tag.constData());
    CHECKED(validSlab(adaptive, "adaptive " + tag));
    CHECKED(near(s.R, adaptive.R, 1e-6, ("R closed vs adaptive, " + tag).constData()));
    CHECKED(near(s.T, adaptive.T, 1e-6, ("T closed vs adaptive, " + tag).constData()));
  }
  // A slab thicker than ℓ is not clamped.
  SlabDiagnostics thick;
  skin::multipoleTotals(m, 0.33, aSkin(), 1.0, {}, &thick);
  QVERIFY(!thick.thinSlabClamped);

  // Skin at d = 0.33 never clamps: ℓ ≤ 1/σs'(780 nm) ≈ 0.25 mm (§7.2).
  const SkinModel& model = defaultModel();
  const std::array<SkinParameters, 4> sets = {{
      {0.002, 0.0, 0.003, 0.0},  // least absorbing corner
      {0.0135, 0.5, 0.07, 0.25},
      {0.5, 1.0, 0.32, 0.6},
      {0.1, 0.0, 0.02, 0.6},
  }};
  for (const SkinParameters& p : sets) {
    ModelDiagnostics diag;
    const std::vector<double> r = model.reflectance(p, &diag);
    QCOMPARE(r.size(), kGridSize);
    QVERIFY2(diag.thinSlabClamps == 0, (str(p) + " clamps " + num(diag.thinSlabClamps)).data());
    for (std::size_t i = 0; i < r.size(); ++i) CHECKED(inRange(r[i], 0.0, 1.0, str(p)));
  }

  // A 0.2 mm epidermis is thinner than ℓ in the red: the model reports the clamps and stays
  // physical.
  SkinModelConfig thinConfig;
  thinConfig.epidermisThicknessMm = 0.2;
  const SkinModel thinModel(thinConfig, WavelengthGrid{});
  for (const SkinParameters& p : sets) {
    ModelDiagnostics diag;
    const std::vector<double> r = thinModel.reflectance(p, &diag);
    for (std::size_t i = 0; i < r.size(); ++i) CHECKED(inRange(r[i], 0.0, 1.0, "d 0.2 " + str(p)));
    if (p.cm == 0.002) QVERIFY2(diag.thinSlabClamps > 0, "d = 0.2 mm must clamp in the red");
  }

  // Non-positive or non-finite thickness and a negative pair count are rejected.
  for (double bad : {0.0, -0.1, kNaN, kInf}) {
    CHECKED(expectError([&] { skin::multipoleTotals(m, bad, aSkin(), 1.0); }, "thickness",
                        "thickness " + num(bad)));
  }
  CHECKED(expectError(
      [&] {
        skin::multipoleTotals(m, 0.33, aSkin(), 1.0, {PoleMode::Fixed, -1});
      },
      "pair", "-1 pairs"));
}

void TestSkinModel::indexMatchedAndBelowOne() {
  // Both faces index matched: A = 1 exactly on each.
  const double matched = skin::boundaryA(1.0);
  QVERIFY(matched == 1.0);
  for (const Medium& m : {Medium{0.05, 3.0}, Medium{1.0, 5.0}, Medium{10.0, 12.0}}) {
    const QByteArray tag = "index-matched slab " + str(m);
    const SlabTotals s = skin::multipoleTotals(m, 0.33, matched, matched);
    CHECKED(validSlab(s, tag));
    const SlabTotals adaptive =
        skin::multipoleTotalsBySummation(m, 0.33, matched, matched, {PoleMode::Adaptive});
    CHECKED(near(s.R, adaptive.R, 1e-6, ("R " + tag).constData()));
    CHECKED(near(s.T, adaptive.T, 1e-6, ("T " + tag).constData()));
    CHECKED(inRange(skin::dipoleTotal(m, matched), 0.0, 1.0, "dipole " + tag));
  }

  // Skin under a denser medium (η = 1.4 / 1.5 < 1 at the top face) and fully index-matched skin.
  // A weaker top boundary lets more light out: R(matched) > R(η < 1) > R(air).
  for (LayerCombination combination : kCombinations) {
    SkinModelConfig denser = withCombination(combination);
    denser.etaOutside = 1.5;
    SkinModelConfig allMatched = withCombination(combination);
    allMatched.etaOutside = 1.4;
    const SkinModel denserModel(denser, WavelengthGrid{});
    const SkinModel matchedModel(allMatched, WavelengthGrid{});
    CHECKED(inRange(denserModel.entranceTransmittance(), 0.99, 1.0, "1 - F(0) at 1.4/1.5"));
    QVERIFY(matchedModel.entranceTransmittance() == 1.0);
    for (const SkinParameters& p : {SkinParameters{}, SkinParameters{0.002, 0.0, 0.003, 0.0},
                                    SkinParameters{0.5, 1, 0.32, 0.6}}) {
      const std::vector<double> air = modelFor(combination).reflectance(p);
      const std::vector<double> below = denserModel.reflectance(p);
      const std::vector<double> same = matchedModel.reflectance(p);
      for (std::size_t i = 0; i < kGridSize; ++i) {
        const QByteArray tag = nameOf(combination) + " " + str(p) + " at " +
                               num(380.0 + 5.0 * static_cast<double>(i)) + " nm";
        CHECKED(inRange(below[i], 0.0, 1.0, "eta_outside 1.5 " + tag));
        CHECKED(inRange(same[i], 0.0, 1.0, "eta_outside 1.4 " + tag));
        QVERIFY2(same[i] > below[i] && below[i] > air[i], tag.constData());
      }
    }
  }
}

void TestSkinModel::denseBoxIsStable_data() {
  QTest::addColumn<int>("combination");
  QTest::newRow("directional") << static_cast<int>(LayerCombination::Directional);
  QTest::newRow("symmetric-dj05") << static_cast<int>(LayerCombination::SymmetricDj05);
}

void TestSkinModel::denseBoxIsStable() {
  QFETCH(int, combination);
  const SkinModel model(withCombination(static_cast<LayerCombination>(combination)),
                        WavelengthGrid{});
  const auto& c = model.config();
  const std::vector<double> cms = cubeRootSpaced(c.cm.min, c.cm.max, 12);
  const std::vector<double> chs = cubeRootSpaced(c.ch.min, c.ch.max, 12);
  std::vector<double> r(model.grid().size());
  ModelDiagnostics diag;
  int evaluated = 0;
  for (double cm : cms)
    for (double betam : {0.0, 0.5, 1.0})
      for (double ch : chs)
        for (double che : {0.0, 0.3, 0.6}) {
          const SkinParameters p{cm, betam, ch, che};
          model.reflectance(p, std::span<double>(r), &diag);
          ++evaluated;
          for (std::size_t i = 0; i < r.size(); ++i) {
            const double nm = model.grid().at(i);
            if (!(std::isfinite(r[i]) && r[i] >= 0.0 && r[i] <= 1.0))
              QFAIL(("R = " + num(r[i]) + " for " + str(p) + " at " + num(nm) + " nm").data());
            const EpidermisTotals e = model.epidermisTotals(model.epidermisAbsorption(p, i), i);
            const bool ok = std::isfinite(e.rDown) && std::isfinite(e.tDown) &&
                            std::isfinite(e.rUp) && std::isfinite(e.tUp) && e.rDown >= 0 &&
                            e.tDown >= 0 && e.rUp >= 0 && e.tUp >= 0 && e.rDown + e.tDown <= 1 &&
                            e.rUp + e.tUp <= 1;
            if (!ok)
              QFAIL(("epidermis R/T down " + num(e.rDown) + " / " + num(e.tDown) + ", up " +
                     num(e.rUp) + " / " + num(e.tUp) + " for " + str(p) + " at " + num(nm) + " nm")
                        .data());
          }
        }
  QCOMPARE(evaluated, 12 * 3 * 12 * 3);
  QCOMPARE(diag.thinSlabClamps, 0);
}

void TestSkinModel::parameterRanges_data() {
  QTest::addColumn<int>("index");
  QTest::addColumn<QString>("name");
  QTest::addColumn<double>("min");
  QTest::addColumn<double>("max");
  QTest::newRow("Cm") << 0 << "Cm" << 0.002 << 0.5;
  QTest::newRow("betam") << 1 << "betam" << 0.0 << 1.0;
  QTest::newRow("Ch") << 2 << "Ch" << 0.003 << 0.32;
  QTest::newRow("Che") << 3 << "Che" << 0.0 << 0.6;
}

void TestSkinModel::parameterRanges() {
  QFETCH(int, index);
  QFETCH(QString, name);
  QFETCH(double, min);
  QFETCH(double, max);
  const SkinModel& model = defaultModel();
  const auto& c = model.config();
  const std::array<skin::ParameterRange, 4> ranges = {c.cm, c.betam, c.ch, c.che};
  QVERIFY(ranges[static_cast<std::size_t>(index)].min == min);
  QVERIFY(ranges[static_cast<std::size_t>(index)].max == max);
  // The name as a whole word ("Ch" must not be satisfied by "Che").
  const QString pattern = "\\b" + name + "\\b";
  const QByteArray tag = name.toUtf8();

  auto same = [](const SkinParameters& a, const SkinParameters& b) {
    return a.cm == b.cm && a.betam == b.betam && a.ch == b.ch && a.che == b.che;
  };
  for (double edge : {min, max}) {
    SkinParameters p;
    component(p, index) = edge;
    QVERIFY2(same(model.checkParameters(p, RangePolicy::Reject), p), (tag + " at its end").data());
    QVERIFY2(same(model.checkParameters(p, RangePolicy::Clamp), p), (tag + " at its end").data());
  }
  for (const auto& [value, clampedTo] : {std::pair{min - 1e-12, min}, std::pair{max + 1e-9, max}}) {
    SkinParameters p;
    component(p, index) = value;
    const QByteArray what = tag + " = " + num(value);
    CHECKED(expectError([&] { model.checkParameters(p, RangePolicy::Reject); }, pattern, what));
    SkinParameters expected = p;
    component(expected, index) = clampedTo;
    QVERIFY2(same(model.checkParameters(p, RangePolicy::Clamp), expected),
             ("Clamp " + what).constData());
  }
  for (double bad : {kNaN, kInf, -kInf}) {
    SkinParameters p;
    component(p, index) = bad;
    const QByteArray what = tag + " = " + num(bad);
    CHECKED(expectError([&] { model.checkParameters(p, RangePolicy::Reject); }, pattern,
                        "Reject " + what));
    CHECKED(expectError([&] { model.checkParameters(p, RangePolicy::Clamp); }, pattern,
                        "Clamp " + what));
  }
}

void TestSkinModel::physics() {
  for (LayerCombination combination : kCombinations) {
    const SkinModel& model = modelFor(combination);
    const QByteArray form = nameOf(combination) + ": ";
    QCOMPARE(model.grid().at(k450), 450.0);
    QCOMPARE(model.grid().at(k545), 545.0);
    QCOMPARE(model.grid().at(k575), 575.0);
    QCOMPARE(model.grid().at(k650), 650.0);
    auto reflectanceAt = [&](SkinParameters p, std::size_t i) { return model.reflectance(p)[i]; };
    const SkinParameters base;

    SkinParameters less = base, more = base;
    less.cm = 0.01;
    more.cm = 0.1;
    QVERIFY2(reflectanceAt(more, k450) < reflectanceAt(less, k450),
             (form + "melanin lowers R at 450 nm").constData());

    less = more = base;
    less.ch = 0.01;
    more.ch = 0.1;
    for (std::size_t i : {k545, k575})
      QVERIFY2(reflectanceAt(more, i) < reflectanceAt(less, i),
               (form + "blood lowers R at " + num(model.grid().at(i)) + " nm").constData());

    less = more = base;
    less.che = 0.0;
    more.che = 0.6;
    QVERIFY2(reflectanceAt(more, k545) < reflectanceAt(less, k545),
             (form + "epidermal blood lowers R at 545 nm").constData());

    // Eumelanin absorbs more than pheomelanin above ~450 nm (§2.1: 28.3 against 12.6 at 650 nm).
    less = more = base;
    less.cm = more.cm = 0.1;
    less.betam = 0.0;
    more.betam = 1.0;
    QVERIFY(model.eumelanin()[k650] > model.pheomelanin()[k650]);
    QVERIFY2(reflectanceAt(more, k650) < reflectanceAt(less, k650),
             (form + "more eumelanin lowers R at 650 nm").constData());
  }
}

void TestSkinModel::tabulatedMatchesExact() {
  const SkinModel& model = defaultModel();
  const skin::TabulatedSkinModel tab(model);
  QCOMPARE(tab.samples(), 2048);
  QVERIFY(&tab.model() == &model);
  const auto& c = model.config();
  std::mt19937 rng(42);
  std::vector<double> exact(kGridSize), fast(kGridSize), viaDermis(kGridSize);
  double worst = 0;
  for (int s = 0; s < 200; ++s) {
    SkinParameters p;
    p.cm = std::pow(uniform(rng, std::cbrt(c.cm.min), std::cbrt(c.cm.max)), 3.0);
    p.betam = uniform(rng, c.betam.min, c.betam.max);
    p.ch = std::pow(uniform(rng, std::cbrt(c.ch.min), std::cbrt(c.ch.max)), 3.0);
    p.che = uniform(rng, c.che.min, c.che.max);
    p = model.checkParameters(p, RangePolicy::Clamp);  // the cube of a cube root may round out
    model.reflectance(p, std::span<double>(exact));
    tab.reflectance(p, std::span<double>(fast));
    tab.reflectanceWithDermis(p, tab.dermisTotals(p.ch), viaDermis);
    for (std::size_t i = 0; i < kGridSize; ++i) {
      worst = std::max(worst, std::abs(fast[i] - exact[i]));
      if (!(fast[i] >= 0.0 && fast[i] <= 1.0))
        QFAIL(("tabulated R = " + num(fast[i]) + " for " + str(p)).constData());
      // The LUT path with precomputed dermis totals is the same arithmetic.
      if (viaDermis[i] != fast[i])
        QFAIL(("reflectanceWithDermis " + num(viaDermis[i]) + " != reflectance " + num(fast[i]) +
               " for " + str(p))
                  .constData());
    }
  }
  qInfo("tabulated vs exact over 200 random parameter sets: max |diff| %.3g", worst);
  QVERIFY2(worst < 1e-5, num(worst).constData());

  // Buffers of the wrong size are rejected.
  std::vector<double> small(3);
  CHECKED(expectError([&] { tab.reflectance(SkinParameters{}, std::span<double>(small)); }, "grid",
                      "tabulated, 3 samples"));
  CHECKED(expectError([&] { model.reflectance(SkinParameters{}, std::span<double>(small)); },
                      "grid", "exact, 3 samples"));
}

void TestSkinModel::profileIntegralEqualsTotal_data() {
  QTest::addColumn<int>("combination");
  QTest::addColumn<int>("index");
  const int directional = static_cast<int>(LayerCombination::Directional);
  const int symmetric = static_cast<int>(LayerCombination::SymmetricDj05);
  QTest::newRow("directional 450 nm") << directional << static_cast<int>(k450);
  QTest::newRow("directional 550 nm") << directional << static_cast<int>(k550);
  QTest::newRow("directional 650 nm") << directional << static_cast<int>(k650);
  // The forms differ most in the red (§5.2); one profile keeps the runtime down.
  QTest::newRow("symmetric-dj05 650 nm") << symmetric << static_cast<int>(k650);
}

void TestSkinModel::profileIntegralEqualsTotal() {
  QFETCH(int, combination);
  QFETCH(int, index);
  const auto i = static_cast<std::size_t>(index);
  const SkinModel& model = modelFor(static_cast<LayerCombination>(combination));
  const SkinParameters p{0.0135, 0.5, 0.07, 0.25};

  // 40 radii (each costs qSamples Bessel calls): r = 0, then 39 log-spaced from 1e-4 mm to 50 mm
  // (ratio ≈ 1.41).
  constexpr double kR0 = 1e-4, kREnd = 50.0;
  constexpr int kSteps = 38;
  std::vector<double> radii{0.0};
  for (int k = 0; k <= kSteps; ++k)
    radii.push_back(kR0 * std::pow(kREnd / kR0, static_cast<double>(k) / kSteps));
  radii.back() = kREnd;
  const std::vector<double> r = model.profile(p, i, radii, SkinModel::ProfileQuadrature{8192, 0});
  QCOMPARE(r.size(), radii.size());
  for (std::size_t k = 0; k < r.size(); ++k)
    CHECKED(inRange(r[k], 0.0, 1e6, "R(" + num(radii[k]) + " mm)"));
  QVERIFY2(r[0] > 0.0, "R(0) is positive");

  // ∫ R 2πr dr: the disc r < r0 as R(0)·π r0², then the trapezoid rule in u = ln r on the
  // integrand 2π r² R(r). This integrand is smooth in u and small at both ends, so the rule is
  // far more accurate than the trapezoid in r on log-spaced nodes (which overestimates by ≈ 0.5 %
  // already at a ratio of 1.2 between radii, from the peak near r ≈ ℓ). A reference computation
  // of this quadrature (30 to 72 log steps alike) gives relative errors of 1e-7 (450 nm), 5e-7
  // (550 nm) and 1e-4 (650 nm, either combination; mostly the O(Δq²) bias of the q-trapezoid of the
  // inverse Hankel transform), so the bound 0.5 % leaves a margin of 50 and still catches a lost
  // entrance factor (2.8 %) or a wrong layer combination (2-17 %).
  const double du = std::log(kREnd / kR0) / kSteps;
  double integral = kPi * kR0 * kR0 * r[0];
  for (std::size_t k = 1; k + 1 < r.size(); ++k) {
    const double f0 = 2.0 * kPi * radii[k] * radii[k] * r[k];
    const double f1 = 2.0 * kPi * radii[k + 1] * radii[k + 1] * r[k + 1];
    integral += 0.5 * (f0 + f1) * du;
  }
  const double total = model.reflectance(p)[i];
  const double relative = std::abs(integral / total - 1.0);
  qInfo("%s profile at %g nm: plane integral %.9g, total reflectance %.9g, relative error %.3g",
        nameOf(model.config().combination).constData(), model.grid().at(i), integral, total,
        relative);
  QVERIFY2(relative <= 5e-3, ("relative error " + num(relative)).constData());

  // Non-increasing beyond 0.05 mm (1e-9 mm⁻² allows round-off of the quadrature, far below the
  // values that matter), and vanishing far out.
  for (std::size_t k = 1; k + 1 < r.size(); ++k) {
    if (radii[k] < 0.05) continue;
    const QByteArray what = "R(" + num(radii[k + 1]) + ") = " + num(r[k + 1]) + " > R(" +
                            num(radii[k]) + ") = " + num(r[k]);
    QVERIFY2(r[k + 1] <= r[k] + 1e-9, what.constData());
  }
  QVERIFY2(r.back() >= 0.0 && r.back() < 1e-6, ("R(50 mm) = " + num(r.back())).constData());
}

void TestSkinModel::profileQuadratureConverges() {
  const SkinModel& model = defaultModel();
  const SkinParameters p{0.0135, 0.5, 0.07, 0.25};
  const std::array<double, 1> radius = {0.5};
  std::vector<double> values;
  for (int samples : {1024, 2048, 4096, 8192})
    values.push_back(
        model.profile(p, k650, radius, SkinModel::ProfileQuadrature{samples, 0.0}).at(0));
  for (double v : values) CHECKED(inRange(v, 1e-6, 1e3, "R(0.5 mm) at 650 nm"));
  std::vector<double> diffs;
  for (std::size_t k = 0; k + 1 < values.size(); ++k)
    diffs.push_back(std::abs(values[k + 1] - values[k]));
  qInfo("R(0.5 mm) at 650 nm: %.10g %.10g %.10g %.10g; differences %.3g %.3g %.3g", values[0],
        values[1], values[2], values[3], diffs[0], diffs[1], diffs[2]);
  for (std::size_t k = 0; k + 1 < diffs.size(); ++k) {
    const QByteArray what = "difference " + num(diffs[k + 1]) + " after " + num(diffs[k]);
    // The trapezoid rule in q is second order: each doubling should cut the change by ≈ 4.
    QVERIFY2(diffs[k + 1] < diffs[k] || diffs[k + 1] < 1e-12 * values.back(), what.constData());
    QVERIFY2(diffs[k + 1] <= 0.5 * diffs[k] || diffs[k + 1] < 1e-12 * values.back(),
             what.constData());
  }
  QVERIFY2(diffs.back() < 0.01 * values.back(), num(diffs.back()).constData());

  // Invalid requests are rejected.
  CHECKED(expectError(
      [&] {
        model.profile(p, k650, radius, SkinModel::ProfileQuadrature{8, 0});
      },
      "samples", "8 q samples"));
  CHECKED(expectError([&] { model.profile(p, kGridSize, radius); }, "index", "index 81"));
  const std::array<double, 1> negative = {-0.1};
  CHECKED(expectError([&] { model.profile(p, k650, negative); }, "radius", "r = -0.1"));
}

void TestSkinModel::hankelAtZeroIsTotal() {
  const PoleOptions fixed{PoleMode::Fixed, 20};
  for (double sigmaA : {0.01, 0.1, 1.0, 10.0}) {
    for (double sigmaS : {1.0, 3.0, 10.0}) {
      const Medium m{sigmaA, sigmaS};
      for (double a : {1.0, skin::boundaryA(1.3), aSkin()}) {
        const QByteArray tag = str(m) + " A " + num(a);
        CHECKED(near(skin::dipoleHankel(m, a, 0.0), skin::dipoleTotal(m, a), 1e-14,
                     ("dipole transform at 0 " + tag).constData()));
        // The transform decreases with frequency and vanishes at high q.
        double previous = skin::dipoleHankel(m, a, 0.0);
        for (double q : {0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 50.0, 200.0}) {
          const double h = skin::dipoleHankel(m, a, q);
          QVERIFY2(h < previous && h >= 0.0, (tag + " q " + num(q) + ": " + num(h)).constData());
          previous = h;
        }
        QVERIFY2(skin::dipoleHankel(m, a, 1e4) < 1e-10, tag.constData());
      }
      for (double d : {0.1, 0.33, 2.0}) {
        const std::array<std::array<double, 2>, 2> faces = {{{aSkin(), 1.0}, {1.0, aSkin()}}};
        for (const auto& [a0, ad] : faces) {
          const QByteArray tag = str(m) + " d " + num(d) + " A0 " + num(a0);
          const SlabTotals h = skin::multipoleHankel(m, d, a0, ad, 0.0, fixed);
          const SlabTotals s = skin::multipoleTotalsBySummation(m, d, a0, ad, fixed);
          CHECKED(near(h.R, s.R, 1e-14, ("multipole R transform at 0, " + tag).constData()));
          CHECKED(near(h.T, s.T, 1e-14, ("multipole T transform at 0, " + tag).constData()));
          // With the default poles, the transform at 0 is the closed-form total.
          const SlabTotals hd = skin::multipoleHankel(m, d, a0, ad, 0.0);
          const SlabTotals c = skin::multipoleTotals(m, d, a0, ad);
          CHECKED(near(hd.R, c.R, 1e-6, ("default-pole R transform at 0, " + tag).constData()));
          CHECKED(near(hd.T, c.T, 1e-6, ("default-pole T transform at 0, " + tag).constData()));
        }
      }
    }
  }
}

void TestSkinModel::configJsonRoundTrip() {
  const SkinModelConfig defaults;
  const nlohmann::json j = defaults.toJson();
  QCOMPARE(QString::fromStdString(j.at("format").get<std::string>()),
           QString("skinstudio-model-config"));
  QCOMPARE(j.at("version").get<int>(), 1);
  const SkinModelConfig back = SkinModelConfig::fromJson(j);
  QVERIFY(back.toJson() == j);
  QCOMPARE(back.hash(), defaults.hash());
  QCOMPARE(SkinModelConfig::defaults().hash(), defaults.hash());
  // Through text, as save() and load() do.
  QCOMPARE(SkinModelConfig::fromJson(nlohmann::json::parse(j.dump(2))).hash(), defaults.hash());
  // Missing keys keep their defaults.
  const nlohmann::json minimal = {{"format", "skinstudio-model-config"}, {"version", 1}};
  QCOMPARE(SkinModelConfig::fromJson(minimal).hash(), defaults.hash());

  const QString hash = QString::fromStdString(defaults.hash());
  QVERIFY2(QRegularExpression("^[0-9a-f]{64}$").match(hash).hasMatch(), hash.toUtf8().data());
  QCOMPARE(QString::fromStdString(defaults.hash()), hash);  // stable

  SkinModelConfig jsb10;
  jsb10.epidermisThicknessMm = 0.25;
  QVERIFY(jsb10.hash() != defaults.hash());
  QVERIFY(SkinModelConfig::fromJson(jsb10.toJson()).epidermisThicknessMm == 0.25);

  // Every constant is in the JSON, round trips, and moves the hash.
  int keys = 0;
  const nlohmann::json flat = j.flatten();
  for (const auto& [key, value] : flat.items()) {
    if (key == "/format" || key == "/version") continue;
    nlohmann::json changed = flat;
    if (value.is_number()) {
      const double v = value.get<double>();
      changed[key] = v == 0.0 ? 1e-3 : v * (1.0 - 1e-3);
    } else if (value.is_boolean()) {
      changed[key] = !value.get<bool>();
    } else if (key == "/layers/combination") {
      changed[key] = value == "directional" ? "symmetric-dj05" : "directional";
    } else if (key == "/diffusion/poles") {
      changed[key] = "adaptive";
    } else {
      QFAIL(("unexpected key " + key).c_str());
    }
    const QByteArray what = QByteArray::fromStdString(key);
    SkinModelConfig c;
    const QString error = errorOf([&] { c = SkinModelConfig::fromJson(changed.unflatten()); });
    QVERIFY2(error.isEmpty(), (what + ": " + error.toUtf8()).constData());
    QVERIFY2(c.hash() != defaults.hash(), ("hash ignores " + what).constData());
    QVERIFY2(c.toJson().flatten().at(key) == changed.at(key), ("round trip of " + what).data());
    ++keys;
  }
  QVERIFY2(keys >= 32, QByteArray::number(keys).constData());

  // save() then load() through a file.
  QTemporaryDir dir;
  QVERIFY(dir.isValid());
  SkinModelConfig custom;
  custom.epidermisThicknessMm = 0.25;
  const LayerCombination other = defaults.combination == LayerCombination::Directional
                                     ? LayerCombination::SymmetricDj05
                                     : LayerCombination::Directional;
  custom.combination = other;
  custom.entranceFresnel = true;
  custom.poleMode = PoleMode::Fixed;
  custom.polePairs = 12;
  custom.oxygenation = 0.7;
  const std::filesystem::path path = dir.filePath("model.json").toStdString();
  custom.save(path);
  const SkinModelConfig loaded = SkinModelConfig::load(path);
  QVERIFY(loaded.toJson() == custom.toJson());
  QCOMPARE(loaded.hash(), custom.hash());
  QVERIFY(loaded.combination == other);
  QVERIFY(loaded.poleMode == PoleMode::Fixed && loaded.polePairs == 12);
  QVERIFY(loaded.entranceFresnel && loaded.epidermisThicknessMm == 0.25);
  // Saving again replaces the file.
  defaults.save(path);
  QCOMPARE(SkinModelConfig::load(path).hash(), defaults.hash());

  // Files that do not exist or are not JSON are rejected, naming the file.
  const std::filesystem::path bad = dir.filePath("broken.json").toStdString();
  std::ofstream(bad, std::ios::binary) << "{ \"format\": ";
  CHECKED(expectError([&] { SkinModelConfig::load(bad); }, "broken\\.json", "malformed file"));
  const std::filesystem::path missing = dir.filePath("missing.json").toStdString();
  CHECKED(expectError([&] { SkinModelConfig::load(missing); }, "missing\\.json", "missing file"));
}

void TestSkinModel::configJsonRejects_data() {
  QTest::addColumn<QByteArray>("patch");  // JSON merge patch applied to the defaults' JSON
  QTest::addColumn<QString>("pattern");   // what the message must name
  QTest::newRow("unknown nested key")
      << QByteArray(R"({"layers": {"thickness": 0.3}})") << "layers[./]thickness";
  QTest::newRow("unknown top-level key") << QByteArray(R"({"colour": 1})") << "colour";
  QTest::newRow("number as string")
      << QByteArray(R"({"layers": {"epidermis_thickness_mm": "0.33"}})")
      << "layers\\.epidermis_thickness_mm";
  QTest::newRow("bool for a number")
      << QByteArray(R"({"hemoglobin": {"oxygenation": true}})") << "hemoglobin\\.oxygenation";
  QTest::newRow("number for a bool")
      << QByteArray(R"({"layers": {"entrance_fresnel": 1}})") << "layers\\.entrance_fresnel";
  QTest::newRow("number for a name")
      << QByteArray(R"({"layers": {"combination": 2}})") << "layers\\.combination";
  QTest::newRow("unknown combination")
      << QByteArray(R"({"layers": {"combination": "kubelka"}})") << "kubelka";
  QTest::newRow("section not an object") << QByteArray(R"({"layers": 5})") << "layers";
  QTest::newRow("document not an object") << QByteArray(R"([1, 2])") << "object";
  QTest::newRow("wrong format") << QByteArray(R"({"format": "skinstudio-lut"})") << "format";
  QTest::newRow("format not a string") << QByteArray(R"({"format": 5})") << "format";
  QTest::newRow("missing format") << QByteArray(R"({"format": null})") << "format";
  QTest::newRow("wrong version") << QByteArray(R"({"version": 2})") << "version";
  QTest::newRow("version as string") << QByteArray(R"({"version": "1"})") << "version";
  QTest::newRow("version not integer") << QByteArray(R"({"version": 1.5})") << "version";
  QTest::newRow("missing version") << QByteArray(R"({"version": null})") << "version";
  QTest::newRow("negative thickness")
      << QByteArray(R"({"layers": {"epidermis_thickness_mm": -0.1}})")
      << "layers\\.epidermis_thickness_mm";
  QTest::newRow("zero thickness") << QByteArray(R"({"layers": {"epidermis_thickness_mm": 0}})")
                                  << "layers\\.epidermis_thickness_mm";
  QTest::newRow("oxygenation 1.5")
      << QByteArray(R"({"hemoglobin": {"oxygenation": 1.5}})") << "hemoglobin\\.oxygenation";
  QTest::newRow("negative oxygenation")
      << QByteArray(R"({"hemoglobin": {"oxygenation": -0.1}})") << "hemoglobin\\.oxygenation";
  QTest::newRow("zero index") << QByteArray(R"({"layers": {"eta_outside": 0}})")
                              << "layers\\.eta_outside";
  QTest::newRow("pole tolerance 1")
      << QByteArray(R"({"diffusion": {"pole_tolerance": 1}})") << "diffusion\\.pole_tolerance";
  QTest::newRow("empty Cm range") << QByteArray(R"({"ranges": {"cm_min": 0.6}})")
                                  << "ranges\\.cm_min";
  // Issue 24 item 11: every index ratio must lie where the diffuse-Fresnel fit holds.
  QTest::newRow("eta_epidermis 5")
      << QByteArray(R"({"layers": {"eta_epidermis": 5}})")
      << "layers\\.eta_epidermis / layers\\.eta_outside = 5 is outside \\[0\\.45, 2\\.3\\]"
         ".*diffuse-Fresnel";
  QTest::newRow("eta_epidermis 10") << QByteArray(R"({"layers": {"eta_epidermis": 10}})")
                                    << "layers\\.eta_epidermis.*= 10 is outside";
  QTest::newRow("eta_outside 1e-300")
      << QByteArray(R"({"layers": {"eta_outside": 1e-300}})")
      << "layers\\.eta_epidermis / layers\\.eta_outside = 1\\.4e\\+300 is outside";
  QTest::newRow("top ratio just above the fit")
      << QByteArray(R"({"layers": {"eta_epidermis": 2.31, "eta_dermis": 2.31}})")
      << "layers\\.eta_epidermis / layers\\.eta_outside = 2\\.31 is outside";
  QTest::newRow("top ratio just below the fit")
      << QByteArray(R"({"layers": {"eta_outside": 3.12}})") << "layers\\.eta_outside = 0\\.448";
  QTest::newRow("dermis far denser")
      << QByteArray(R"({"layers": {"eta_dermis": 3.2}})")
      << "layers\\.eta_(epidermis / layers\\.eta_dermis|dermis / layers\\.eta_epidermis)";
  QTest::newRow("dermis far lighter")
      << QByteArray(R"({"layers": {"eta_dermis": 0.6}})")
      << "layers\\.eta_(epidermis / layers\\.eta_dermis|dermis / layers\\.eta_epidermis)";
  // No absorption anywhere in the box: the LUT's log σa grid and the diffusion limit break.
  QTest::newRow("no baseline absorption")
      << QByteArray(R"({"baseline": {"a": 0, "b": 0}, "ranges": {"cm_min": 0, "ch_min": 0}})")
      << "baseline\\.a = 0";
  QTest::newRow("baseline width 0")
      << QByteArray(R"({"baseline": {"width_nm": 0}})") << "baseline\\.width_nm";
  QTest::newRow("pole tolerance 1e-300")
      << QByteArray(R"({"diffusion": {"pole_tolerance": 1e-300}})")
      << "diffusion\\.pole_tolerance = 1e-300";
}

void TestSkinModel::configJsonRejects() {
  QFETCH(QByteArray, patch);
  QFETCH(QString, pattern);
  nlohmann::json j = SkinModelConfig{}.toJson();
  j.merge_patch(nlohmann::json::parse(patch.toStdString()));
  CHECKED(expectError([&] { SkinModelConfig::fromJson(j, "test-config.json"); }, pattern,
                      "fromJson " + patch));
}

void TestSkinModel::configJsonPoles_data() {
  QTest::addColumn<QByteArray>("poles");  // JSON value of "diffusion.poles"
  QTest::addColumn<bool>("accepted");
  QTest::addColumn<int>("mode");
  QTest::addColumn<int>("pairs");
  QTest::newRow("infinite") << QByteArray(R"("infinite")") << true
                            << static_cast<int>(PoleMode::Infinite) << 0;
  QTest::newRow("adaptive") << QByteArray(R"("adaptive")") << true
                            << static_cast<int>(PoleMode::Adaptive) << 0;
  QTest::newRow("12") << QByteArray("12") << true << static_cast<int>(PoleMode::Fixed) << 12;
  QTest::newRow("0") << QByteArray("0") << true << static_cast<int>(PoleMode::Fixed) << 0;
  QTest::newRow("-1") << QByteArray("-1") << false << 0 << 0;
  QTest::newRow("many") << QByteArray(R"("many")") << false << 0 << 0;
  QTest::newRow("2.5") << QByteArray("2.5") << false << 0 << 0;
  QTest::newRow("true") << QByteArray("true") << false << 0 << 0;
  QTest::newRow("Infinite") << QByteArray(R"("Infinite")") << false << 0 << 0;
  // Issue 24 items 2 and 10: a count is bounded and never wraps.
  QTest::newRow("20000") << QByteArray("20000") << true << static_cast<int>(PoleMode::Fixed)
                         << 20000;
  QTest::newRow("20001") << QByteArray("20001") << false << 0 << 0;
  QTest::newRow("2e9 as an integer") << QByteArray("2000000000") << false << 0 << 0;
  QTest::newRow("2^32 + 1") << QByteArray("4294967297") << false << 0 << 0;
  QTest::newRow("2^64 + 1") << QByteArray("18446744073709551617") << false << 0 << 0;
  QTest::newRow("2e9") << QByteArray("2e9") << false << 0 << 0;
}

void TestSkinModel::configJsonPoles() {
  QFETCH(QByteArray, poles);
  QFETCH(bool, accepted);
  QFETCH(int, mode);
  QFETCH(int, pairs);
  nlohmann::json j = SkinModelConfig{}.toJson();
  const nlohmann::json value = nlohmann::json::parse(poles.toStdString());
  j["diffusion"]["poles"] = value;
  if (!accepted) {
    CHECKED(
        expectError([&] { SkinModelConfig::fromJson(j); }, "diffusion\\.poles", "poles " + poles));
    return;
  }
  SkinModelConfig c;
  const QString error = errorOf([&] { c = SkinModelConfig::fromJson(j); });
  QVERIFY2(error.isEmpty(), error.toUtf8().constData());
  QCOMPARE(static_cast<int>(c.poleMode), mode);
  if (c.poleMode == PoleMode::Fixed) QCOMPARE(c.polePairs, pairs);
  QVERIFY(c.toJson().at("diffusion").at("poles") == value);
  // The choice reaches the model: with enough poles every mode gives the default reflectance.
  if (c.poleMode != PoleMode::Fixed || c.polePairs >= 10) {
    const SkinModel model(c, WavelengthGrid{});
    for (const SkinParameters& p : {SkinParameters{}, SkinParameters{0.002, 0.0, 0.003, 0.0}}) {
      const std::vector<double> r = model.reflectance(p);
      const std::vector<double> reference = defaultModel().reflectance(p);
      for (std::size_t i = 0; i < kGridSize; ++i)
        CHECKED(near(r[i], reference[i], 1e-6, ("poles " + poles + " " + str(p)).constData()));
    }
  }
}

void TestSkinModel::fresnelFitRange() {
  // Issue 24 item 11: the Egan & Hilgeman fits reach Fdr = 1 at η = 3.848 and η = 0.260 (A turns
  // infinite, then negative: η = 5 gave R = -0.246). They are used where A stays within 2 % of
  // the exact hemispherical mean: [0.45, 2.3]. Both ends are accepted and hold that promise.
  for (double eta : {0.45, 0.5, 0.7, 0.9, 1.1, 1.4, 2.0, 2.3}) {
    const double fit = skin::fresnelDiffuseReflectance(eta);
    const double exact = exactDiffuseFresnel(eta);
    const double aFit = skin::boundaryA(eta), aExact = (1.0 + exact) / (1.0 - exact);
    CHECKED(nearRel(aFit, aExact, 0.02, ("A(" + num(eta) + ") against the exact mean").data()));
    CHECKED(near(fit, exact, 0.01, ("Fdr(" + num(eta) + ") against the exact mean").data()));
  }
  // A little outside (the 2 % points are 0.445 and 2.33), the fit is off by more than that.
  for (double eta : {0.44, 2.35}) {
    const double exact = exactDiffuseFresnel(eta);
    const double fit =
        eta < 1 ? -0.4399 + 0.7099 / eta - 0.3319 / (eta * eta) + 0.0636 / (eta * eta * eta)
                : -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
    const double departure = (1.0 + fit) / (1.0 - fit) * (1.0 - exact) / (1.0 + exact) - 1.0;
    QVERIFY2(departure > 0.02, ("A departs by " + num(departure) + " at " + num(eta)).data());
  }
  for (double eta : {0.44, 0.26, 0.1, 1e-300, 2.31, 3.9, 5.0, 10.0, 1e300}) {
    const QByteArray what = "eta = " + num(eta);
    CHECKED(expectError([&] { skin::fresnelDiffuseReflectance(eta); },
                        QRegularExpression::escape("= " + QString::number(eta, 'g', 10) +
                                                   " is outside [0.45, 2.3] where the "
                                                   "diffuse-Fresnel fit holds"),
                        "Fdr " + what));
    CHECKED(expectError([&] { skin::boundaryA(eta); }, "diffuse-Fresnel", "A " + what));
  }
  // The dipole and the slab with the largest and smallest accepted η stay physical.
  for (double eta : {0.45, 2.3}) {
    const double a = skin::boundaryA(eta);
    for (const Medium& m : {Medium{1e-4, 3.0}, Medium{0.05, 3.0}, Medium{10.0, 2.0}}) {
      const QByteArray tag = "eta " + num(eta) + " " + str(m);
      CHECKED(inRange(skin::dipoleTotal(m, a), 0.0, 1.0, "dipole " + tag));
      CHECKED(validSlab(skin::multipoleTotals(m, 0.33, a, a), "slab " + tag));
      CHECKED(validSlab(skin::multipoleTotals(m, 0.33, a, 1.0), "slab, matched far face " + tag));
    }
  }
}

void TestSkinModel::configRangeEndsGiveSaneSpectra_data() {
  QTest::addColumn<QByteArray>("patch");
  // The largest and smallest accepted index ratios at each face, and the least absorbing tissue.
  QTest::newRow("top ratio 2.3") << QByteArray(R"({"layers": {"eta_epidermis": 2.3,
                                      "eta_dermis": 2.3}})");
  QTest::newRow("top ratio 0.45") << QByteArray(R"({"layers": {"eta_outside": 3.1111111111}})");
  // The epidermis-dermis face is seen from both sides: its ratio r and 1/r both in range.
  QTest::newRow("epidermis / dermis 0.45")
      << QByteArray(R"({"layers": {"eta_dermis": 3.1111111111}})");
  QTest::newRow("dermis / epidermis 0.45") << QByteArray(R"({"layers": {"eta_dermis": 0.63}})");
  QTest::newRow("baseline a 1e-9, b 0")
      << QByteArray(R"({"baseline": {"a": 1e-9, "b": 0}, "ranges": {"cm_min": 0, "ch_min": 0}})");
}

void TestSkinModel::configRangeEndsGiveSaneSpectra() {
  QFETCH(QByteArray, patch);
  nlohmann::json j = SkinModelConfig{}.toJson();
  j.merge_patch(nlohmann::json::parse(patch.toStdString()));
  SkinModelConfig config;
  const QString error = errorOf([&] { config = SkinModelConfig::fromJson(j, "ends.json"); });
  QVERIFY2(error.isEmpty(), error.toUtf8().constData());
  for (LayerCombination combination : kCombinations) {
    config.combination = combination;
    const SkinModel model(config, WavelengthGrid{});
    const auto& c = model.config();
    for (const SkinParameters& p : {SkinParameters{}, SkinParameters{c.cm.min, 0.0, c.ch.min, 0.0},
                                    SkinParameters{c.cm.max, 1.0, c.ch.max, c.che.max}}) {
      const std::vector<double> r = model.reflectance(p);
      for (std::size_t i = 0; i < kGridSize; ++i)
        CHECKED(inRange(r[i], 0.0, 1.0, patch + " " + nameOf(combination) + " " + str(p)));
    }
    // The tabulated path (LUT builds) too: its log σa grid needs σa > 0 at every corner.
    const skin::TabulatedSkinModel fast(model, 64);
    const std::vector<double> r = fast.reflectance({c.cm.min, 0.0, c.ch.min, 0.0});
    for (std::size_t i = 0; i < kGridSize; ++i)
      CHECKED(inRange(r[i], 0.0, 1.0, "tabulated " + patch + " " + nameOf(combination)));
  }
}

void TestSkinModel::configFormulaOverflowIsRejected_data() {
  QTest::addColumn<QByteArray>("patch");
  QTest::addColumn<QString>("pattern");
  // Finite constants whose spectra overflow on the grid: an error naming the key, never a NaN.
  QTest::newRow("eumelanin exponent 300")
      << QByteArray(R"({"melanin": {"eumelanin_exponent": 300}})")
      << "melanin\\.eumelanin_exponent";
  QTest::newRow("pheomelanin K 1e308, exponent 1")
      << QByteArray(R"({"melanin": {"pheomelanin_K": 1e308, "pheomelanin_exponent": 1}})")
      << "melanin\\.pheomelanin";
  QTest::newRow("baseline centre far above the grid")
      << QByteArray(R"({"baseline": {"c_nm": 1e6}})") << "baseline\\.c_nm";
  QTest::newRow("haemoglobin 1e308 g/L")
      << QByteArray(R"({"hemoglobin": {"grams_per_litre": 1e308}})")
      << "hemoglobin\\.grams_per_litre";
  QTest::newRow("Mie exponent 300")
      << QByteArray(R"({"scattering": {"mie_exponent": 300}})") << "scattering\\.mie_exponent";
  QTest::newRow("dermis factor 1e308")
      << QByteArray(R"({"scattering": {"dermis_factor": 1e308}})") << "scattering\\.dermis_factor";
}

void TestSkinModel::configFormulaOverflowIsRejected() {
  QFETCH(QByteArray, patch);
  QFETCH(QString, pattern);
  nlohmann::json j = SkinModelConfig{}.toJson();
  j.merge_patch(nlohmann::json::parse(patch.toStdString()));
  // Either the configuration or the model built from it refuses; nothing returns a NaN.
  CHECKED(expectError(
      [&] {
        const SkinModel model(SkinModelConfig::fromJson(j, "overflow.json"), WavelengthGrid{});
        for (double v : model.reflectance(SkinParameters{}))
          if (!std::isfinite(v)) return;  // no error: the check below reports it
      },
      pattern, "overflow " + patch));
}

void TestSkinModel::adaptivePolesAtVanishingAbsorption() {
  // Issue 24 item 12: the adaptive sum at σa → 0 needs more pairs than its cap; it returned
  // R 1.0 / T 0.0 (closed form 0.5 / 0.5) with only a flag. It is now the right value or an error
  // that says what to use instead.
  const double a = aSkin();
  for (double sigmaA : {1e-300, 1e-12}) {
    const Medium m{sigmaA, 2.0};
    const QByteArray tag = str(m);
    const SlabTotals closed = skin::multipoleTotals(m, 1.0, a, a);
    CHECKED(validSlab(closed, "closed form " + tag));
    CHECKED(expectError(
        [&] { skin::multipoleTotals(m, 1.0, a, a, PoleOptions{PoleMode::Adaptive}); },
        "adaptive pole sum.*sigma_a = " +
            QRegularExpression::escape(QString::number(sigmaA, 'g', 10)) + ".*pairs.*\"infinite\"",
        "adaptive " + tag));
  }
  // Where the sum fits under the cap it equals the closed form; near the cap too.
  for (double sigmaA : {1e-3, 1e-6, 1e-8}) {
    const Medium m{sigmaA, 2.0};
    SlabDiagnostics diag;
    const SlabTotals closed = skin::multipoleTotals(m, 1.0, a, a);
    const SlabTotals adaptive =
        skin::multipoleTotals(m, 1.0, a, a, PoleOptions{PoleMode::Adaptive}, &diag);
    CHECKED(near(adaptive.R, closed.R, 1e-6, ("adaptive R " + str(m)).constData()));
    CHECKED(near(adaptive.T, closed.T, 1e-6, ("adaptive T " + str(m)).constData()));
    QVERIFY2(diag.pairs >= 1 && diag.pairs <= 200000, num(diag.pairs).constData());
  }
}

void TestSkinModel::closedFormAtTinyAbsorption() {
  // The closed form tends to the exact σa = 0 limit as O(σtr): between 1e-16 and 1e-30 mm⁻¹ it
  // must agree with that limit to 1e-7 (the differences of exponentials near 1 are taken with
  // expm1, so no digits are lost to cancellation), and keep R + T = α'.
  for (double sigmaS : {0.5, 2.0, 30.0})
    for (double d : {0.05, 1.0, 20.0}) {
      const double a = aSkin();
      const SlabTotals limit = skin::multipoleTotals({0.0, sigmaS}, d, a, 1.0);
      for (double sigmaA : {1e-16, 1e-18, 1e-20, 1e-22, 1e-24, 1e-26, 1e-30, 1e-300}) {
        const Medium m{sigmaA, sigmaS};
        const QByteArray tag = str(m) + " d " + num(d);
        const SlabTotals s = skin::multipoleTotals(m, d, a, 1.0);
        CHECKED(near(s.R, limit.R, 1e-7, ("R against the sigma_a = 0 limit, " + tag).constData()));
        CHECKED(near(s.T, limit.T, 1e-7, ("T against the sigma_a = 0 limit, " + tag).constData()));
        CHECKED(near(s.R + s.T, m.albedo(), 1e-9, ("R + T = albedo, " + tag).constData()));
      }
    }
}

void TestSkinModel::profileRequestBounds() {
  // Issue 24 item 16: the quadrature size and the radii are bounded where the computation holds.
  const SkinModel& model = defaultModel();
  const SkinParameters p{};
  const std::array<double, 1> far = {1000.0};
  const std::vector<double> atLimit =
      model.profile(p, k650, far, SkinModel::ProfileQuadrature{1024, 0});
  CHECKED(inRange(atLimit.at(0), 0.0, 1e-6, "R(1000 mm)"));
  for (double r : {1000.001, 1e6, 1e308}) {
    const std::array<double, 1> radius = {r};
    CHECKED(expectError(
        [&] {
          model.profile(p, k650, radius, SkinModel::ProfileQuadrature{1024, 0});
        },
        QRegularExpression::escape("profile radius " + QString::number(r, 'g', 10) +
                                   " mm is above 1000 mm"),
        "r = " + num(r)));
  }
  const std::array<double, 1> radius = {0.5};
  CHECKED(expectError(
      [&] {
        model.profile(p, k650, radius, SkinModel::ProfileQuadrature{(1 << 19) + 1, 0});
      },
      "524289 q samples.*524288", "q samples 2^19 + 1"));
}

QTEST_APPLESS_MAIN(TestSkinModel)
#include "test_skin_model.moc"

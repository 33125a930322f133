// Rig calibration (paper Appendix A and C): chart detection and sampling, the response fit, the
// D65 metamer and illuminant recovery, on simulated charts with known answers, at their extremes.
#include <QTemporaryDir>
#include <QtTest>
#include <random>

#include "core/calib/calibration.h"
#include "core/calib/chart.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "core/calib/response.h"
#include "core/color/colorimetry.h"
#include "core/sim/sim_output.h"
#include "core/util/atomic_file.h"
#include "core/util/sha256.h"
#include "core/workflows/calibrate_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::test;

namespace {

const SkinModel& model() {
  static const SkinModel m;
  return m;
}

// A chart shot filling a w × h frame under W57, with the given extra effects.
SimResult chartShot(int w, int h, std::set<Effect> extra = {}, double whiteLevel = 0.8) {
  Scene s;
  s.lighting = "W57=1";
  s.effects = {Effect::ColorChecker};
  s.effects.insert(extra.begin(), extra.end());
  s.renderMethod = "exact";
  s.camera.whiteLevel = whiteLevel;
  return simulate(s, model(), MapBundle::create(w, h));
}

// The flat value of patch i in a noiseless render, read at the patch centre.
Vec3 patchTruth(const SimResult& r, int i) {
  const int cell = r.chart["cell"], x0 = r.chart["x"], y0 = r.chart["y"];
  const std::size_t p = static_cast<std::size_t>(y0 + (i / 6) * cell + cell / 2) *
                            static_cast<std::size_t>(r.shots[0].image.width) +
                        static_cast<std::size_t>(x0 + (i % 6) * cell + cell / 2);
  return {r.shots[0].image.at(p, 0), r.shots[0].image.at(p, 1), r.shots[0].image.at(p, 2)};
}

// The centres of patches 1, 6, 24, 19 as the simulator draws them: each cell has a dark border
// of cell/8 on its top and left, so the coloured square's centre is offset by half of that.
std::array<double, 8> truthCorners(const SimResult& r) {
  const int cellPx = r.chart["cell"];
  const double cell = cellPx, x0 = r.chart["x"], y0 = r.chart["y"];
  const double border = std::max(1, cellPx / 8);
  // Pixel centres at integer coordinates (OpenCV's convention): a square over pixels [a, b)
  // has its centre at (a + b - 1) / 2.
  auto c = [&](int col, int row) {
    return std::pair<double, double>(x0 + col * cell + border + (cell - border - 1) / 2.0,
                                     y0 + row * cell + border + (cell - border - 1) / 2.0);
  };
  const auto a = c(0, 0), b = c(5, 0), d = c(5, 3), e = c(0, 3);
  return {a.first, a.second, b.first, b.second, d.first, d.second, e.first, e.second};
}

std::vector<ResponseShot> modelShots(const RigProfile& rig, const Vec3& gamma,
                                     const std::map<std::string, double>& alpha, double noise) {
  return renderResponseShots(rig, gamma, alpha, noise, 5);
}

const std::map<std::string, double> kAlpha = {{"W27", 1.3}, {"W40", 0.8},   {"W57", 1.0},
                                              {"Red", 0.6}, {"Green", 0.9}, {"Blue", 1.1}};

}  // namespace

class CalibTest : public QObject {
  Q_OBJECT
 private slots:
  // Every options struct names the field and the bad value (one bad value per field group).
  void optionsCheckNamesTheFieldAndValue() {
    auto message = [](auto options) { return errorOf([&] { options.check(); }); };
    QVERIFY(message(ChartOptions{}).isEmpty());
    ChartOptions chart;
    chart.innerFraction = 1.5;
    QVERIFY(message(chart).contains("innerFraction") && message(chart).contains("1.5"));
    chart = {};
    chart.trimFraction = 0.7;
    QVERIFY(message(chart).contains("trimFraction") && message(chart).contains("0.7"));
    chart = {};
    chart.saturationLevel = -2;
    QVERIFY(message(chart).contains("saturationLevel") && message(chart).contains("-2"));

    QVERIFY(message(ResponseOptions{}).isEmpty());
    ResponseOptions response;
    response.blackLevel = 3;
    QVERIFY(message(response).contains("blackLevel") && message(response).contains("3"));
    response = {};
    response.minSignal = 0.95;
    QVERIFY(message(response).contains("minSignal") && message(response).contains("0.95"));
    response = {};
    response.reference = "";
    QVERIFY(message(response).contains("reference"));

    QVERIFY(message(IlluminantOptions{}).isEmpty());
    IlluminantOptions il;
    il.method = "pso";
    QVERIFY(message(il).contains("pso"));
    il = {};
    il.basisSize = 99;
    QVERIFY(message(il).contains("basisSize") && message(il).contains("99"));
    il = {};
    il.method = "ga";
    il.population = 3;
    QVERIFY(message(il).contains("population") && message(il).contains("3"));
    il = {};
    il.gamma = Vec3(1, -1, 1);
    QVERIFY(message(il).contains("gamma") && message(il).contains("-1"));
    il = {};
    il.roughnessScale = 0;
    QVERIFY(message(il).contains("roughnessScale"));

    MetamerOptions metamer;
    metamer.starts = -4;
    QVERIFY(message(metamer).contains("starts") && message(metamer).contains("-4"));

    workflows::CalibrateResponseOptions wr;
    QVERIFY(message(wr).contains("shots"));
    wr.shots = "series";
    wr.response.maxSignal = 0.01;
    QVERIFY(message(wr).contains("maxSignal") && message(wr).contains("0.01"));
    workflows::CalibrateIlluminantOptions wi;
    wi.chart = "chart.exr";
    wi.gamma = Vec3(1, 0, 1);
    QVERIFY(message(wi).contains("gamma"));
    wi.gamma.reset();
    wi.writeRig = "rig.json";
    QVERIFY(message(wi).contains("writeRig"));
    workflows::CalibrateMetamerOptions wm;
    wm.metamer.whiteLevel = 2;
    QVERIFY(message(wm).contains("white level") && message(wm).contains("2"));
    // The fits check before they start.
    ResponseOptions bad;
    bad.fullScale = 0;
    QVERIFY(errorOf([&] { fitResponse({}, RigProfile{}, bad); }).contains("fullScale"));
  }

  // --- chart -------------------------------------------------------------------------------
  void chartDetectedAndSampled() {
    const SimResult r = chartShot(480, 320);
    const ChartSample s = detectChart(r.shots[0].image, {}, "chart.exr");
    QCOMPARE(s.method, std::string("mcc"));
    QCOMPARE(s.patches.size(), std::size_t(24));
    for (int i = 0; i < 24; ++i)
      CHECKED(nearVecRel(s.patches[static_cast<std::size_t>(i)].rgb, patchTruth(r, i), 1e-5,
                         qPrintable(QString("patch %1").arg(i + 1))));
    QCOMPARE(s.saturatedCount(), std::size_t(0));
    // The corners mcc found are the patch centres the simulator placed (within a few pixels: mcc
    // fits the outline, builds differ slightly).
    const auto truth = truthCorners(r);
    for (std::size_t k = 0; k < 8; ++k) CHECKED(near(s.corners[k], truth[k], 5.0, "corner"));
  }

  void chartUpsideDownReadInOrder() {
    SimResult r = chartShot(480, 320);
    Image rotated = r.shots[0].image;  // 180°: pixel p → N-1-p
    const std::size_t n = rotated.pixelCount();
    for (std::size_t p = 0; p < n; ++p)
      for (int c = 0; c < 3; ++c) rotated.at(p, c) = r.shots[0].image.at(n - 1 - p, c);
    const ChartSample s = detectChart(rotated);
    for (int i = 0; i < 24; ++i)
      CHECKED(nearVecRel(s.patches[static_cast<std::size_t>(i)].rgb, patchTruth(r, i), 1e-5,
                         qPrintable(QString("patch %1").arg(i + 1))));
  }

  void chartByCornersMatchesDetection() {
    const SimResult r = chartShot(480, 320, {Effect::Noise});
    const ChartSample byHand = sampleChart(r.shots[0].image, truthCorners(r));
    const ChartSample found = detectChart(r.shots[0].image);
    QCOMPARE(byHand.method, std::string("corners"));
    for (std::size_t i = 0; i < 24; ++i)
      CHECKED(nearVecRel(byHand.patches[i].rgb, found.patches[i].rgb, 5e-3, "corners vs mcc"));
    // Noise: the trimmed mean stays within a few noise standard errors of the truth.
    for (int i = 0; i < 24; ++i)
      CHECKED(nearVecRel(byHand.patches[static_cast<std::size_t>(i)].rgb,
                         patchTruth(chartShot(480, 320), i), 0.02, "noisy patch"));
  }

  void chartSaturatedPatchesFlagged() {
    const SimResult r = chartShot(480, 320, {Effect::Clipping}, 1.6);  // overexposed
    const ChartSample s = sampleChart(r.shots[0].image, truthCorners(r));
    QVERIFY(s.patches[18].saturated);   // white
    QVERIFY(!s.patches[23].saturated);  // black
    QVERIFY(s.saturatedCount() >= 1 && s.saturatedCount() < 24);
  }

  void noChartIsAClearError() {
    Image blank{320, 240, 3, {"R", "G", "B"}, std::vector<float>(320 * 240 * 3, 0.18f), {}};
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 1);
    for (float& v : blank.pixels) v = u(rng);
    const QString e = errorOf([&] { detectChart(blank, {}, "noise.png"); });
    QVERIFY2(e.contains("noise.png") && e.contains("no ColorChecker"), qPrintable(e));
    Image grey{32, 32, 1, {"Y"}, std::vector<float>(32 * 32, 0.5f), {}};
    QVERIFY(errorOf([&] { detectChart(grey, {}, "grey.exr"); }).contains("three colour channels"));
  }

  void chartCornersValidatedAndCsvRoundTrips() {
    QVERIFY(errorOf([] { parseChartCorners("1,2,3"); }).contains("chart corners"));
    QVERIFY(errorOf([] { parseChartCorners("0,0,10,0,20,0,30,0"); }).contains("quadrilateral"));
    // Row by row (1, 6, 19, 24) crosses itself: refused, with the expected order named.
    QVERIFY(errorOf([] { parseChartCorners("0,0,50,0,0,30,50,30"); }).contains("1, 6, 24 and 19"));
    QVERIFY(!throws([] { parseChartCorners("0,0,50,0,50,30,0,30"); }));
    const SimResult r = chartShot(480, 320);
    // Corners that put patches outside the image name the patch.
    auto far = truthCorners(r);
    far[4] += 1000;
    QVERIFY(errorOf([&] { sampleChart(r.shots[0].image, far); }).contains("outside"));
    const ChartSample s = sampleChart(r.shots[0].image, truthCorners(r));
    QTemporaryDir dir;
    const std::filesystem::path csv = dir.filePath("p.csv").toStdString();
    writeFileAtomic(csv, s.toCsv());
    const ChartSample back = readChartCsv(csv);
    for (std::size_t i = 0; i < 24; ++i)
      CHECKED(nearVecRel(back.patches[i].rgb, s.patches[i].rgb, 1e-8, "csv"));
    QCOMPARE(back.saturatedCount(), std::size_t(0));
    // The saturated flag survives the CSV, so a clipped chart is refused from a CSV as well.
    const ChartSample clipped =
        sampleChart(chartShot(480, 320, {Effect::Clipping}, 1.6).shots[0].image, truthCorners(r));
    writeFileAtomic(csv, clipped.toCsv());
    QCOMPARE(readChartCsv(csv).saturatedCount(), clipped.saturatedCount());
    writeFileAtomic(csv, "index,r,g,b\n1,0.1,0.2,0.3\n");
    QVERIFY(errorOf([&] { readChartCsv(csv); }).contains("patch 2 is missing"));
    writeFileAtomic(csv, "index,r,g,b\n25,0.1,0.2,0.3\n");
    QVERIFY(errorOf([&] { readChartCsv(csv); }).contains("p.csv:2"));
  }

  // --- solvers -----------------------------------------------------------------------------
  void lawsonHansonMatchesSubsetEnumeration() {
    std::mt19937_64 rng(11);
    std::normal_distribution<double> g(0, 1);
    for (int trial = 0; trial < 40; ++trial) {
      const int rows = 12, cols = 2 + trial % 6;
      Eigen::MatrixXd A(rows, cols);
      Eigen::VectorXd b(rows);
      for (int i = 0; i < rows; ++i) {
        b[i] = g(rng);
        for (int k = 0; k < cols; ++k) A(i, k) = g(rng);
      }
      const Eigen::VectorXd lh = lawsonHansonNnls(A, b);
      const auto ref = nonNegativeLeastSquares(A, b);
      QVERIFY(lh.minCoeff() >= 0);
      const double rl = (A * lh - b).squaredNorm();
      const double rr = (A * Eigen::Map<const Eigen::VectorXd>(ref.data(), cols) - b).squaredNorm();
      CHECKED(near(rl, rr, 1e-9 * (1 + rr), "NNLS residual"));
    }
    // Two identical columns: still feasible, same residual as with one of them.
    Eigen::MatrixXd A(4, 2);
    A << 1, 1, 2, 2, 3, 3, 4, 4;
    Eigen::VectorXd b(4);
    b << 1, 2, 3, 4.5;
    const Eigen::VectorXd x = lawsonHansonNnls(A, b);
    QVERIFY(x.minCoeff() >= 0);
    CHECKED(near(x.sum(), (A.col(0).dot(b)) / A.col(0).squaredNorm(), 1e-9, "collinear columns"));
  }

  void boundedLmRespectsBoundsAndFindsTheMinimum() {
    // min (x0 - 2)² + (x1 + 1)² with x ≥ 0: the answer is (2, 0).
    auto r = [](const Eigen::VectorXd& x) {
      Eigen::VectorXd out(2);
      out << x[0] - 2, x[1] + 1;
      return out;
    };
    const LmResult res =
        boundedLevenbergMarquardt(r, Eigen::Vector2d(5, 5), Eigen::Vector2d::Zero());
    QVERIFY(res.converged);
    CHECKED(near(res.x[0], 2, 1e-6, "x0"));
    CHECKED(near(res.x[1], 0, 0, "x1 at its bound"));
  }

  // --- response ----------------------------------------------------------------------------
  void responseRecoveredExactly() {
    const RigProfile rig;
    const Vec3 gamma(0.45, 0.5, 0.55);
    const ResponseFit fit = fitResponse(modelShots(rig, gamma, kAlpha, 0), rig);
    CHECKED(nearAll(fit.gamma, gamma, 1e-9, "gamma"));
    for (const auto& [led, a] : kAlpha) CHECKED(near(fit.alpha.at(led), a, 1e-9 * a, led.c_str()));
    QCOMPARE(fit.reference, std::string("W57"));
    QVERIFY(fit.rmsLogResidual < 1e-9);
  }

  void rawGivesUnitGamma() {
    const RigProfile rig;
    const ResponseFit fit = fitResponse(modelShots(rig, {1, 1, 1}, kAlpha, 0.001), rig);
    CHECKED(nearAll(fit.gamma, Vec3(1, 1, 1), 0.01, "RAW gamma"));
  }

  void responseFromRenderedChartSeries() {
    QTemporaryDir dir;
    ChartSeriesSpec spec;
    spec.width = 240;
    spec.height = 160;
    spec.scene.effects = {Effect::Noise, Effect::Clipping, Effect::Response, Effect::Quantisation};
    spec.scene.camera.gamma = {0.5, 0.55, 0.6};
    spec.intensities = {1.0, 0.5};
    spec.alpha = {{"W27", 1.2}, {"Blue", 0.7}};
    const auto manifest = writeChartSeries(dir.filePath("series").toStdString(), spec, model());
    QCOMPARE(manifest["shots"].size(), std::size_t(12));
    std::vector<std::filesystem::path> inputs;
    const auto shots =
        readChartSeries(dir.filePath("series").toStdString(), std::nullopt, {}, &inputs);
    QCOMPARE(inputs.size(), std::size_t(13));  // the manifest and 12 images
    const ResponseFit fit = fitResponse(shots, spec.scene.rig);
    CHECKED(nearAll(fit.gamma, Vec3(0.5, 0.55, 0.6), 0.01, "gamma from images"));
    CHECKED(near(fit.alpha.at("W27"), 1.2, 0.02 * 1.2, "alpha W27"));
    CHECKED(near(fit.alpha.at("Blue"), 0.7, 0.02 * 0.7, "alpha Blue"));
    CHECKED(near(fit.alpha.at("Red"), 1.0, 0.02, "alpha Red"));
    // A changed file is caught by its hash.
    const std::filesystem::path first =
        std::filesystem::path(dir.filePath("series").toStdString()) /
        manifest["shots"][0]["file"].get<std::string>();
    writeImage(first, chartShot(240, 160).shots[0].image);
    QVERIFY(errorOf([&] {
              readChartSeries(dir.filePath("series").toStdString(), std::nullopt);
            }).contains("SHA-256"));
  }

  void responseDegenerateInputs() {
    const RigProfile rig;
    // A missing LED (no W40 shots) is simply not estimated.
    auto alpha = kAlpha;
    alpha.erase("W40");
    const ResponseFit fit = fitResponse(modelShots(rig, {0.5, 0.5, 0.5}, alpha, 0), rig);
    QVERIFY(!fit.alpha.count("W40"));
    CHECKED(near(fit.alpha.at("Red"), 0.6, 1e-8, "Red without W40"));
    // Without the reference LED, the first LED is the reference.
    alpha.erase("W57");
    const ResponseFit noRef = fitResponse(modelShots(rig, {0.5, 0.5, 0.5}, alpha, 0), rig);
    QCOMPARE(noRef.alpha.at(noRef.reference), 1.0);
    CHECKED(near(noRef.alpha.at("Red") / noRef.alpha.at("Blue"), 0.6 / 1.1, 1e-8, "ratio"));
    // An LED whose every patch is saturated is named.
    auto shots = modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0);
    for (auto& s : shots)
      if (s.led == "Green") s.saturated.assign(24, true);
    QVERIFY(errorOf([&] { fitResponse(shots, rig); }).contains("LED Green"));
    // Heavy noise: still finite and near.
    const ResponseFit noisy = fitResponse(modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0.05), rig);
    for (int c = 0; c < 3; ++c)
      QVERIFY(std::isfinite(noisy.gamma[c]) && std::abs(noisy.gamma[c] - 0.5) < 0.15);
    for (const auto& [led, a] : noisy.alpha) QVERIFY2(std::isfinite(a) && a > 0, led.c_str());
    // Values clipped to exactly 0 (blue under the red LED) never reach the log; a zero lower
    // bound is refused.
    auto dark = modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0);
    for (auto& sh : dark)
      for (auto& v : sh.rgb) v[2] = sh.led == "Red" ? 0.0 : v[2];
    ResponseOptions tiny;
    tiny.minSignal = 1e-300;
    const ResponseFit clippedFit = fitResponse(dark, rig, tiny);
    QVERIFY(clippedFit.gamma.allFinite());
    CHECKED(near(clippedFit.alpha.at("Red"), 0.6, 1e-6, "Red with its blue clipped to 0"));
    tiny.minSignal = 0;
    QVERIFY(errorOf([&] { fitResponse(dark, rig, tiny); }).contains("signal range"));
    // Unknown LED, no shots.
    shots[0].led = "UV";
    QVERIFY(errorOf([&] { fitResponse(shots, rig); }).contains("'UV'"));
    QVERIFY(errorOf([&] { fitResponse({}, rig); }).contains("no chart shots"));
  }

  // A series whose values do not change with the drive level or the patch drives γ to its bound:
  // an error, never a converged fit.
  void responseAtItsBoundIsRefused() {
    const RigProfile rig;
    auto uniform = modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0);
    for (auto& s : uniform)
      for (auto& v : s.rgb) v = Vec3(0.5, 0.5, 0.5);
    const QString e = errorOf([&] { fitResponse(uniform, rig); });
    QVERIFY2(e.contains("gamma") && e.contains("lower bound 0.05"), qPrintable(e));
    // One channel alone flat is named.
    auto flatBlue = modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0);
    for (auto& s : flatBlue)
      for (auto& v : s.rgb) v[2] = 0.5;
    QVERIFY(errorOf([&] { fitResponse(flatBlue, rig); }).contains("channel B"));
    // A fit of real data reports no warnings.
    const ResponseFit fit = fitResponse(modelShots(rig, {0.5, 0.5, 0.5}, kAlpha, 0.001), rig);
    QVERIFY(fit.toJson().contains("warnings"));
    QCOMPARE(fit.toJson()["warnings"].size(), std::size_t(0));
  }

  // --- metamer -----------------------------------------------------------------------------
  void metamerIsNonNegativeAndClose() {
    const RigProfile rig;
    MetamerOptions o;
    o.starts = 8;
    const MetamerResult m = fitMetamer(rig, o);
    for (const auto& [led, w] : m.weights) QVERIFY2(w >= 0 && w <= 1, led.c_str());
    QVERIFY(m.meanDeltaE00 < 2.0);
    QVERIFY(m.maxDeltaE00 < 5.0);
    QVERIFY(std::abs(m.cctKelvin - 6504) < 150);
    QVERIFY(m.startsAgreeing >= 1);
    QCOMPARE(m.deltaE00.size(), std::size_t(24));
    // Deterministic with a seed.
    const MetamerResult again = fitMetamer(rig, o);
    for (const auto& [led, w] : m.weights) QCOMPARE(again.weights.at(led), w);
    // The blue mix keeps the white under the headroom and within the blue LED's range.
    QVERIFY(m.mixWhitePeak <= o.headroom + 1e-9);
    QVERIFY(m.recommendedDelta > 0 && m.recommendedDelta <= 1);
    QVERIFY(m.recommendedBlueDrive + m.recommendedDelta * m.drive.at("Blue") <= 1 + 1e-9);
  }

  void metamerSubsetsRankedAsFig19() {
    MetamerOptions o;
    o.starts = 2;
    const auto ranked = rankMetamerSubsets(RigProfile{}, o);
    QCOMPARE(ranked.size(), std::size_t(4));
    for (std::size_t i = 1; i < ranked.size(); ++i)
      QVERIFY(ranked[i - 1].meanDeltaE00 <= ranked[i].meanDeltaE00);
    // Six LEDs can do no worse than any four of them (the subsets are nested in the six).
    double six = 0, best4 = 1e300;
    for (const auto& r : ranked) {
      if (r.leds.size() == 6)
        six = r.objective;
      else
        best4 = std::min(best4, r.objective);
    }
    QVERIFY2(six <= best4 * (1 + 1e-3), qPrintable(QString("%1 vs %2").arg(six).arg(best4)));
  }

  void metamerDegenerateLeds() {
    RigProfile rig;
    rig.leds["W40"] = rig.leds["W57"];  // two identical (collinear) LED spectra
    MetamerOptions o;
    o.starts = 4;
    const MetamerResult m = fitMetamer(rig, o);
    for (const auto& [led, w] : m.weights) QVERIFY2(std::isfinite(w) && w >= 0, led.c_str());
    QVERIFY(m.meanDeltaE00 < 3);
    // One LED alone: a poor but finite metamer.
    o.leds = {"W57"};
    const MetamerResult one = fitMetamer(RigProfile{}, o);
    QCOMPARE(one.weights.at("W57"), 1.0);
    QVERIFY(std::isfinite(one.meanDeltaE00) && one.meanDeltaE00 > 0);
    // Only the camera term, or only the perceptual term.
    o.leds = {kLedNames.begin(), kLedNames.end()};
    o.perceptualWeight = 0;
    QVERIFY(fitMetamer(RigProfile{}, o).cameraRms < 0.05);
    o.perceptualWeight = 1;
    o.cameraWeight = 0;
    QVERIFY(fitMetamer(RigProfile{}, o).meanDeltaE00 < 2);
    o.perceptualWeight = 0;
    QVERIFY(errorOf([&] { fitMetamer(RigProfile{}, o); }).contains("not both 0"));
    RigProfile partial;
    partial.ledIntensities = {{"W57", 1.0}, {"Red", 0.6}};
    o.perceptualWeight = 1;
    QVERIFY(errorOf([&] { fitMetamer(partial, o); }).contains("only 2 of the 6"));
    o.leds = {"Amber"};
    QVERIFY(errorOf([&] { fitMetamer(RigProfile{}, o); }).contains("'Amber'"));
  }

  // An LED listed twice cannot be told from itself; weights that overflow the objective are
  // refused; proportional LED spectra are flagged in the result's warnings.
  void metamerUnidentifiableIsRefusedOrFlagged() {
    MetamerOptions o;
    o.starts = 2;
    o.leds = {"W57", "Red", "W57"};
    QVERIFY(errorOf([&] { fitMetamer(RigProfile{}, o); }).contains("'W57' is listed twice"));
    o.leds = {kLedNames.begin(), kLedNames.end()};
    o.cameraWeight = 1e300;
    QVERIFY(errorOf([&] { fitMetamer(RigProfile{}, o); }).contains("w_c = 1e+300"));
    o.cameraWeight = 100;
    o.perceptualWeight = kInf;
    QVERIFY(errorOf([&] { fitMetamer(RigProfile{}, o); }).contains("w_h = inf"));
    o.perceptualWeight = 1e6;  // the largest accepted
    const MetamerResult heavy = fitMetamer(RigProfile{}, o);
    QVERIFY(std::isfinite(heavy.objective) && heavy.meanDeltaE00 < 3);
    o.perceptualWeight = 1;
    const MetamerResult plain = fitMetamer(RigProfile{}, o);
    QCOMPARE(plain.toJson()["warnings"].size(), std::size_t(0));
    RigProfile twins;
    twins.leds["W40"] = twins.leds["W57"];
    const auto warnings = fitMetamer(twins, o).toJson()["warnings"];
    QCOMPARE(warnings.size(), std::size_t(1));
    const std::string w = warnings[0].get<std::string>();
    QVERIFY2(w.find("W40") != std::string::npos && w.find("W57") != std::string::npos, w.c_str());
  }

  // --- illuminant --------------------------------------------------------------------------
  void illuminantKnownCameraBothMethods() {
    const RigProfile rig;
    const WavelengthGrid g = IlluminantOptions{}.grid;
    const Spectrum truth = rig.broadbandSpectrum(g);
    const auto css = cameraSensitivities(CameraModel::load(rig.camera, g));
    const auto patches = renderChartPatches(truth, css, {1, 1, 1}, 0, 1);
    for (const std::string method : {"basis", "ga"}) {
      IlluminantOptions o;
      o.method = method;
      o.camera = rig.camera;
      o.generations = 150;
      const IlluminantResult r = recoverIlluminant(patches, o);
      const IlluminantScore s = scoreIlluminant(r.spectrum, truth);
      QVERIFY2(s.chromaticityError < 0.01, qPrintable(QString::fromStdString(method) + " xy " +
                                                      QString::number(s.chromaticityError)));
      QVERIFY2(s.meanDeltaE00 < 0.6, qPrintable(QString::fromStdString(method) + " dE " +
                                                QString::number(s.meanDeltaE00)));
      QVERIFY(*std::min_element(r.spectrum.values.begin(), r.spectrum.values.end()) >= 0);
      QCOMPARE(*std::max_element(r.spectrum.values.begin(), r.spectrum.values.end()), 1.0);
      QVERIFY(r.determinableAt1Percent >= 5 && r.determinableAt1Percent <= 15);
    }
  }

  void illuminantGammaDecodedAndLutherFits() {
    const WavelengthGrid g = IlluminantOptions{}.grid;
    const Spectrum truth = loadIlluminant("A", g);
    Mat3 M;
    M << 0.9, 0.35, -0.05, 0.15, 1.0, 0.0, 0.0, 0.05, 1.0;
    const Eigen::Matrix<double, 3, Eigen::Dynamic> css = M * colourMatching(g);
    const auto patches = renderChartPatches(truth, css, {0.5, 0.5, 0.5}, 0, 1);
    IlluminantOptions o;
    o.gamma = {0.5, 0.5, 0.5};
    const IlluminantResult r = recoverIlluminant(patches, o);
    QVERIFY2(r.rmsResidual < 0.01, qPrintable(QString::number(r.rmsResidual)));
    // The Luther camera's M reproduces the chart: the fit explains the data, whatever light
    // it settles on within the chart's ambiguity (docs/calibration.md).
    QVERIFY(std::isfinite(r.lutherMatrix.sum()));
  }

  void illuminantDeterministicAndStableUnderNoise() {
    const WavelengthGrid g = IlluminantOptions{}.grid;
    const RigProfile rig;
    const auto css = cameraSensitivities(CameraModel::load(rig.camera, g));
    const auto patches = renderChartPatches(rig.broadbandSpectrum(g), css, {1, 1, 1}, 0.05, 3);
    IlluminantOptions o;
    o.method = "ga";
    o.camera = rig.camera;
    o.generations = 40;
    o.seed = 9;
    const IlluminantResult a = recoverIlluminant(patches, o), b = recoverIlluminant(patches, o);
    QVERIFY(a.spectrum.values == b.spectrum.values);
    o.seed = 10;
    QVERIFY(recoverIlluminant(patches, o).spectrum.values != a.spectrum.values);
    o.method = "basis";
    const IlluminantResult c = recoverIlluminant(patches, o);
    for (double v : c.spectrum.values) QVERIFY(std::isfinite(v) && v >= 0);
  }

  void illuminantBadInputs() {
    std::vector<Vec3> patches(24, Vec3(0.5, 0.5, 0.5));
    IlluminantOptions o;
    QVERIFY(errorOf([&] {
              recoverIlluminant({patches.begin(), patches.end() - 1}, o);
            }).contains("24"));
    patches[18] = Vec3::Zero();
    QVERIFY(errorOf([&] { recoverIlluminant(patches, o); }).contains("white patch"));
    patches[18] = Vec3(0.8, 0.8, 0.8);
    patches[3][1] = kNaN;
    QVERIFY(errorOf([&] { recoverIlluminant(patches, o); }).contains("patch 4"));
    patches[3][1] = 0.2;
    o.method = "annealing";
    QVERIFY(errorOf([&] { recoverIlluminant(patches, o); }).contains("'annealing'"));
    o.method = "basis";
    o.basisSize = 2;
    QVERIFY(errorOf([&] { recoverIlluminant(patches, o); }).contains("basis size"));
  }

  // A chart whose colours do not span three directions leaves the Luther matrix undetermined
  // (its rows equal): refused with the condition number. Negative values are counted, or refused
  // when they are more than noise.
  void illuminantUnidentifiableIsRefused() {
    const WavelengthGrid g = IlluminantOptions{}.grid;
    IlluminantOptions o;
    const QString grey =
        errorOf([&] { recoverIlluminant(std::vector<Vec3>(24, Vec3(0.5, 0.5, 0.5)), o); });
    QVERIFY2(grey.contains("condition number"), qPrintable(grey));
    std::mt19937_64 rng(3);
    std::normal_distribution<double> noise(0, 0.005);
    std::vector<Vec3> noisyGrey(24);
    for (auto& v : noisyGrey)
      for (int c = 0; c < 3; ++c) v[c] = 0.5 + noise(rng);
    const QString noisy = errorOf([&] { recoverIlluminant(noisyGrey, o); });
    QVERIFY2(noisy.contains("condition number"), qPrintable(noisy));
    // Real charts under a Luther camera are identifiable: daylight, tungsten, the rig's lights.
    const RigProfile rig;
    const auto css = colourMatching(g);
    for (const Spectrum& light : {loadIlluminant("D65", g), loadIlluminant("A", g),
                                  rig.broadbandSpectrum(g), rig.ledSpectrum("W27", g)}) {
      const auto chart = renderChartPatches(light, css, {1, 1, 1}, 0.002, 1);
      const auto sv = recoverIlluminant(chart, o).patchSingularValues;
      QVERIFY2(sv[0] / sv[2] < kMaxPatchCondition / 3, light.name.c_str());
    }
    auto patches = renderChartPatches(loadIlluminant("D65", g), css, {1, 1, 1}, 0, 1);
    const IlluminantResult r = recoverIlluminant(patches, o);
    QCOMPARE(r.toJson()["warnings"].size(), std::size_t(0));
    // Slightly negative (noise around a dark patch): clamped, counted and flagged.
    patches[23] = Vec3(-0.002, 0.01, 0.01);
    const auto flagged = recoverIlluminant(patches, o).toJson();
    QCOMPARE(flagged["negative_values_clamped"].get<int>(), 1);
    QCOMPARE(flagged["warnings"].size(), std::size_t(1));
    // Far below zero: no noise does that; a wrong black level or a broken file.
    patches[23] = Vec3(-0.3, 0.01, 0.01);
    const QString neg = errorOf([&] { recoverIlluminant(patches, o); });
    QVERIFY2(neg.contains("patch 24") && neg.contains("-0.3"), qPrintable(neg));
  }

  // --- rig profile -------------------------------------------------------------------------
  void rigProfileKeepsIntensitiesAndProvenance() {
    RigProfile rig;
    rig.ledIntensities = {{"W57", 1.0}, {"Red", 0.6}};
    QTemporaryDir dir;
    const std::filesystem::path input = dir.filePath("in.txt").toStdString();
    writeFileAtomic(input, "abc");
    rig.provenance.push_back(provenanceEntry(
        "response", workflows::provenanceInputs({input.string()}), {{"k", 1}}, {{"rms", 0.1}}));
    // Warnings of a calibration go into its provenance record, an empty list when there are none.
    QCOMPARE(rig.provenance[0]["warnings"], nlohmann::json::array());
    const auto warned = provenanceEntry("response", nullptr, {}, {}, {"gamma B at its bound"});
    QCOMPARE(warned["warnings"][0].get<std::string>(), std::string("gamma B at its bound"));
    const RigProfile back = RigProfile::fromJson(rig.toJson());
    QCOMPARE(back.ledIntensities.at("Red"), 0.6);
    QCOMPARE(back.provenance[0]["inputs"][0]["sha256"].get<std::string>(),
             std::string("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"));
    QCOMPARE(back.hash(), rig.hash());
    QVERIFY(back.hash() != RigProfile{}.hash());
    auto j = rig.toJson();
    j["led_intensities"]["Red"] = -1;
    QVERIFY(errorOf([&] { RigProfile::fromJson(j, "r.json"); }).contains("led_intensities.Red"));
    j = rig.toJson();
    j["provenance"] = {1, 2};
    QVERIFY(errorOf([&] { RigProfile::fromJson(j, "r.json"); }).contains("provenance"));
  }

  // The metamer workflow as both front ends run it: the rig profile updated, its record naming
  // the profile read with its hash, the file written only when asked.
  void metamerWorkflowRecordsAndWrites() {
    QTemporaryDir dir;
    const std::string in = dir.filePath("rig.json").toStdString();
    const std::string out = dir.filePath("rig-out.json").toStdString();
    RigProfile{}.save(in);
    workflows::CalibrateMetamerOptions o;
    o.metamer.starts = 2;
    o.rankSubsets = false;
    o.rigFile = in;
    const auto kept = workflows::calibrateMetamer(RigProfile::load(in), o);
    QVERIFY(kept.ranking.empty() && !std::filesystem::exists(out));
    o.output = out;
    o.rankSubsets = true;
    const auto r = workflows::calibrateMetamer(RigProfile::load(in), o);
    QCOMPARE(r.ranking.size(), std::size_t(4));
    QCOMPARE(r.metamer.meanDeltaE00, kept.metamer.meanDeltaE00);
    const RigProfile written = RigProfile::load(out);
    QVERIFY(!written.metamerWeights.empty() && written.metamerWeights == r.metamer.weights);
    QCOMPARE(written.blueMixDelta, r.metamer.recommendedDelta);
    const auto& record = written.provenance.back();
    QCOMPARE(record["kind"].get<std::string>(), std::string("metamer"));
    QCOMPARE(record["inputs"][0]["file"].get<std::string>(), in);
    QCOMPARE(record["inputs"][0]["sha256"].get<std::string>(), sha256File(in));
    QCOMPARE(r.toJson()["rig_sha256"].get<std::string>(), r.rig.hash());
  }

  void exposureLightFixesTheExposure() {
    Scene s;
    s.lighting = "W57=0.5";
    s.camera.exposureLight = "W57=1";
    s.effects = {Effect::ColorChecker};
    s.renderMethod = "exact";
    const SimResult half = simulate(s, model(), MapBundle::create(240, 160));
    const ChartSample c = sampleChart(half.shots[0].image, truthCorners(half));
    // The perfect white's green at full W57 is the white level 0.8; patch 19 reflects ~0.9 of it.
    const double white = c.patches[18].rgb[1];
    s.lighting = "W57=1";
    const SimResult full = simulate(s, model(), MapBundle::create(240, 160));
    CHECKED(near(white / sampleChart(full.shots[0].image, truthCorners(full)).patches[18].rgb[1],
                 0.5, 1e-6, "half drive, half signal"));
  }
};

QTEST_GUILESS_MAIN(CalibTest)
#include "test_calib.moc"

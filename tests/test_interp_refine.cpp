// The interp method: the interpolated LUT as a forward model (exact at its entries, derivatives
// that match its values), the bounded refinement on it, and fits with it from the LUT hit or the
// cascade's estimate.
#include <QtTest>
#include <algorithm>
#include <cmath>

#include "core/fit/accuracy.h"
#include "core/fit/fit.h"
#include "core/fit/interp_refine.h"
#include "core/sim/capture.h"
#include "tests/fit_support.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;

namespace {

const Lut& ledLut() {
  return skin::test::smallLedLut();
}

struct Pair {
  MapBundle truth;
  CapturePair shots;
};

const Pair& cleanPair() {
  static const Pair p = [] {
    Pair out{syntheticFitSubject(40), {}};
    out.shots = renderCapturePair(SkinModel{}, RigProfile{}, out.truth, 0.7);
    return out;
  }();
  return p;
}

FitResult fitPair(const Image& broadband, const Image& blueMix, FitOptions o,
                  const JobContext& ctx = {}) {
  o.pixels.whiteLevel = 0.7;
  return fitImages(SkinModel{}, RigProfile{}, ledLut(), broadband, &blueMix, nullptr, o, ctx);
}

double cmError(const MapBundle& fit) {
  return parameterErrors(fit, cleanPair().truth)["Cm_mae"].get<double>();
}

}  // namespace

class InterpRefineTest : public QObject {
  Q_OBJECT
 private slots:
  // At an entry both orders give the entry's features (the interpolant passes through the data).
  void interpolantIsExactAtEntries() {
    const Lut& lut = ledLut();
    for (Interpolation order : {Interpolation::Linear, Interpolation::Cubic}) {
      const InterpolatedLut m(lut, 4, {1, 1, 1, 100}, order);
      for (std::size_t entry : {std::size_t{0}, std::size_t{12345}, lut.entries() - 1}) {
        double f[4];
        m.evaluate(InterpolatedLut::coordinates(lut.parametersAt(entry)), f, nullptr);
        const auto e = lut.featuresAt(entry);
        for (int k = 0; k < 4; ++k)
          QVERIFY2(std::abs(f[k] - (k == 3 ? 100.0 : 1.0) * e[static_cast<std::size_t>(k)]) <
                       1e-6 * (1 + std::abs(f[k])),
                   qPrintable(QString("entry %1 feature %2").arg(entry).arg(k)));
      }
    }
  }

  // The derivatives are those of the interpolant: central differences inside a cell agree.
  void jacobianMatchesDifferences() {
    for (Interpolation order : {Interpolation::Linear, Interpolation::Cubic}) {
      const InterpolatedLut m(ledLut(), 4, {1, 1, 1, 100}, order);
      const std::array<double, 4> x = {0.31, 0.437, 0.29, 0.213};
      double f[4], J[16];
      m.evaluate(x, f, J);
      for (int a = 0; a < 4; ++a) {
        const double h = 1e-7;
        std::array<double, 4> xp = x, xm = x;
        xp[static_cast<std::size_t>(a)] += h;
        xm[static_cast<std::size_t>(a)] -= h;
        double fp[4], fm[4];
        m.evaluate(xp, fp, nullptr);
        m.evaluate(xm, fm, nullptr);
        for (int k = 0; k < 4; ++k) {
          const double numeric = (fp[k] - fm[k]) / (2 * h);
          QVERIFY2(
              std::abs(numeric - J[k * 4 + a]) < 1e-4 * (1 + std::abs(numeric)),
              qPrintable(QString("%1 d f%2 / d x%3: %4 vs %5")
                             .arg(QString::fromStdString(std::string(interpolationName(order))))
                             .arg(k)
                             .arg(a)
                             .arg(J[k * 4 + a])
                             .arg(numeric)));
        }
      }
    }
  }

  // Cubic reproduces data that are linear along βm exactly, as the end extrapolation promises;
  // on the model, it is nearer the truth between entries than multilinear interpolation.
  void cubicIsCloserBetweenEntries() {
    const Lut& lut = ledLut();
    const SkinModel model;
    const TabulatedSkinModel fast(model);
    const LutCondition cond = makeLutCondition("led-sphere", RigProfile{}, model.grid());
    const InterpolatedLut linear(lut, 3, {1, 1, 1, 1}, Interpolation::Linear),
        cubic(lut, 3, {1, 1, 1, 1}, Interpolation::Cubic);
    double errLinear = 0, errCubic = 0;
    std::vector<double> r(model.grid().size());
    std::vector<float> f(cond.features.size());
    for (double betam : {0.05, 0.27, 0.5, 0.73, 0.96})
      for (double che : {0.04, 0.33, 0.58}) {
        // On Cm and Ch entries, between βm and Che entries: only the coarse axes interpolate.
        const SkinParameters p{lut.parametersAt(lut.index(20, 0, 20, 0)).cm, betam,
                               lut.parametersAt(lut.index(20, 0, 20, 0)).ch, che};
        fast.reflectance(p, r);
        cond.evaluate(r, f);
        double a[3], b[3];
        linear.evaluate(InterpolatedLut::coordinates(p), a, nullptr);
        cubic.evaluate(InterpolatedLut::coordinates(p), b, nullptr);
        const Vec3 truth(f[0], f[1], f[2]);
        errLinear += deltaE2000(truth, Vec3(a[0], a[1], a[2]));
        errCubic += deltaE2000(truth, Vec3(b[0], b[1], b[2]));
      }
    QVERIFY2(errCubic < 0.5 * errLinear,
             qPrintable(QString("cubic %1 against linear %2").arg(errCubic).arg(errLinear)));
  }

  // From anywhere in the box, even a corner, the refinement reaches features the model makes and
  // never leaves the box.
  void refinementRecoversAndStaysInTheBox() {
    const Lut& lut = ledLut();
    const InterpolatedLut m(lut, 4, {1, 1, 1, 100}, Interpolation::Cubic);
    const SkinParameters truth{0.0213, 0.377, 0.0461, 0.192};
    double target[4];
    m.evaluate(InterpolatedLut::coordinates(truth), target, nullptr);
    const SkinModel skinModel;
    const auto& c = skinModel.config();
    const std::vector<SkinParameters> starts = {lut.parametersAt(lut.nearestEntry(truth)),
                                                SkinParameters{c.cm.min, 0, c.ch.max, 1},
                                                SkinParameters{c.cm.max, 1, c.ch.min, 0}};
    for (const SkinParameters& start : starts) {
      const InterpRefinement r = refineOnInterpolated(m, target, start, 50);
      QVERIFY(r.parameters.cm >= c.cm.min * (1 - 1e-12) &&
              r.parameters.cm <= c.cm.max * (1 + 1e-12));
      QVERIFY(r.parameters.betam >= c.betam.min && r.parameters.betam <= c.betam.max);
      QVERIFY(r.parameters.ch >= c.ch.min * (1 - 1e-12) &&
              r.parameters.ch <= c.ch.max * (1 + 1e-12));
      QVERIFY(r.parameters.che >= c.che.min && r.parameters.che <= c.che.max);
    }
    const InterpRefinement fromHit =
        refineOnInterpolated(m, target, lut.parametersAt(lut.nearestEntry(truth)), 50);
    QVERIFY2(fromHit.cost < 1e-10, qPrintable(QString("cost %1").arg(fromHit.cost)));
    QVERIFY(std::abs(std::cbrt(fromHit.parameters.cm) - std::cbrt(truth.cm)) < 1e-4);
    QVERIFY(std::abs(std::cbrt(fromHit.parameters.ch) - std::cbrt(truth.ch)) < 1e-4);
    // A target beyond the box's wall ends on the wall, not outside it.
    double beyond[4];
    m.evaluate(InterpolatedLut::coordinates({c.cm.max, 0.5, 0.05, 0.25}), beyond, nullptr);
    beyond[0] -= 5;  // darker than the most melanin makes
    const InterpRefinement wall =
        refineOnInterpolated(m, beyond, lut.parametersAt(lut.nearestEntry(truth)), 50);
    QVERIFY(wall.parameters.cm <= c.cm.max * (1 + 1e-12));
    QVERIFY(wall.cost > 1);
  }

  // On a clean pair interp is more accurate than the LUT hit it starts from, and its maps do not
  // depend on the number of threads.
  void fitFromTheLutHitBeatsTheHit() {
    const Pair& p = cleanPair();
    FitOptions lut;
    const FitResult hit = fitPair(p.shots.broadband, p.shots.blueMix, lut);
    FitOptions interp;
    interp.method = FitMethod::Interp;
    const FitResult refined = fitPair(p.shots.broadband, p.shots.blueMix, interp);
    QVERIFY2(cmError(refined.maps) < 0.6 * cmError(hit.maps),
             qPrintable(QString("Cm MAE %1 against the hit's %2")
                            .arg(cmError(refined.maps))
                            .arg(cmError(hit.maps))));
    QVERIFY(refined.stats.residualMedian < 0.5 * hit.stats.residualMedian);
    QCOMPARE(refined.maps.metadata["method"].get<std::string>(), std::string("interp"));
    QCOMPARE(refined.maps.metadata["start"].get<std::string>(), std::string("lut"));
    QCOMPARE(refined.maps.metadata["interpolation"].get<std::string>(), std::string("cubic"));
    for (int threads : {1, 3}) {
      JobContext ctx;
      ctx.threads = threads;
      const FitResult again = fitPair(p.shots.broadband, p.shots.blueMix, interp, ctx);
      for (const char* ch : {"Cm", "betam", "Ch", "Che", "residual_dE"})
        QVERIFY2(again.maps.channel(ch) == refined.maps.channel(ch),
                 qPrintable(QString("%1 with %2 threads").arg(ch).arg(threads)));
    }
  }

  // From the cascade: pixels left far from their features are searched and refined again, and a
  // fallback distance of 0 sends every pixel there.
  void fitFromTheCascadeFallsBackToTheSearch() {
    const Pair& p = cleanPair();
    NnTrainOptions to;
    to.samples = 400;
    to.train.epochs = 5;
    to.noise = {0, 0};
    auto net =
        std::make_shared<const NnCascade>(trainCascade(SkinModel{}, RigProfile{}, ledLut(), to));
    FitOptions o;
    o.method = FitMethod::Interp;
    o.network = net;
    const FitResult fromNet = fitPair(p.shots.broadband, p.shots.blueMix, o);
    QCOMPARE(fromNet.maps.metadata["start"].get<std::string>(), std::string("nn"));
    QVERIFY(fromNet.stats.searchFallbacks < fromNet.stats.counts.fitted);
    o.fallbackDistance = 0;
    const FitResult all = fitPair(p.shots.broadband, p.shots.blueMix, o);
    QCOMPARE(all.stats.searchFallbacks, all.stats.counts.fitted);
    FitOptions fromLut;
    fromLut.method = FitMethod::Interp;
    const FitResult viaLut = fitPair(p.shots.broadband, p.shots.blueMix, fromLut);
    // Each pixel keeps the better of its two refinements: never worse than the LUT start's.
    QVERIFY(all.stats.residualMedian <= viaLut.stats.residualMedian + 1e-9);
    QVERIFY(cmError(all.maps) <= cmError(viaLut.maps) * 1.05);
  }

  // A colour the model cannot make is fitted to the nearest it can and counted, not hidden.
  void outOfGamutPixelIsReported() {
    const Pair& p = cleanPair();
    Image bb = p.shots.broadband, mix = p.shots.blueMix;
    for (Image* im : {&bb, &mix}) {  // a saturated green patch in both shots
      im->pixels[0] = 0.02f;
      im->pixels[1] = 0.5f;
      im->pixels[2] = 0.02f;
    }
    FitOptions o;
    o.method = FitMethod::Interp;
    const FitResult r = fitPair(bb, mix, o);
    QVERIFY(r.stats.outsideGamut >= 1);
    QVERIFY(r.maps.channel("residual_dE")[0] > FitStats::kOutsideGamutDeltaE);
    const SkinModel skinModel;
    const auto& c = skinModel.config();
    QVERIFY(r.maps.channel("Cm")[0] >= c.cm.min * 0.999f &&
            r.maps.channel("Cm")[0] <= c.cm.max * 1.001f);
    const FitResult clean = fitPair(p.shots.broadband, p.shots.blueMix, o);
    QCOMPARE(clean.stats.outsideGamut, std::size_t{0});
  }

  void optionsAreChecked() {
    FitOptions o;
    o.method = FitMethod::Interp;
    o.fallbackDistance = std::nan("");
    QVERIFY(errorOf([&] { o.check(); }).contains("fallback-distance"));
    QCOMPARE(parseFitMethod("interp"), FitMethod::Interp);
    QCOMPARE(parseInterpolation("linear"), Interpolation::Linear);
    QVERIFY(errorOf([&] { parseInterpolation("quintic"); }).contains("quintic"));
  }
};

QTEST_GUILESS_MAIN(InterpRefineTest)
#include "test_interp_refine.moc"

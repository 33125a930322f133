// The fit's noise-weighted smoothing of the shots: it averages noise away on flat skin, keeps an
// edge that stands well above the noise, leaves masked pixels alone, does not depend on the
// thread count, and checks its options.
#include <QtTest>
#include <cmath>
#include <random>

#include "core/fit/denoise.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;

namespace {

// A w × h decoded shot: left half at `left`, right half at `right` (relative to the white), with
// the noise model's noise added (seeded).
DecodedImage noisyStep(int w, int h, double left, double right, const NoiseModel& n,
                       unsigned seed) {
  DecodedImage d;
  d.width = w;
  d.height = h;
  d.rgb.resize(static_cast<std::size_t>(w * h));
  d.mask.assign(d.rgb.size(), 1);
  d.counts.fitted = d.rgb.size();
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double mu = x < w / 2 ? left : right;
      for (int c = 0; c < 3; ++c)
        d.rgb[static_cast<std::size_t>(y * w + x)][c] = mu + std::sqrt(n.a * mu + n.b) * g(rng);
    }
  return d;
}

double spread(const DecodedImage& d, int x0, int x1) {  // standard deviation of red in columns
  double s = 0, s2 = 0;
  int n = 0;
  for (int y = 0; y < d.height; ++y)
    for (int x = x0; x < x1; ++x) {
      const double v = d.rgb[static_cast<std::size_t>(y * d.width + x)][0];
      s += v;
      s2 += v * v;
      ++n;
    }
  return std::sqrt(std::max(0.0, s2 / n - (s / n) * (s / n)));
}

double meanRed(const DecodedImage& d, int x) {
  double s = 0;
  for (int y = 0; y < d.height; ++y) s += d.rgb[static_cast<std::size_t>(y * d.width + x)][0];
  return s / d.height;
}

}  // namespace

class FitSpatialTest : public QObject {
  Q_OBJECT
 private slots:
  void flatSkinLosesItsNoise() {
    SpatialOptions o;
    o.enabled = true;
    DecodedImage d = noisyStep(64, 64, 0.3, 0.3, o.noise, 1);
    const double before = spread(d, 8, 56);
    QCOMPARE(smoothShots(d, nullptr, o), std::size_t{64 * 64});
    const double after = spread(d, 8, 56);
    QVERIFY2(after < 0.4 * before, qPrintable(QString("σ %1 → %2").arg(before).arg(after)));
  }

  // A step of 20 noise σ stays a step: the pixels next to it keep their side's level.
  void edgeAboveTheNoiseIsKept() {
    SpatialOptions o;
    o.enabled = true;
    const double left = 0.3, sigma = std::sqrt(o.noise.a * left + o.noise.b);
    DecodedImage d = noisyStep(64, 32, left, left + 20 * sigma, o.noise, 2);
    smoothShots(d, nullptr, o);
    QVERIFY2(std::abs(meanRed(d, 31) - left) < 2 * sigma,
             qPrintable(QString("left of the edge %1, level %2").arg(meanRed(d, 31)).arg(left)));
    QVERIFY(std::abs(meanRed(d, 32) - (left + 20 * sigma)) < 2 * sigma);
    // Without range weights (a huge k) the edge would be blurred: the test can tell.
    o.rangeSigmas = 1e6;
    DecodedImage blurred = noisyStep(64, 32, left, left + 20 * sigma, o.noise, 2);
    smoothShots(blurred, nullptr, o);
    QVERIFY(std::abs(meanRed(blurred, 31) - left) > 4 * sigma);
  }

  void maskedPixelsNeitherChangeNorContribute() {
    SpatialOptions o;
    o.enabled = true;
    DecodedImage d = noisyStep(16, 16, 0.3, 0.3, o.noise, 3);
    const std::size_t hole = 5 * 16 + 5;
    d.mask[hole] = 0;
    d.rgb[hole] = Vec3(50, 50, 50);  // a value that would show in any neighbour it reached
    DecodedImage second = d;
    smoothShots(d, &second, o);
    QCOMPARE(d.rgb[hole][0], 50.0);
    for (std::size_t p = 0; p < d.rgb.size(); ++p)
      if (p != hole) QVERIFY(d.rgb[p][0] < 1 && second.rgb[p][0] < 1);
  }

  void sameForAnyThreadCount() {
    SpatialOptions o;
    o.enabled = true;
    const DecodedImage base = noisyStep(40, 30, 0.2, 0.5, o.noise, 4);
    DecodedImage one = base, many = base;
    JobContext single, three;
    single.threads = 1;
    three.threads = 3;
    smoothShots(one, nullptr, o, single);
    smoothShots(many, nullptr, o, three);
    for (std::size_t p = 0; p < one.rgb.size(); ++p) QVERIFY(one.rgb[p] == many.rgb[p]);
  }

  void optionsAreChecked() {
    SpatialOptions o;
    o.enabled = true;
    o.radius = 0;
    QVERIFY(errorOf([&] { o.check(); }).contains("spatial-radius"));
    o.radius = 3;
    o.rangeSigmas = std::nan("");
    QVERIFY(errorOf([&] { o.check(); }).contains("spatial-sigmas"));
    o.rangeSigmas = 2;
    o.noise.b = 0;
    QVERIFY(errorOf([&] { o.check(); }).contains("noise"));
    DecodedImage a = noisyStep(8, 8, 0.3, 0.3, NoiseModel{}, 5),
                 b = noisyStep(9, 8, 0.3, 0.3, NoiseModel{}, 5);
    o.noise = NoiseModel{};
    QVERIFY(errorOf([&] { smoothShots(a, &b, o); }).contains("8x8"));
    // Off: nothing is touched.
    SpatialOptions off;
    const DecodedImage before = a;
    QCOMPARE(smoothShots(a, nullptr, off), std::size_t{0});
    QVERIFY(a.rgb == before.rgb);
  }
};

QTEST_GUILESS_MAIN(FitSpatialTest)
#include "test_fit_spatial.moc"

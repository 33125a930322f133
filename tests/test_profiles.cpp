// Scattering profile tables (docs/rendering.md "Profile tables"): the closed-form shell integral
// of a Hankel transform against profiles whose energy is known exactly, the light-independent
// spectral profiles against the reference quadrature at the corners of the parameter box, one
// weighting per light, and the disk cache (reuse, staleness, corruption, bounded reads).
#include <QTemporaryDir>
#include <QTest>
#include <cmath>
#include <fstream>
#include <numbers>

#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/render/profile_store.h"
#include "core/render/render.h"
#include "core/render/spectral_profiles.h"
#include "core/rig/rig_profile.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::near;

namespace {

const SkinModel& model() {
  static const SkinModel m;
  return m;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> weightsFor(const std::string& light) {
  return xyzWeights(model(), resolveLight(light, RigProfile{}, model().grid()));
}

// ½ Σ |a − b| over each channel's shells: the share of energy one shape puts elsewhere.
double misplaced(const ProfileTable& a, const ProfileTable& b, std::size_t node, int c) {
  const auto s = static_cast<std::size_t>(a.shells());
  const auto& x = a.shapeData();
  const auto& y = b.shapeData();
  double d = 0;
  for (std::size_t k = 0; k < s; ++k) {
    const std::size_t i = (node * 3 + static_cast<std::size_t>(c)) * s + k;
    d += std::abs(x[i] - y[i]);
  }
  return d / 2;
}

// Sets XDG_CACHE_HOME for one test and restores it.
struct CacheHome {
  QTemporaryDir dir;
  QByteArray old = qgetenv("XDG_CACHE_HOME");
  CacheHome() { qputenv("XDG_CACHE_HOME", dir.path().toUtf8()); }
  ~CacheHome() { qputenv("XDG_CACHE_HOME", old); }
};

}  // namespace

class TestProfiles : public QObject {
  Q_OBJECT

 private slots:
  void meanBesselJ0MatchesFineQuadrature() {
    // Across the switch from Gauss–Legendre to the asymptotic tail (x = 25) and far beyond it.
    const std::vector<std::pair<double, double>> pieces = {
        {0, 1e-6}, {0, 1}, {3, 9}, {20, 30}, {24.9, 25.1}, {100, 101.5}, {1000, 3000}};
    for (const auto& [a, b] : pieces) {
      const int n = 200000;
      double sum = 0;
      for (int i = 0; i <= n; ++i)
        sum += (i == 0 || i == n ? 0.5 : 1.0) * std::cyl_bessel_j(0.0, a + (b - a) * i / n);
      near(meanBesselJ0(a, b), sum / n, 2e-7, qPrintable(QString("[%1, %2]").arg(a).arg(b)));
    }
    near(meanBesselJ0(2, 2), std::cyl_bessel_j(0.0, 2.0), 1e-7, "an empty piece is J0 there");
  }

  void shellKernelIntegratesGaussianProfilesExactly() {
    // R(r) = e^(−r²/2s²)/(2πs²) has R̂(q) = e^(−q²s²/2) and 1 − e^(−b²/2s²) within b: from a
    // profile narrower than the first shell to one wider than the reach. The only error is R̂'s
    // linear interpolation between samples: second order in the spacing.
    const std::vector<double> edges = {0.001, 0.005, 0.02, 0.1, 0.5, 2, 8};
    for (const auto& [spacing, tolerance] : {std::pair{0.05, 3e-4}, std::pair{0.025, 8e-5}}) {
      const std::vector<double> q = hankelFrequencies(spacing);
      const std::vector<double> w = hankelShellKernel(q, edges);
      for (double s : {0.002, 0.02, 0.3, 3.0}) {
        for (std::size_t k = 0; k < edges.size(); ++k) {
          double e = 0;
          for (std::size_t j = 0; j < q.size(); ++j)
            e += w[k * q.size() + j] * std::exp(-q[j] * q[j] * s * s / 2);
          const double exact = 1 - std::exp(-edges[k] * edges[k] / (2 * s * s));
          near(
              e, exact, tolerance,
              qPrintable(
                  QString("spacing %1, s = %2 mm within %3 mm").arg(spacing).arg(s).arg(edges[k])));
        }
      }
    }
    QVERIFY(errorOf([] { hankelFrequencies(0); }).contains("spacing"));
    QVERIFY(errorOf([] { hankelFrequencies(0.6); }).contains("0.6"));
  }

  void hankelTablesMatchTheReferenceAtTheBoxCorners() {
    // Every corner of the parameter box, under the warmest LED (the longest diffusion) and D65.
    for (const char* light : {"W27", "D65"}) {
      ProfileTableOptions o;
      o.bins = {2, 2, 2, 2};
      const auto w = weightsFor(light);
      ProfileTableOptions r = o;
      r.method = ProfileMethod::Reference;
      const ProfileTable fast = ProfileTable::build(model(), w, o);
      const ProfileTable ref = ProfileTable::build(model(), w, r);
      double worst = 0, worstTotal = 0;
      for (std::size_t node = 0; node < fast.nodes(); ++node)
        for (int c = 0; c < 3; ++c) {
          worst = std::max(worst, misplaced(fast, ref, node, c));
          const auto& a = fast.stats()[node];
          const auto& b = ref.stats()[node];
          worstTotal = std::max(worstTotal, std::abs(a.integrated[c] / b.integrated[c] - 1));
          // The energy within the reach is the albedo (the profile's tail beyond 8 mm is tiny).
          QVERIFY2(std::abs(a.integrated[c] / a.albedo[c] - 1) < 0.02,
                   qPrintable(QString("%1 node %2: %3 vs albedo %4")
                                  .arg(light)
                                  .arg(node)
                                  .arg(a.integrated[c])
                                  .arg(a.albedo[c])));
        }
      qInfo("%s: shapes differ by at most %.2e of the energy, totals by %.2e", light, worst,
            worstTotal);
      QVERIFY2(worst < 2e-3, qPrintable(QString("%1: %2").arg(light).arg(worst)));
      QVERIFY2(worstTotal < 2e-3, qPrintable(QString("%1: %2").arg(light).arg(worstTotal)));
    }
  }

  void oneNodeTableIsTheGridNode() {
    ProfileTableOptions o;
    o.bins = {2, 1, 2, 1};
    const auto w = weightsFor("W40");
    const ProfileTable grid = ProfileTable::build(model(), w, o);
    const SkinParameters p = grid.parametersAt(3);
    const ProfileTable one = ProfileTable::buildAt(model(), w, p, o);
    QCOMPARE(one.nodes(), std::size_t{1});
    std::vector<float> a(3 * 40), b(3 * 40);
    grid.shape(p, a);
    one.shape({0.3, 0.9, 0.001, 0.5}, b);  // any parameters: the one node
    for (std::size_t i = 0; i < a.size(); ++i) near(a[i], b[i], 1e-6, "shape");
  }

  void spectralProfilesAreWeightedPerLight() {
    // The same spectral profiles weighted for a light equal a table built for it.
    CacheHome home;
    ProfileTableOptions o;
    o.bins = {2, 1, 3, 1};
    const auto w27 = weightsFor("W27"), blue = weightsFor("Blue");
    ProfileLookup first, second;
    const auto a = profileTableFor(model(), w27, o, {}, nullptr, &first);
    const auto b = profileTableFor(model(), blue, o, {}, nullptr, &second);
    QCOMPARE(first.source, ProfileSource::Built);
    QCOMPARE(first.nodesComputed, std::size_t{6});
    QCOMPARE(second.source, ProfileSource::Weighted);
    QCOMPARE(second.nodesComputed, std::size_t{0});
    const ProfileTable direct = ProfileTable::build(model(), blue, o);
    for (std::size_t node = 0; node < direct.nodes(); ++node)
      for (int c = 0; c < 3; ++c) QVERIFY(misplaced(*b, direct, node, c) < 1e-6);
    // Blue light stays closer to where it entered than the warm LED's.
    QVERIFY(b->meanFitError() >= 0);
    std::vector<float> warm(120), cold(120);
    a->shape(a->parametersAt(0), warm);
    b->shape(b->parametersAt(0), cold);
    QVERIFY(a->energyWithin(std::span<const float>(warm).subspan(40, 40), 0.3) <
            b->energyWithin(std::span<const float>(cold).subspan(40, 40), 0.3));
  }

  void diskCacheIsReusedAndRebuiltWhenCorrupt() {
    CacheHome home;
    ProfileTableOptions o;
    o.bins = {2, 1, 2, 1};
    const auto w = weightsFor("W57");
    o.caching = {false, true};
    ProfileLookup l;
    const auto built = profileTableFor(model(), w, o, {}, nullptr, &l);
    QCOMPARE(l.source, ProfileSource::Built);
    const auto loaded = profileTableFor(model(), w, o, {}, nullptr, &l);
    QCOMPARE(l.source, ProfileSource::Disk);
    QCOMPARE(loaded->shapeData(), built->shapeData());
    QCOMPARE(loaded->gaussianData(), built->gaussianData());
    QCOMPARE(loaded->maxFitError(), built->maxFitError());
    // Other options are another key: never the cached table.
    ProfileTableOptions other = o;
    other.shells = 24;
    profileTableFor(model(), w, other, {}, nullptr, &l);
    QCOMPARE(l.source, ProfileSource::Built);
    // A flipped byte in every cache file: refused by its checksum, computed again, rewritten.
    const std::filesystem::path dir = profileCacheDirectory();
    int files = 0;
    for (const auto& f : std::filesystem::directory_iterator(dir)) {
      std::fstream s(f.path(), std::ios::in | std::ios::out | std::ios::binary);
      s.seekp(-3, std::ios::end);
      s.put('\x7f');
      ++files;
    }
    QVERIFY(files >= 3);
    const auto again = profileTableFor(model(), w, o, {}, nullptr, &l);
    QCOMPARE(l.source, ProfileSource::Built);
    QCOMPARE(again->shapeData(), built->shapeData());
    profileTableFor(model(), w, o, {}, nullptr, &l);
    QCOMPARE(l.source, ProfileSource::Disk);
  }

  void cacheReaderRefusesWhatItDidNotWrite() {
    QTemporaryDir dir;
    const std::filesystem::path f = dir.filePath("t.skinprof").toStdString();
    const std::vector<double> a = {1, 2, 3}, b = {4};
    writeProfileCache(f, "table", "k1", {a, b});
    const auto back = readProfileCache(f, "table", "k1", {3, 1});
    QCOMPARE(back[0], a);
    QCOMPARE(back[1], b);
    QVERIFY(errorOf([&] { readProfileCache(f, "table", "k2", {3, 1}); }).contains("another key"));
    QVERIFY(errorOf([&] {
              readProfileCache(f, "spectral", "k1", {3, 1});
            }).contains("not spectral"));
    QVERIFY(errorOf([&] { readProfileCache(f, "table", "k1", {2, 1}); }).contains("array sizes"));
    // The reader never reads more than the expected arrays need: a bigger file is refused.
    QVERIFY(errorOf([&] { readProfileCache(f, "table", "k1", {0, 0}); }).contains("t.skinprof"));
    {
      std::ofstream s(f, std::ios::binary | std::ios::trunc);
      s << "SKINPROF";
    }
    QVERIFY(errorOf([&] { readProfileCache(f, "table", "k1", {3, 1}); }).contains("t.skinprof"));
    QVERIFY(errorOf([&] {
              readProfileCache(dir.filePath("none").toStdString(), "table", "k", {1});
            }).contains("none"));
    // The fuzzer's seed is a valid file of this version (written independently of this code).
    const std::string seed = SKIN_SOURCE_DIR "/tests/fuzz/corpus/profile_cache/table.skinprof";
    const auto s = readProfileCache(seed, "table", "fuzz", {4, 2});
    QCOMPARE(s[1], (std::vector<double>{1.5, -2.0}));
    QVERIFY(errorOf([&] {
              readProfileCache(SKIN_SOURCE_DIR
                               "/tests/fuzz/corpus/profile_cache/truncated.skinprof",
                               "table", "fuzz", {4, 2});
            }).contains("payload"));
  }
};

QTEST_APPLESS_MAIN(TestProfiles)
#include "test_profiles.moc"

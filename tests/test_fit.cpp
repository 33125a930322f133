// The fitting pipeline: images and map bundles through OpenImageIO, blue isolation, exact LUT
// search, round trips from rendered maps back to maps, edits, reconstruction, comparison, Antera.
#include <QDir>
#include <QFile>
#include <QTemporaryDir>
#include <QtTest>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/fit/antera.h"
#include "core/fit/isolation.h"
#include "core/maps/maps_ops.h"
#include "core/sim/capture.h"
#include "tests/fit_support.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::kInf;
using skin::test::kNaN;

namespace {

// Smooth random maps (seeded) inside the parameter box, optionally snapped to LUT nodes.
MapBundle smoothMaps(int w, int h, unsigned seed, const Lut* snapTo = nullptr) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double f[4] = {u(rng) * 0.3 + 0.1, u(rng) * 0.3 + 0.1, u(rng) * 0.3 + 0.1,
                       u(rng) * 0.3 + 0.1};
  MapBundle m = MapBundle::create(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y * w + x);
      const double a = 0.5 + 0.45 * std::sin(f[0] * x + 0.3 * y),
                   b = 0.5 + 0.45 * std::cos(f[1] * y - 0.2 * x);
      const double ucm = std::cbrt(0.002) + a * (std::cbrt(0.3) - std::cbrt(0.002));
      const double uch = std::cbrt(0.003) + b * (std::cbrt(0.25) - std::cbrt(0.003));
      SkinParameters s{ucm * ucm * ucm, 0.5 + 0.45 * std::sin(f[2] * (x + y)), uch * uch * uch,
                       0.3 + 0.25 * std::cos(f[3] * (x - y))};
      if (snapTo) s = snapTo->parametersAt(snapTo->nearestEntry(s));
      m.channel("Cm")[p] = static_cast<float>(s.cm);
      m.channel("betam")[p] = static_cast<float>(s.betam);
      m.channel("Ch")[p] = static_cast<float>(s.ch);
      m.channel("Che")[p] = static_cast<float>(s.che);
      m.channel("Che_total")[p] = static_cast<float>(s.cheAbsolute());
      m.channel("mask")[p] = 1;
    }
  return m;
}

const Lut& ledLut() {
  return skin::test::smallLedLut();
}

double meanAbs(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    s += std::abs(a[i] - b[i]) / static_cast<double>(a.size());
  return s;
}

}  // namespace

class FitTest : public QObject {
  Q_OBJECT
 private slots:
  void mapBundleRoundTripIsBitExact() {
    QTemporaryDir dir;
    MapBundle m = smoothMaps(17, 11, 3);
    m.channels["extra"].assign(m.pixelCount(), 0.25f);
    m.channel("residual_dE")[5] = 1.0f / 3.0f;
    m.metadata["method"] = "test";
    const std::string path = dir.filePath("m.exr").toStdString();
    writeMapBundle(path, m);
    const MapBundle back = readMapBundle(path);
    QCOMPARE(back.width, 17);
    for (const auto& [name, v] : m.channels) QVERIFY2(back.channel(name) == v, name.c_str());
    QCOMPARE(back.metadata["method"].get<std::string>(), std::string("test"));
    QCOMPARE(back.metadata["format"].get<std::string>(), std::string("skinstudio-maps"));
    // A plain EXR is not a bundle.
    Image plain;
    plain.width = plain.height = 4;
    plain.channels = 3;
    plain.pixels.assign(48, 0.5f);
    writeImage(dir.filePath("plain.exr").toStdString(), plain);
    QVERIFY(errorOf([&] {
              readMapBundle(dir.filePath("plain.exr").toStdString());
            }).contains("not a skinstudio map bundle"));
  }

  void imageFormatsAndErrors() {
    QTemporaryDir dir;
    Image img;
    img.width = 8;
    img.height = 5;
    img.channels = 3;
    for (int i = 0; i < 120; ++i) img.pixels.push_back(static_cast<float>(i % 11) / 10.0f);
    for (const char* name : {"a.exr", "a.tif", "a.png"}) {
      const std::string path = dir.filePath(name).toStdString();
      writeImage(path, img,
                 std::string(name) == "a.exr"   ? PixelFormat::Float32
                 : std::string(name) == "a.tif" ? PixelFormat::UInt16
                                                : PixelFormat::UInt8);
      const Image back = readImage(path);
      QCOMPARE(back.width, 8);
      QCOMPARE(back.channels, 3);
      const double tol = std::string(name) == "a.exr"   ? 0
                         : std::string(name) == "a.tif" ? 1e-4
                                                        : 0.5 / 255 + 1e-6;
      for (std::size_t i = 0; i < img.pixels.size(); ++i)
        QVERIFY(std::abs(back.pixels[i] - img.pixels[i]) <= tol);
    }
    QVERIFY(errorOf([&] {
              readImage(dir.filePath("none.exr").toStdString());
            }).contains("no such file"));
    std::ofstream(dir.filePath("x.xyz").toStdString()) << "not an image";
    QVERIFY(errorOf([&] { readImage(dir.filePath("x.xyz").toStdString()); }).contains("x.xyz"));
    // Truncated EXR.
    std::ifstream in(dir.filePath("a.exr").toStdString(), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir.filePath("cut.exr").toStdString(), std::ios::binary)
        << bytes.substr(0, bytes.size() / 2);
    QVERIFY(!errorOf([&] { readImage(dir.filePath("cut.exr").toStdString()); }).isEmpty());
    // A failed write leaves nothing behind.
    QVERIFY(
        !errorOf([&] { writeImage(dir.filePath("missing/a.exr").toStdString(), img); }).isEmpty());
    QVERIFY(errorOf([&] {
              writeImage(dir.filePath("a.unknownext").toStdString(), img);
            }).contains("no writer"));
    QCOMPARE(QDir(dir.path()).entryList(QDir::Files | QDir::Hidden).filter("tmp").size(), 0);
  }

  void isolationRecoversTheBlueResponse() {
    const SkinModel model;
    RigProfile rig;
    rig.blueMixDelta = 0.8;
    const MapBundle maps = smoothMaps(64, 64, 5);
    const CapturePair pair = renderCapturePair(model, rig, maps, 0.7);
    const IsolationResult r = isolateBlue(pair.broadband, pair.blueMix, rig.blueMixDelta);
    // The blue LED alone: the pair rendered with no broadband light in the mixed shot.
    RigProfile blueOnly = rig;
    blueOnly.blueMixDelta = 1e-12;
    const CapturePair only = renderCapturePair(model, blueOnly, maps, 0.7);
    double maxErr = 0;
    for (std::size_t i = 0; i < r.blue.pixels.size(); ++i)
      maxErr = std::max(maxErr, std::abs(double(r.blue.pixels[i]) - only.blueMix.pixels[i]));
    QVERIFY2(maxErr < 1e-5, qPrintable(QString::number(maxErr)));
    QCOMPARE(r.negativeClamped, std::size_t(0));
    // The wrong δ leaves negative residuals, which are clamped and counted.
    QVERIFY(isolateBlue(pair.broadband, pair.blueMix, 1.5).negativeClamped > 0);
    Image small = pair.blueMix;
    small.width = 16;
    small.pixels.resize(16 * 64 * 3);
    QVERIFY(errorOf([&] { isolateBlue(pair.broadband, small, 0.8); }).contains("64x64"));
    // A shot moved by 5 pixels is misregistered.
    Image moved = pair.blueMix;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        for (int c = 0; c < 3; ++c)
          moved.pixels[static_cast<std::size_t>((y * 64 + x) * 3 + c)] =
              pair.blueMix.pixels[static_cast<std::size_t>((y * 64 + (x + 5) % 64) * 3 + c)];
    QVERIFY(errorOf([&] { isolateBlue(pair.broadband, moved, 0.8); }).contains("misregistered"));
    QVERIFY(!errorOf([&] { isolateBlue(pair.broadband, pair.blueMix, 0); }).isEmpty());
  }

  void registrationCheckOnLargeShots() {
    // 1500 × 1200 is checked downsampled by 2, in the central 512² window of the downsampled
    // frame: a shift of 3 full-resolution pixels must still be measured and refused.
    const int w = 1500, h = 1200, shift = 3;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> noise(0.0f, 0.2f);
    std::vector<float> texture(static_cast<std::size_t>((w + shift) * h));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w + shift; ++x)
        texture[static_cast<std::size_t>(y * (w + shift) + x)] =
            0.3f + 0.1f * static_cast<float>(std::sin(0.05 * x) * std::cos(0.03 * y)) + noise(rng);
    auto shot = [&](int dx, float gain) {
      Image img;
      img.width = w;
      img.height = h;
      img.channels = 3;
      img.channelNames = {"R", "G", "B"};
      img.pixels.resize(static_cast<std::size_t>(w * h * 3));
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          for (int c = 0; c < 3; ++c)
            img.pixels[static_cast<std::size_t>((y * w + x) * 3 + c)] =
                gain * texture[static_cast<std::size_t>(y * (w + shift) + x + dx)];
      return img;
    };
    const Image a = shot(0, 1.0f), aligned = shot(0, 1.2f), moved = shot(shift, 1.2f);
    const IsolationResult ok = isolateBlue(a, aligned, 0.8);
    QVERIFY(std::hypot(ok.shiftX, ok.shiftY) < 0.25);
    const IsolationResult measured = isolateBlue(a, moved, 0.8, 10.0);
    QVERIFY2(std::abs(std::abs(measured.shiftX) - shift) < 0.3 && std::abs(measured.shiftY) < 0.3,
             qPrintable(QString("%1, %2").arg(measured.shiftX).arg(measured.shiftY)));
    const QString error = errorOf([&] { isolateBlue(a, moved, 0.8); });
    QVERIFY2(error.contains("misregistered"), qPrintable(error));
  }

  void exactSearchEqualsBruteForce() {
    const Lut& lut = ledLut();
    std::vector<double> points;
    for (std::size_t e = 0; e < lut.entries(); ++e) {
      const auto f = lut.featuresAt(e);
      points.insert(points.end(), {double(f[0]), double(f[1]), double(f[2]), 100.0 * f[3]});
    }
    const NearestSearch tree(points, 4, SearchMethod::KdTree),
        brute(points, 4, SearchMethod::Brute);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> L(20, 90), ab(-5, 30), bl(0, 40);
    std::vector<double> queries;
    for (int i = 0; i < 3000; ++i)
      queries.insert(queries.end(), {L(rng), ab(rng), ab(rng), bl(rng)});
    const auto a = tree.nearestAll(queries), b = brute.nearestAll(queries);
    QVERIFY(a == b);
    for (std::size_t i = 0; i < 200; ++i) QCOMPARE(tree.nearest(&queries[i * 4]), b[i]);
    // The batch walks the queries in Z order, reusing the previous hit: repeated colours, a
    // tight cluster, colours far outside the LUT and a constant coordinate (a zero-width box
    // side) must still give brute force's answers, in the caller's order.
    std::vector<double> hard;
    std::uniform_real_distribution<double> tiny(-1e-9, 1e-9);
    for (int i = 0; i < 400; ++i) {
      const std::size_t from = static_cast<std::size_t>(i % 37) * 4;
      for (int k = 0; k < 4; ++k) hard.push_back(queries[from + static_cast<std::size_t>(k)]);
      for (int k = 0; k < 4; ++k) hard.push_back(60 + tiny(rng));
      hard.insert(hard.end(), {L(rng) * 3, -ab(rng) * 4, ab(rng), 1e3});
    }
    QVERIFY(tree.nearestAll(hard) == brute.nearestAll(hard));
    std::vector<double> flat = queries;
    for (std::size_t i = 0; i < flat.size(); i += 4) flat[i + 3] = 7.5;
    QVERIFY(tree.nearestAll(flat) == brute.nearestAll(flat));
    // Ties: every point three times over, and queries on the integer lattice between integer
    // points (many exactly equidistant candidates): brute force takes the lowest index, and so
    // must the kd-tree whatever order it meets them in.
    std::vector<double> tied, lattice;
    std::uniform_int_distribution<int> cell(0, 6);
    for (int copy = 0; copy < 3; ++copy)
      for (int i = 0; i < 600; ++i)
        for (int k = 0; k < 4; ++k)
          tied.push_back(2.0 * ((i >> (2 * k)) % 4));  // a 4×4×4×4 grid with spacing 2, repeated
    for (int i = 0; i < 2000; ++i)
      for (int k = 0; k < 4; ++k) lattice.push_back(cell(rng));
    const NearestSearch tiedTree(tied, 4, SearchMethod::KdTree),
        tiedBrute(tied, 4, SearchMethod::Brute);
    QVERIFY(tiedTree.nearestAll(lattice) == tiedBrute.nearestAll(lattice));
    for (std::size_t i = 0; i < 100; ++i)
      QCOMPARE(tiedTree.nearest(&lattice[i * 4]), tiedBrute.nearest(&lattice[i * 4]));
    QVERIFY(
        !errorOf([] { NearestSearch(std::vector<double>{}, 4, SearchMethod::KdTree); }).isEmpty());
  }

  void fitRecoversMapsAtLutNodes() {
    // Maps exactly on LUT nodes, rendered without effects: the joint fit must find them exactly.
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    const MapBundle truth = smoothMaps(24, 20, 7, &lut);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    const FitResult r = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, o);
    QCOMPARE(r.stats.counts.fitted, truth.pixelCount());
    std::size_t exact = 0;
    for (std::size_t p = 0; p < truth.pixelCount(); ++p)
      exact += r.maps.channel("Cm")[p] == truth.channel("Cm")[p] &&
               r.maps.channel("Ch")[p] == truth.channel("Ch")[p] &&
               r.maps.channel("betam")[p] == truth.channel("betam")[p] &&
               r.maps.channel("Che")[p] == truth.channel("Che")[p];
    qInfo("joint fit at LUT nodes: %zu of %zu pixels exact, residual dE00 max %.4f", exact,
          truth.pixelCount(), r.stats.residualMax);
    // The camera-RGB→XYZ matrix is a least-squares fit over the chart, so the camera's colours are
    // not exactly the observer's: allow a few near-ties.
    QVERIFY(exact >= truth.pixelCount() * 9 / 10);
    QVERIFY(r.stats.residualMedian < 0.5);
    // Brute force gives the same maps.
    FitOptions b = o;
    b.search = SearchMethod::Brute;
    const FitResult rb = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, b);
    for (const char* ch : {"Cm", "betam", "Ch", "Che"})
      QVERIFY2(rb.maps.channel(ch) == r.maps.channel(ch), ch);
  }

  void preparedSearchGivesTheSameMapsAndIsChecked() {
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    const MapBundle truth = smoothMaps(16, 12, 11);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    for (FitMode mode : {FitMode::Joint, FitMode::Broadband, FitMode::TwoD}) {
      FitOptions o;
      o.pixels.whiteLevel = 0.7;
      o.mode = mode;
      const Image* mix = mode == FitMode::Joint ? &pair.blueMix : nullptr;
      const FitResult own = fitImages(model, rig, lut, pair.broadband, mix, nullptr, o);
      FitOptions p = o;
      p.prepared = prepareLutSearch(lut, o);
      for (int run = 0; run < 2; ++run) {  // reusable
        const FitResult r = fitImages(model, rig, lut, pair.broadband, mix, nullptr, p);
        for (const char* ch : {"Cm", "betam", "Ch", "Che", "residual_dE"})
          QVERIFY2(r.maps.channel(ch) == own.maps.channel(ch), ch);
      }
    }
    FitOptions joint;
    joint.pixels.whiteLevel = 0.7;
    joint.prepared = prepareLutSearch(lut, joint);
    auto errorWith = [&](const FitOptions& o, const Lut& l) {
      return errorOf([&] { fitImages(model, rig, l, pair.broadband, &pair.blueMix, nullptr, o); });
    };
    // Other options than it was prepared for.
    FitOptions otherMode = joint;
    otherMode.mode = FitMode::Broadband;
    QVERIFY(errorWith(otherMode, lut).contains("prepared LUT search is for mode joint"));
    FitOptions otherWeight = joint;
    otherWeight.blueWeight = 50;
    QVERIFY(errorWith(otherWeight, lut).contains("blue weight 100"));
    FitOptions brute = joint;
    brute.search = SearchMethod::Brute;
    QVERIFY(errorWith(brute, lut).contains("search kdtree"));
    // Another LUT, differing in one feature of one entry.
    Lut changed = lut;
    changed.features[changed.features.size() / 2] += 0.5f;
    QVERIFY(errorWith(joint, changed).contains("prepared from another LUT"));
    // 2d: prepared for another slice.
    FitOptions twoD;
    twoD.pixels.whiteLevel = 0.7;
    twoD.mode = FitMode::TwoD;
    twoD.prepared = prepareLutSearch(lut, twoD);
    twoD.twoDBetam = 0.1;
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, pair.broadband, nullptr, nullptr, twoD);
            }).contains("another 2d slice"));
    // Preparing checks the LUT as a fit would.
    FitOptions albedo = otherMode;
    albedo.illuminant = "D65";
    QVERIFY(errorOf([&] { prepareLutSearch(lut, albedo); }).contains("condition"));
    FitOptions noWeight;
    noWeight.blueWeight = 0;
    QVERIFY(errorOf([&] { prepareLutSearch(lut, noWeight); }).contains("blue-weight = 0"));
  }

  void savedTreeSearchesExactlyAndIsChecked() {
    std::mt19937 rng(21);
    std::uniform_real_distribution<double> u(-50, 50);
    std::vector<double> points(3000 * 4);
    for (double& v : points) v = u(rng);
    for (std::size_t k = 0; k < 4; ++k) points[40 * 4 + k] = points[7 * 4 + k];  // a tie
    const NearestSearch built(points, 4, SearchMethod::KdTree);
    const NearestSearch brute(points, 4, SearchMethod::Brute);
    std::string bytes;
    built.appendTree(bytes);
    const NearestSearch loaded(points, 4, bytes);
    for (int i = 0; i < 500; ++i) {
      double q[4];
      for (double& v : q) v = i == 0 ? points[40 * 4 + static_cast<std::size_t>(&v - q)] : u(rng);
      const std::size_t expected = brute.nearest(q);
      QCOMPARE(loaded.nearest(q), expected);
      QCOMPARE(built.nearest(q), expected);
    }
    auto loadError = [&](const std::vector<double>& pts, int dims, const std::string& b) {
      return errorOf([&] { NearestSearch(pts, dims, b); });
    };
    QVERIFY(loadError(points, 4, bytes.substr(0, bytes.size() - 1)).contains("truncated"));
    QVERIFY(loadError(points, 4, bytes + "x").contains("exactly once"));
    QVERIFY(loadError(std::vector<double>(points.begin(), points.begin() + 2999 * 3), 3, bytes)
                .contains("not 2999 of 3"));
    // The layout (lut_search.cpp): 20 bytes of sizes, the root box, the point order, the node
    // count, then the root split: kind, dimension, divlow, divhigh.
    const std::size_t order = 20 + 4 * 16, root = order + 3000 * 4 + 8;
    std::string duplicated = bytes;
    std::memcpy(duplicated.data() + order + 4, duplicated.data() + order, 4);
    QVERIFY(loadError(points, 4, duplicated).contains("not a permutation"));
    QCOMPARE(int(bytes[root]), 1);
    std::string lowSplit = bytes;
    const double below = -1e300;
    std::memcpy(lowSplit.data() + root + 5, &below, sizeof below);
    QVERIFY(loadError(points, 4, lowSplit).contains("does not separate"));
    // The same tree over points that moved: refused, never searched inexactly.
    std::vector<double> moved = points;
    moved[123 * 4] = 1e6;
    QVERIFY(loadError(moved, 4, bytes).contains("saved kd-tree"));
    QVERIFY(errorOf([&] {
              std::string out;
              brute.appendTree(out);
            }).contains("no tree"));
  }

  void cachedLutSearchKeepsTheTree() {
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    const MapBundle truth = smoothMaps(12, 10, 13);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    QTemporaryDir dir;
    const std::filesystem::path cache = dir.path().toStdString();
    QStringList logged;
    auto log = [&](const std::string& m) { logged << QString::fromStdString(m); };
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    const auto first = cachedLutSearch(lut, o, {}, log, cache);
    QVERIFY(!first->treeFromCache);
    const QStringList files = QDir(dir.path()).entryList({"search-led-sphere-*.kdtree"});
    QCOMPARE(files.size(), 1);
    const auto second = cachedLutSearch(lut, o, {}, log, cache);
    QVERIFY(second->treeFromCache);
    QVERIFY2(logged.isEmpty(), qPrintable(logged.join("; ")));
    FitOptions a = o, b = o;
    a.prepared = first;
    b.prepared = second;
    const FitResult ra = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, a);
    const FitResult rb = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, b);
    for (const char* ch : {"Cm", "betam", "Ch", "Che"})
      QVERIFY2(ra.maps.channel(ch) == rb.maps.channel(ch), ch);
    // Other options keep their own file; brute force keeps none.
    FitOptions broad = o;
    broad.mode = FitMode::Broadband;
    QVERIFY(!cachedLutSearch(lut, broad, {}, log, cache)->treeFromCache);
    FitOptions brute = o;
    brute.search = SearchMethod::Brute;
    QVERIFY(!cachedLutSearch(lut, brute, {}, log, cache)->treeFromCache);
    QCOMPARE(QDir(dir.path()).entryList({"search-*.kdtree"}).size(), 2);
    // A damaged file is reported and replaced.
    const QString path = dir.filePath(files[0]);
    QFile f(path);
    QVERIFY(f.open(QIODevice::ReadWrite));
    QVERIFY(f.resize(f.size() / 2));
    f.close();
    QVERIFY(!cachedLutSearch(lut, o, {}, log, cache)->treeFromCache);
    QCOMPARE(logged.size(), 1);
    QVERIFY2(logged[0].contains("truncated") && logged[0].contains("rebuilding"),
             qPrintable(logged[0]));
    QVERIFY(cachedLutSearch(lut, o, {}, log, cache)->treeFromCache);
    // A cache folder that cannot be written: reported, and the search still works.
    logged.clear();
    const std::filesystem::path notAFolder = cache / files[0].toStdString();
    const auto unsaved = cachedLutSearch(lut, o, {}, log, notAFolder);
    QVERIFY(unsaved->search.has_value());
    QCOMPARE(logged.size(), 1);
    QVERIFY2(logged[0].contains("not cached"), qPrintable(logged[0]));
  }

  void jointBeatsBroadbandAndRefinementHelps() {
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    const MapBundle truth = smoothMaps(20, 20, 9);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    FitOptions joint;
    joint.pixels.whiteLevel = 0.7;
    FitOptions broad = joint;
    broad.mode = FitMode::Broadband;
    FitOptions refined = joint;
    refined.method = FitMethod::LutRefine;
    const FitResult rj = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, joint);
    const FitResult rb = fitImages(model, rig, lut, pair.broadband, nullptr, nullptr, broad);
    const FitResult rr =
        fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, refined);
    auto cmErr = [&](const FitResult& r) {
      return meanAbs(r.maps.channel("Cm"), truth.channel("Cm"));
    };
    auto betamErr = [&](const FitResult& r) {
      return meanAbs(r.maps.channel("betam"), truth.channel("betam"));
    };
    qInfo(
        "Cm MAE joint %.4f broadband %.4f refined %.4f; betam MAE joint %.3f broadband %.3f "
        "refined %.3f",
        cmErr(rj), cmErr(rb), cmErr(rr), betamErr(rj), betamErr(rb), betamErr(rr));
    qInfo("residual dE00 median joint %.3f refined %.3f", rj.stats.residualMedian,
          rr.stats.residualMedian);
    QVERIFY(cmErr(rj) < 0.02);
    QVERIFY(rr.stats.residualMedian <= rj.stats.residualMedian);
    QVERIFY(cmErr(rr) <= cmErr(rj) * 1.05);
    // Noise (seeded, 1 % of the signal) keeps the fit close.
    CapturePair noisy = pair;
    std::mt19937 rng(5);
    std::normal_distribution<float> n(0, 1);
    for (Image* img : {&noisy.broadband, &noisy.blueMix})
      for (float& v : img->pixels) v *= 1.0f + 0.01f * n(rng);
    const FitResult rn =
        fitImages(model, rig, lut, noisy.broadband, &noisy.blueMix, nullptr, joint);
    qInfo("Cm MAE with 1%% noise %.4f", cmErr(rn));
    QVERIFY(cmErr(rn) < 0.04);
  }

  void masksAndBadPixels() {
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    MapBundle truth = smoothMaps(10, 10, 13);
    CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    pair.broadband.pixels[0] = NAN;          // pixel 0: not finite
    pair.broadband.pixels[3 * 1 + 1] = 1.0;  // pixel 1: saturated
    for (int c = 0; c < 3; ++c)
      pair.broadband.pixels[3 * 2 + static_cast<std::size_t>(c)] = 0;  // pixel 2: black
    for (int c = 0; c < 3; ++c)
      pair.blueMix.pixels[3 * 3 + static_cast<std::size_t>(c)] = 1.0f;  // pixel 3: saturated in B
    Image mask;
    mask.width = mask.height = 10;
    mask.channels = 1;
    mask.pixels.assign(100, 1.0f);
    mask.pixels[4] = 0;
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, pair.broadband, &pair.blueMix, &mask, o);
            }).contains("NaN"));
    o.pixels.maskNonFinite = true;
    const FitResult r = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, &mask, o);
    QCOMPARE(r.stats.counts.nonFinite, std::size_t(1));
    QCOMPARE(r.stats.counts.saturated, std::size_t(1));
    QCOMPARE(r.stats.counts.black, std::size_t(1));
    QCOMPARE(r.stats.counts.otherShot, std::size_t(1));
    QCOMPARE(r.stats.counts.userMasked, std::size_t(1));
    QCOMPARE(r.stats.counts.fitted, std::size_t(95));
    for (std::size_t p = 0; p < 5; ++p) QCOMPARE(r.maps.channel("mask")[p], 0.0f);
    Image black = pair.broadband;
    std::fill(black.pixels.begin(), black.pixels.end(), 0.0f);
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, black, &pair.blueMix, nullptr, o);
            }).contains("no pixel can be fitted"));
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, pair.broadband, nullptr, nullptr, o);
            }).contains("blue"));
    Image wrongSize = pair.blueMix;
    wrongSize.height = 5;
    wrongSize.pixels.resize(150);
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, pair.broadband, &wrongSize, nullptr, o);
            }).contains("10x5"));
    // A LUT for another condition or model configuration is refused.
    FitOptions albedo = o;
    albedo.mode = FitMode::Broadband;
    albedo.illuminant = "D65";
    QVERIFY(errorOf([&] {
              fitImages(model, rig, lut, pair.broadband, nullptr, nullptr, albedo);
            }).contains("D65"));
    SkinModelConfig other;
    other.epidermisThicknessMm = 0.25;
    QVERIFY(errorOf([&] {
              fitImages(SkinModel(other), rig, lut, pair.broadband, &pair.blueMix, nullptr, o);
            }).contains("model configuration"));
  }

  // Options that overflow the features or make no sense are refused, naming the option and the
  // value, by check() and by fitImages (which the CLI and the GUI both go through).
  void fitOptionsCheckThemselves() {
    const SkinModel model;
    const RigProfile rig;
    const Lut& lut = ledLut();
    const CapturePair pair = renderCapturePair(model, rig, smoothMaps(8, 6, 21), 0.7);
    FitOptions o;
    o.pixels.whiteLevel = 0.7;
    o.check();
    auto fitError = [&](const FitOptions& bad) {
      return errorOf(
          [&] { fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, bad); });
    };
    // A weight whose squared blue differences overflow maps every pixel to the first node.
    FitOptions b = o;
    b.blueWeight = 1e160;
    QVERIFY(fitError(b).contains("blue-weight = 1e+160"));
    QVERIFY(errorOf([&] { b.check(); }).contains("blue-weight = 1e+160"));
    b.blueWeight = kNaN;
    QVERIFY(fitError(b).contains("blue-weight = nan"));
    b.blueWeight = 1e6;  // the largest accepted: still a fit of every pixel
    const FitResult heavy = fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, b);
    QCOMPARE(heavy.stats.counts.fitted, std::size_t(48));
    QVERIFY(std::isfinite(heavy.stats.residualMax));
    // A white level far below the shot's makes every pixel brighter than a perfect white.
    FitOptions w = o;
    w.pixels.whiteLevel = 1e-300;
    QVERIFY(fitError(w).contains("white-level = 1e-300"));
    w.pixels.whiteLevel = kInf;
    QVERIFY(fitError(w).contains("white-level = inf"));
    // Half the shot's median green: most pixels then decode brighter than the perfect white.
    std::vector<float> green;
    for (std::size_t p = 0; p < pair.broadband.pixelCount(); ++p)
      green.push_back(pair.broadband.at(p, 1));
    std::nth_element(green.begin(), green.begin() + green.size() / 2, green.end());
    w.pixels.whiteLevel = green[green.size() / 2] / 2;
    QVERIFY(fitError(w).contains("brighter than a perfect white"));
    w.pixels.whiteLevel = green[green.size() / 2] * 2;  // a dim exposure is still a fit
    QCOMPARE(
        fitImages(model, rig, lut, pair.broadband, &pair.blueMix, nullptr, w).stats.counts.fitted,
        std::size_t(48));
    // A saturation level that masks everything, or nothing at all.
    FitOptions s = o;
    s.pixels.saturation = -1;
    QVERIFY(fitError(s).contains("saturation = -1"));
    s.pixels.saturation = kNaN;
    QVERIFY(errorOf([&] { s.check(); }).contains("saturation = nan"));
    s.pixels.saturation = 5e-5;  // below the black level: no pixel is both unsaturated and lit
    QVERIFY(errorOf([&] { s.check(); }).contains("black level"));
    FitOptions r = o;
    r.refineIterations = -1;
    QVERIFY(errorOf([&] { r.check(); }).contains("refine-iterations = -1"));
    r = o;
    r.twoDChe = kNaN;
    QVERIFY(errorOf([&] { r.check(); }).contains("2d Che = nan"));
  }

  void editsFollowThePaper() {
    const SkinModelConfig c;
    const SkinParameters p{0.05, 0.5, 0.05, 0.3};
    const SkinParameters none = applyEdits(p, {}, c);
    QCOMPARE(none.cm, p.cm);
    QCOMPARE(none.ch, p.ch);
    const SkinParameters tan = applyEdits(p, {1, 0, 0}, c);
    QVERIFY(std::abs(std::cbrt(tan.cm) - (1.1 * std::cbrt(0.05) + 0.08)) < 1e-12);
    const SkinParameters drain = applyEdits(p, {0, 1, 0}, c);
    QVERIFY(std::abs(std::cbrt(drain.ch) - std::cbrt(0.05) / 1.5) < 1e-12);
    const SkinParameters flush = applyEdits(p, {0, 0, 1}, c);
    QVERIFY(std::abs(flush.ch - 0.055) < 1e-12);
    QCOMPARE(applyEdits({0.45, 0.5, 0.3, 0.3}, {5, 0, 5}, c).cm, 0.5);  // clamped
    QVERIFY(applyEdits(p, {2, 0, 0}, c).cm > tan.cm);                   // continuous beyond 1
    QVERIFY(!errorOf([&] { applyEdits(p, {-1, 0, 0}, c); }).isEmpty());
    MapBundle maps = smoothMaps(6, 6, 2);
    maps.channel("mask")[0] = 0;
    const MapBundle edited = editMaps(maps, {1, 0, 0}, c);
    QCOMPARE(edited.channel("Cm")[0], maps.channel("Cm")[0]);  // masked pixels untouched
    QVERIFY(edited.channel("Cm")[1] > maps.channel("Cm")[1]);
    QCOMPARE(edited.metadata["edits"].size(), std::size_t(1));
  }

  void reconstructionAndComparison() {
    const SkinModel model;
    const MapBundle maps = smoothMaps(8, 8, 4);
    const Spectrum d65 = loadIlluminant("D65", model.grid());
    const Image rec = reconstructAlbedo(model, maps, d65);
    // Pixel 3 equals the model's colour, adapted D65 → sRGB white (nearly identity).
    const SkinParameters p{maps.channel("Cm")[3], maps.channel("betam")[3], maps.channel("Ch")[3],
                           maps.channel("Che")[3]};
    const Colorimeter c(loadObserver("2", model.grid()), d65, 1.0);
    const Vec3 expected = xyzToLinearSrgb(c.xyz(model.reflectance(p)));
    for (int k = 0; k < 3; ++k) QVERIFY(std::abs(rec.at(3, k) - expected[k]) < 2e-3);
    const CompareStats same =
        compareImages(rec, InputEncoding::Linear, encodeForDisplay(rec), InputEncoding::Srgb);
    QVERIFY(same.max < 1e-3);
    const Image warm = reconstructAlbedo(model, maps, loadIlluminant("A", model.grid()));
    std::vector<float> map;
    const CompareStats diff =
        compareImages(rec, InputEncoding::Linear, warm, InputEncoding::Linear, nullptr, &map);
    QVERIFY(diff.median > 0.1);  // white balance removes most, not all, of the light's effect
    QCOMPARE(map.size(), rec.pixelCount());
    Image small = rec;
    small.width = 4;
    QVERIFY(errorOf([&] {
              compareImages(rec, InputEncoding::Linear, small, InputEncoding::Linear);
            }).contains("8x8"));
  }

  void photographAsDisplayColour() {
    // The rig's broadband shot, white-balanced to D65, against the reconstruction under the
    // broadband light: the same colours up to the camera's departure from the Luther condition.
    const SkinModel model;
    const RigProfile rig;
    const MapBundle truth = smoothMaps(20, 16, 5);
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    PixelOptions o;
    o.whiteLevel = 0.7;
    const Image photo = photographToLinearSrgb(pair.broadband, o, rig, model.grid());
    QCOMPARE(photo.width, 20);
    QCOMPARE(photo.channels, 3);
    const Image recon =
        reconstructAlbedo(model, truth, rig.broadbandSpectrum(model.grid()), rig.cat);
    const CompareStats s =
        compareImages(photo, InputEncoding::Linear, recon, InputEncoding::Linear);
    qInfo("photograph vs reconstruction: dE00 median %.3f, max %.3f", s.median, s.max);
    QVERIFY2(s.median < 1.5 && s.max < 4, qPrintable(QString::number(s.median)));
    // Black stays black.
    Image flat = pair.broadband;
    for (std::size_t p = 0; p < flat.pixelCount(); ++p)
      for (int c = 0; c < 3; ++c) flat.at(p, c) = 0;
    const Image black = photographToLinearSrgb(flat, o, rig, model.grid());
    QVERIFY(std::all_of(black.pixels.begin(), black.pixels.end(), [](float v) { return v == 0; }));
    // A NaN pixel is an error unless asked to mask it (then it is black).
    flat.at(3, 1) = NAN;
    QVERIFY(errorOf([&] {
              photographToLinearSrgb(flat, o, rig, model.grid());
            }).contains("photograph"));
    o.maskNonFinite = true;
    QCOMPARE(photographToLinearSrgb(flat, o, rig, model.grid()).at(3, 1), 0.0f);
  }

  void anteraRemapRecoversALinearRelation() {
    QTemporaryDir dir;
    const SkinModel model;
    const RigProfile rig;
    LutBuildOptions o;
    o.bins = {64, 10, 64, 4};
    const Lut lut = buildLut(model, makeLutCondition("D65", rig, model.grid()), o);
    // A patch with βm and Che at the 2D slice's bins, so that the 2D fit sees the truth.
    MapBundle truth = smoothMaps(24, 24, 21);
    const SkinParameters slice = lut.parametersAt(lut.nearestEntry({0.01, 0.5, 0.01, 0.25}));
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      truth.channel("betam")[p] = static_cast<float>(slice.betam);
      truth.channel("Che")[p] = static_cast<float>(slice.che);
    }
    writeImage(
        dir.filePath("albedo.png").toStdString(),
        encodeForDisplay(reconstructAlbedo(model, truth, loadIlluminant("D65", model.grid()))),
        PixelFormat::UInt16);
    // Device maps: pigmentation = 2·Cm + 0.1, redness = 3·Ch + 0.05 (grayscale, range 0..1).
    Image pig, red;
    for (Image* img : {&pig, &red}) {
      img->width = img->height = 24;
      img->channels = 1;
      img->pixels.resize(576);
    }
    for (std::size_t p = 0; p < 576; ++p) {
      pig.pixels[p] = 2 * truth.channel("Cm")[p] + 0.1f;
      red.pixels[p] = 3 * truth.channel("Ch")[p] + 0.05f;
    }
    writeImage(dir.filePath("pigmentation.tif").toStdString(), pig, PixelFormat::Float32);
    writeImage(dir.filePath("redness.tif").toStdString(), red, PixelFormat::Float32);
    const AnteraInputs in = findAnteraFiles(dir.path().toStdString());
    const AnteraResult r = importAntera(model, rig, lut, in, AnteraMode::Augmented);
    qInfo("remap Cm scale %.4f (truth 0.5) offset %.4f (truth -0.05); Ch scale %.4f (truth 0.3333)",
          r.cm.scale, r.cm.offset, r.ch.scale);
    QVERIFY(std::abs(r.cm.scale - 0.5) < 0.05);
    QVERIFY(std::abs(r.ch.scale - 1.0 / 3.0) < 0.04);
    QVERIFY(meanAbs(r.maps.channel("Cm"), truth.channel("Cm")) < 0.01);
    const RegionStats s = regionStats(r.maps, "Cm", 2, 2, 10, 10);
    QCOMPARE(s.pixels, std::size_t(100));
    QVERIFY(s.stddev > 0 && s.relativeVariation > 0);
    QVERIFY(!errorOf([&] { regionStats(r.maps, "Cm", 20, 20, 10, 10); }).isEmpty());
    const AnteraResult albedoOnly = importAntera(model, rig, lut, in, AnteraMode::AlbedoOnly);
    QCOMPARE(albedoOnly.maps.width, 24);
    // An OBJ height map: a tilted plane z = 0.1·x rasterised onto the albedo's grid.
    {
      std::ofstream obj(dir.filePath("patch.obj").toStdString());
      for (int j = 0; j <= 30; ++j)
        for (int i = 0; i <= 30; ++i)
          obj << "v " << i * 0.2 << " " << j * 0.2 << " " << 0.1 * i * 0.2 << "\n";
      obj << "f 1 2 3\n";
    }
    const std::vector<float> h =
        rasteriseObjHeight(dir.filePath("patch.obj").toStdString(), 24, 24);
    QVERIFY(h[23] > h[0] + 0.4f);                  // rises to the right
    QVERIFY(std::abs(h[0] - h[24 * 23]) < 0.05f);  // flat along y
    std::ofstream(dir.filePath("bad.obj").toStdString()) << "v 1 2\n";
    QVERIFY(errorOf([&] {
              rasteriseObjHeight(dir.filePath("bad.obj").toStdString(), 4, 4);
            }).contains("bad.obj:1"));
    AnteraInputs withMesh = in;
    withMesh.height = dir.filePath("patch.obj").toStdString();
    QVERIFY(importAntera(model, rig, lut, withMesh, AnteraMode::AlbedoOnly)
                .maps.channels.count("height_mm"));
    // Colormap inversion: values 0..1 drawn in jet come back within one colormap step.
    Image jet;
    jet.width = 11;
    jet.height = 1;
    jet.channels = 3;
    for (int k = 0; k <= 10; ++k) {
      const double x = k / 10.0;
      for (double c : {3.0, 2.0, 1.0})
        jet.pixels.push_back(static_cast<float>(std::clamp(1.5 - std::abs(4 * x - c), 0.0, 1.0)));
    }
    writeImage(dir.filePath("jet.exr").toStdString(), jet);
    const std::vector<float> values =
        readScalarMap({dir.filePath("jet.exr").toStdString(), "jet", 2.0, 4.0});
    for (int k = 0; k <= 10; ++k)
      QVERIFY(std::abs(values[static_cast<std::size_t>(k)] - (2.0 + 0.2 * k)) < 0.01);
    QVERIFY(!errorOf([&] {
               readScalarMap({dir.filePath("jet.exr").toStdString(), "jet", 4.0, 2.0});
             }).isEmpty());
    QVERIFY(!errorOf([&] { findAnteraFiles((dir.path() + "/nothing").toStdString()); }).isEmpty());
  }
};

QTEST_APPLESS_MAIN(FitTest)
#include "test_fit.moc"

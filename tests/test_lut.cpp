// 4D LUTs: axes, build determinism and cancellation, interpolation, the file format's checks,
// the cache, the rig profile defaults and the gamut search.
#include <QScopeGuard>
#include <QTemporaryDir>
#include <QtTest>
#include <atomic>
#include <cstring>
#include <fstream>
#include <limits>

#include "core/color/cct.h"
#include "core/lut/gamut.h"
#include "core/lut/lut.h"
#include "core/util/sha256.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;

namespace {

const std::array<int, 4> kSmall = {8, 3, 8, 2};

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeAll(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// A small D65 LUT saved as x.skinlut in `dir`; returns its path.
std::string savedSmallLut(const QTemporaryDir& dir) {
  const SkinModel model;
  LutBuildOptions o;
  o.bins = kSmall;
  const std::string path = dir.filePath("x.skinlut").toStdString();
  buildLut(model, makeLutCondition("D65", RigProfile{}, model.grid()), o).save(path);
  return path;
}

}  // namespace

class LutTest : public QObject {
  Q_OBJECT
 private slots:
  void buildOptionsCheckNamesTheFieldAndValue() {
    auto message = [](const LutBuildOptions& o) { return errorOf([&] { o.check(); }); };
    QVERIFY(message(LutBuildOptions{}).isEmpty());
    LutBuildOptions o;
    o.bins = {256, 0, 256, 4};
    QVERIFY(message(o).contains("bins") && message(o).contains("0"));
    o.bins = {1, 10, 256, 4};
    QVERIFY(message(o).contains("bins = 1,10,256,4"));
    o = {};
    o.epidermisTableSamples = -5;
    QVERIFY(message(o).contains("epidermisTableSamples = -5"));
  }

  void axesAreCubeRootUniform() {
    const SkinModelConfig c;
    const LutAxes a = LutAxes::uniform(c, kDefaultLutBins);
    QCOMPARE(a.entries(), std::size_t(256 * 10 * 256 * 4));
    QVERIFY(std::abs(std::pow(a.cubeRootCm.front(), 3) - 0.002) < 1e-15);
    QVERIFY(std::abs(std::pow(a.cubeRootCm.back(), 3) - 0.5) < 1e-15);
    QCOMPARE(a.che.back(), 0.6);
    QCOMPARE(a.betam.size(), std::size_t(10));
    const double step = a.cubeRootCh[1] - a.cubeRootCh[0];
    for (std::size_t k = 1; k < a.cubeRootCh.size(); ++k)
      QVERIFY(std::abs(a.cubeRootCh[k] - a.cubeRootCh[k - 1] - step) < 1e-12);
    QCOMPARE(LutAxes::parseBins("16,4,16,2"), (std::array<int, 4>{16, 4, 16, 2}));
    QVERIFY(errorOf([] { LutAxes::parseBins("16,4,16"); }).contains("16,4,16"));
    QVERIFY(!errorOf([] { LutAxes::parseBins("16,x,16,2"); }).isEmpty());
    QVERIFY(!errorOf([&] { LutAxes::uniform(c, {1, 1, 8, 1}); }).isEmpty());
  }

  void rigDefaults() {
    const RigProfile rig;
    const WavelengthGrid g;
    const Observer obs = loadObserver("2", g);
    QVERIFY(std::abs(cctOfEmitter(rig.ledSpectrum("W57", g), obs).cctKelvin - 5700) < 1);
    QVERIFY(std::abs(cctOfEmitter(rig.ledSpectrum("W27", g), obs).cctKelvin - 2733) < 2);
    // The default broadband light is a D65 metamer: D65's chromaticity, weights never negative.
    const Spectrum bb = rig.broadbandSpectrum(g);
    const CctResult m = cctOfEmitter(bb, obs), d65 = cctOfEmitter(loadIlluminant("D65", g), obs);
    QVERIFY2(std::abs(m.u - d65.u) < 1e-5 && std::abs(m.v - d65.v) < 1e-5,
             qPrintable(QString::number(m.cctKelvin)));
    for (const auto& [led, w] : rig.broadbandWeights(g)) QVERIFY2(w >= 0, led.c_str());
    // Ohno LED: unit peak, FWHM as asked.
    const Spectrum red = ohnoLed(630, 20, {380, 780, 1});
    double half = 0;
    for (std::size_t i = 0; i < red.values.size(); ++i) half += red.values[i] >= 0.5;
    QVERIFY(std::abs(half - 20) <= 1.5);
    QVERIFY(std::abs(*std::max_element(red.values.begin(), red.values.end()) - 1.0) < 1e-12);
    // JSON round trip and errors naming the key.
    const RigProfile back = RigProfile::fromJson(rig.toJson());
    QCOMPARE(back.hash(), rig.hash());
    auto j = rig.toJson();
    j["leds"]["UV"] = "LED-B1";
    QVERIFY(errorOf([&] { RigProfile::fromJson(j, "r.json"); }).contains("leds.UV"));
    j = rig.toJson();
    j["gamma"] = {1, 0, 1};
    QVERIFY(errorOf([&] { RigProfile::fromJson(j, "r.json"); }).contains("gamma"));
    j = rig.toJson();
    j["colour"] = 1;
    QVERIFY(errorOf([&] { RigProfile::fromJson(j, "r.json"); }).contains("colour"));
  }

  void buildIsDeterministicAndMatchesTheModel() {
    const SkinModel model;
    const LutCondition cond = makeLutCondition("led-sphere", RigProfile{}, model.grid());
    QCOMPARE(cond.features, (std::vector<std::string>{"L", "a", "b", "blue"}));
    LutBuildOptions o;
    o.bins = kSmall;
    o.spectra = true;
    JobContext one;
    one.threads = 1;
    const Lut a = buildLut(model, cond, o, one);
    const Lut b = buildLut(model, cond, o);
    QVERIFY(a.features == b.features);
    QVERIFY(a.spectra == b.spectra);
    // Every entry is the model's colour at that entry's parameters.
    std::vector<double> r(model.grid().size());
    std::vector<float> f(4);
    for (std::size_t e = 0; e < a.entries(); e += 7) {
      const SkinParameters p = a.parametersAt(e);
      model.reflectance(p, r);
      cond.evaluate(r, f);
      for (int k = 0; k < 4; ++k)
        QVERIFY(std::abs(a.featuresAt(e)[static_cast<std::size_t>(k)] -
                         f[static_cast<std::size_t>(k)]) < 1e-3);
      QVERIFY(std::abs(a.spectra[e * r.size() + 30] - r[30]) < 1e-6);
    }
    // Interpolation is exact at the nodes and between the two ends of the box.
    const SkinParameters node = a.parametersAt(123);
    const auto v = a.interpolate(node);
    for (int k = 0; k < 4; ++k)
      QVERIFY(std::abs(v[static_cast<std::size_t>(k)] -
                       a.featuresAt(123)[static_cast<std::size_t>(k)]) < 1e-4);
    QCOMPARE(a.nearestEntry(node), std::size_t(123));
    // Outside the box the interpolation clamps to the edge.
    const auto low = a.interpolate({1e-6, -1, 1e-6, -1});
    const auto edge = a.featuresAt(0);
    for (int k = 0; k < 4; ++k)
      QVERIFY(std::abs(low[static_cast<std::size_t>(k)] - edge[static_cast<std::size_t>(k)]) <
              1e-5);
    // 2D slices keep the Cm x Ch plane.
    const Lut s = a.slice2d(1, 0);
    QCOMPARE(s.entries(), std::size_t(8 * 8));
    QCOMPARE(s.featuresAt(s.index(3, 0, 5, 0))[0], a.featuresAt(a.index(3, 1, 5, 0))[0]);
  }

  void buildReportsProgressAndCancels() {
    const SkinModel model;
    const LutCondition cond = makeLutCondition("D65", RigProfile{}, model.grid());
    LutBuildOptions o;
    o.bins = {32, 4, 32, 2};
    CancelToken token;
    JobContext ctx;
    ctx.cancel = &token;
    std::atomic<int> calls{0};
    ctx.progress = [&](double f, const std::string& stage) {
      QVERIFY(QString::fromStdString(stage).contains("D65"));
      if (++calls == 3 || f > 0.2) token.cancel();
    };
    bool cancelled = false;
    try {
      buildLut(model, cond, o, ctx);
    } catch (const Cancelled&) {
      cancelled = true;
    }
    QVERIFY(cancelled);
    QVERIFY(calls >= 3);
  }

  void fileRoundTripIsBitExact() {
    QTemporaryDir dir;
    const SkinModel model;
    LutBuildOptions o;
    o.bins = kSmall;
    o.spectra = true;
    const Lut a = buildLut(model, makeLutCondition("antera", RigProfile{}, model.grid()), o);
    const std::string path = dir.filePath("a.skinlut").toStdString();
    a.save(path);
    const Lut b = Lut::load(path);
    QVERIFY(a.features == b.features);
    QVERIFY(a.spectra == b.spectra);
    QCOMPARE(b.condition, std::string("antera"));
    QCOMPARE(b.hashes["model_config"].get<std::string>(), model.config().hash());
    QVERIFY(b.hashes.contains("illuminant"));
    QVERIFY(b.hashes.contains("rig"));
    const Lut led = buildLut(model, makeLutCondition("led-sphere", RigProfile{}, model.grid()), o);
    QCOMPARE(led.hashes["camera"].get<std::string>().size(), std::size_t(64));
    QVERIFY(led.hashes.contains("led_W27"));   // a builtin spectrum: hashed
    QVERIFY(!led.hashes.contains("led_Red"));  // parametric: its definition is in the rig hash
    QCOMPARE(b.info()["entries"].get<std::size_t>(), a.entries());
    // The header starts with the magic and the version, little-endian.
    const std::string bytes = readAll(path);
    QCOMPARE(bytes.substr(0, 8), std::string("SKINLUT\0", 8));
    QCOMPARE(int(static_cast<unsigned char>(bytes[8])), Lut::kFormatVersion);
  }

  void corruptFilesAreRejected_data() {
    QTest::addColumn<QString>("damage");
    QTest::addColumn<QString>("expected");
    QTest::newRow("truncated") << "truncate"
                               << "truncated";
    QTest::newRow("flipped payload byte") << "flip"
                                          << "checksum";
    QTest::newRow("bad magic") << "magic"
                               << "bad magic";
    QTest::newRow("future version") << "version"
                                    << "version";
    QTest::newRow("trailing bytes") << "append"
                                    << "trailing";
    QTest::newRow("header cut") << "header"
                                << "header";
    QTest::newRow("empty") << "empty"
                           << "bad magic";
  }
  void corruptFilesAreRejected() {
    QFETCH(QString, damage);
    QFETCH(QString, expected);
    QTemporaryDir dir;
    const std::string path = savedSmallLut(dir);
    std::string bytes = readAll(path);
    if (damage == "truncate") bytes.resize(bytes.size() - 10);
    if (damage == "flip") bytes[bytes.size() - 5] ^= 0x40;
    if (damage == "magic") bytes[0] = 'X';
    if (damage == "version") bytes[8] = 9;
    if (damage == "append") bytes += "xx";
    if (damage == "header") bytes.resize(40);
    if (damage == "empty") bytes.clear();
    writeAll(path, bytes);
    const QString msg = errorOf([&] { Lut::load(path); });
    QVERIFY2(msg.contains(expected) && msg.contains(QString::fromStdString(path)), qPrintable(msg));
  }

  // Headers an attacker or a careless edit produces: each must be refused naming the file and
  // what is wrong, never crash, and never load with different axes (the content hash covers the
  // header since format 2).
  void hostileHeadersAreRejected_data() {
    QTest::addColumn<QString>("edit");
    QTest::addColumn<QString>("expected");
    QTest::newRow("reversed betam axis") << "reverse"
                                         << "axes.betam is not strictly increasing";
    QTest::newRow("edited axis value") << "nudge"
                                       << "checksum mismatch";
    QTest::newRow("edited condition") << "condition"
                                      << "checksum mismatch";
    QTest::newRow("hashes as an array") << "hashes-array"
                                        << "hashes must be an object";
    QTest::newRow("features of the wrong type") << "features-number"
                                                << "/features";
    QTest::newRow("number beyond double") << "huge"
                                          << "number overflow";
    QTest::newRow("details nested 100000 deep") << "deep"
                                                << "nested more than 64 levels";
    QTest::newRow("axis sizes whose product overflows") << "overflow"
                                                        << "overflow";
  }
  void hostileHeadersAreRejected() {
    QFETCH(QString, edit);
    QFETCH(QString, expected);
    QTemporaryDir dir;
    const std::string path = savedSmallLut(dir);
    const std::string bytes = readAll(path);
    std::uint32_t headerSize;
    std::memcpy(&headerSize, bytes.data() + 12, 4);
    nlohmann::json h = nlohmann::json::parse(bytes.substr(16, headerSize));
    std::string headerText;
    if (edit == "reverse") {
      auto b = h["axes"]["betam"].get<std::vector<double>>();
      std::reverse(b.begin(), b.end());
      h["axes"]["betam"] = b;
    }
    if (edit == "nudge") h["axes"]["betam"][1] = h["axes"]["betam"][1].get<double>() + 1e-3;
    if (edit == "condition") h["condition"] = "D50";
    if (edit == "hashes-array") h["hashes"] = nlohmann::json::array({1, 2});
    if (edit == "features-number") h["features"] = 3;
    if (edit == "overflow") {
      // 4 axes of 70 000 values each: 2.4e19 entries, more than size_t holds.
      std::vector<double> axis(70000);
      for (std::size_t i = 0; i < axis.size(); ++i) axis[i] = static_cast<double>(i);
      for (const char* k : {"cube_root_cm", "betam", "cube_root_ch", "che"}) h["axes"][k] = axis;
    }
    headerText = h.dump();
    if (edit == "huge") headerText.insert(1, "\"x\": 1e999, ");
    if (edit == "deep") {
      const std::size_t at = headerText.find("\"details\":") + 10;
      headerText.insert(at, std::string(100000, '[') + std::string(100000, ']') + ",\"d\":");
    }
    std::string out = bytes.substr(0, 12);
    const auto size = static_cast<std::uint32_t>(headerText.size());
    out.append(reinterpret_cast<const char*>(&size), 4);
    out += headerText;
    out += bytes.substr(16 + headerSize);
    writeAll(path, out);
    const QString msg = errorOf([&] { Lut::load(path); });
    QVERIFY2(msg.contains(expected) && msg.contains(QString::fromStdString(path)), qPrintable(msg));
  }

  // A LUT whose features are not finite is refused when it loads (a NaN is never the nearest
  // entry and made the prepared-search check report "prepared from another LUT").
  void nonFiniteFeaturesAreRejected() {
    QTemporaryDir dir;
    const SkinModel model;
    LutBuildOptions o;
    o.bins = kSmall;
    Lut lut = buildLut(model, makeLutCondition("D65", RigProfile{}, model.grid()), o);
    lut.features[5] = std::numeric_limits<float>::quiet_NaN();
    const std::string path = dir.filePath("nan.skinlut").toStdString();
    lut.save(path);
    const QString msg = errorOf([&] { Lut::load(path); });
    QVERIFY2(msg.contains("entry 1") && msg.contains("not finite"), qPrintable(msg));
  }

  void cacheReusesOnlyMatchingFiles() {
    QTemporaryDir dir;
    const QByteArray previousCache = qgetenv("XDG_CACHE_HOME");
    qputenv("XDG_CACHE_HOME", dir.path().toUtf8());
    const auto restoreCache =
        qScopeGuard([&previousCache] { qputenv("XDG_CACHE_HOME", previousCache); });
    QVERIFY(QString::fromStdString(lutCacheDirectory().string()).startsWith(dir.path()));
    const SkinModel model;
    const LutCondition cond = makeLutCondition("D65", RigProfile{}, model.grid());
    LutBuildOptions o;
    o.bins = kSmall;
    std::vector<std::string> log;
    auto logger = [&](const std::string& s) { log.push_back(s); };
    const Lut first = cachedLut(model, cond, o, {}, logger);
    std::vector<std::filesystem::path> files;
    for (const auto& f : std::filesystem::directory_iterator(lutCacheDirectory()))
      files.push_back(f.path());
    QCOMPARE(files.size(), std::size_t(1));
    const auto stamp = std::filesystem::last_write_time(files[0]);
    const Lut again = cachedLut(model, cond, o, {}, logger);
    QVERIFY(again.features == first.features);
    QCOMPARE(std::filesystem::last_write_time(files[0]), stamp);  // reused, not rebuilt
    QVERIFY(log.empty());
    // A corrupt cache file is reported and rebuilt, never used.
    std::string bytes = readAll(files[0].string());
    bytes[bytes.size() - 3] ^= 0x11;
    writeAll(files[0].string(), bytes);
    const Lut rebuilt = cachedLut(model, cond, o, {}, logger);
    QVERIFY(rebuilt.features == first.features);
    QCOMPARE(log.size(), std::size_t(1));
    QVERIFY(QString::fromStdString(log[0]).contains("checksum"));
    QVERIFY(Lut::load(files[0]).features == first.features);
    // Another model configuration gets its own file.
    SkinModelConfig thin;
    thin.epidermisThicknessMm = 0.25;
    const SkinModel other(thin);
    const Lut different = cachedLut(other, cond, o, {}, logger);
    QVERIFY(different.features != first.features);
    std::size_t count = 0;
    for (const auto& f : std::filesystem::directory_iterator(lutCacheDirectory()))
      count += f.is_regular_file();
    QCOMPARE(count, std::size_t(2));
  }

  void gamutFindsReachableColours() {
    const SkinModel model;
    const Spectrum d65 = loadIlluminant("D65", model.grid());
    // A colour the model makes itself is found within a small ΔE00.
    const Colorimeter c(loadObserver("2", model.grid()), d65);
    const Vec3 own = xyzToLab(c.xyz(model.reflectance({0.03, 0.4, 0.05, 0.3})), c.white());
    const GamutReport r = modelGamut(model, d65, {{"own", own}, {"blue", Vec3(50, 0, -40)}});
    QCOMPARE(r.matches.size(), std::size_t(2));
    QVERIFY2(r.matches[0].deltaE00 < 0.3, qPrintable(QString::number(r.matches[0].deltaE00)));
    QVERIFY(r.matches[1].deltaE00 > 10);  // no skin is blue
    QCOMPARE(r.coverage, 0.5);
    const auto refs = loadReferenceColours("colorchecker-ohta:dark_skin", d65);
    QCOMPARE(refs.size(), std::size_t(1));
    QVERIFY(std::abs(refs[0].lab[0] - 38) < 2);
  }
};

QTEST_APPLESS_MAIN(LutTest)
#include "test_lut.moc"

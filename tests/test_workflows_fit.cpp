// The fit family's workflows (core/workflows): fit photographs, Antera import, edit, reconstruct
// and compare, each as the CLI and the GUI run them; their options check themselves.
#include <QTemporaryDir>
#include <QtTest>

#include "core/sim/capture.h"
#include "core/util/sha256.h"
#include "core/workflows/fit_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::kNaN;

namespace {

MapBundle flatMaps(int w, int h) {
  MapBundle m = MapBundle::create(w, h);
  for (std::size_t p = 0; p < m.pixelCount(); ++p) {
    const double x = static_cast<double>(p % static_cast<std::size_t>(w)) / w;
    m.channel("Cm")[p] = static_cast<float>(0.01 + 0.1 * x);
    m.channel("betam")[p] = 0.5f;
    m.channel("Ch")[p] = static_cast<float>(0.02 + 0.05 * x);
    m.channel("Che")[p] = 0.3f;
    m.channel("Che_total")[p] = static_cast<float>(0.3 * (0.02 + 0.05 * x));
    m.channel("mask")[p] = 1;
  }
  return m;
}

}  // namespace

class TestWorkflowsFit : public QObject {
  Q_OBJECT

  QTemporaryDir dir_;
  std::string path(const char* name) const { return dir_.filePath(name).toStdString(); }

 private slots:
  void initTestCase() {
    QVERIFY(dir_.isValid());
    const SkinModel model;
    const RigProfile rig;
    LutBuildOptions o;
    o.bins = {16, 4, 16, 4};
    buildLut(model, makeLutCondition("led-sphere", rig, model.grid()), o).save(path("led.lut"));
    const CapturePair pair = renderCapturePair(model, rig, flatMaps(12, 8), 0.7);
    writeImage(path("bb.exr"), pair.broadband);
    writeImage(path("mix.exr"), pair.blueMix);
  }

  void fitPhotographsWritesTheBundleWithItsProvenance() {
    workflows::FitPhotographsOptions o;
    o.broadband = path("bb.exr");
    o.blueMix = path("mix.exr");
    o.lutFile = path("led.lut");
    o.fit.pixels.whiteLevel = 0.7;
    o.fit.search = SearchMethod::Brute;
    o.output = path("maps.exr");
    const workflows::FitPhotographsResult r = workflows::fitPhotographs(o);
    QCOMPARE(r.pixels, std::size_t(96));
    QCOMPARE(r.stats.counts.fitted, std::size_t(96));
    QVERIFY(!r.searchTree);
    const MapBundle back = readMapBundle(path("maps.exr"));
    const auto& meta = back.metadata;
    QCOMPARE(meta["inputs_sha256"].size(), std::size_t(2));
    QCOMPARE(meta["inputs_sha256"][path("bb.exr")].get<std::string>(), sha256File(path("bb.exr")));
    QCOMPARE(meta["lut"]["source"]["sha256"].get<std::string>(), sha256File(path("led.lut")));
    QVERIFY(!meta.contains("preset"));
    QCOMPARE(back.channel("Cm"), r.maps.channel("Cm"));

    // The caller's LUT (the GUI's cache) and preset are recorded; the blue-mix shot is not read
    // nor hashed outside joint mode.
    const auto lut = std::make_shared<const Lut>(Lut::load(path("led.lut")));
    workflows::FitPhotographsOptions g = o;
    g.lutFile.reset();
    g.output.reset();
    g.fit.mode = FitMode::Broadband;
    g.preset = "Draft";
    int asked = 0;
    g.lutProvider = [&](const std::string& condition, const JobContext&) {
      ++asked;
      return workflows::LutWithSource{lut, {{"condition", condition}}};
    };
    const workflows::FitPhotographsResult b = workflows::fitPhotographs(g);
    QCOMPARE(asked, 1);
    QCOMPARE(b.maps.metadata["preset"].get<std::string>(), std::string("Draft"));
    QCOMPARE(b.maps.metadata["lut"]["source"]["condition"].get<std::string>(),
             std::string("led-sphere"));
    QCOMPARE(b.maps.metadata["inputs_sha256"].size(), std::size_t(1));
  }

  void fitPhotographsOptionsCheckThemselves() {
    workflows::FitPhotographsOptions o;
    o.broadband = path("bb.exr");
    o.blueMix = path("mix.exr");
    o.check();
    auto bad = o;
    bad.broadband.clear();
    QVERIFY(errorOf([&] { bad.check(); }).contains("broadband"));
    bad = o;
    bad.blueMix.reset();
    QVERIFY(errorOf([&] { bad.check(); }).contains("blue-mix"));
    bad = o;
    bad.fit.method = FitMethod::Nn;
    QVERIFY(errorOf([&] { bad.check(); }).contains("method nn needs"));
    bad = o;
    bad.network = "cascade.skinnn";
    QVERIFY(errorOf([&] { bad.check(); }).contains("cascade.skinnn"));
    bad = o;
    bad.fit.blueWeight = kNaN;
    QVERIFY(errorOf([&] { workflows::fitPhotographs(bad); }).contains("blue-weight = nan"));
  }
};

QTEST_GUILESS_MAIN(TestWorkflowsFit)
#include "test_workflows_fit.moc"

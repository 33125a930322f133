// The fit family's workflows (core/workflows): fit photographs, Antera import, edit, reconstruct
// and compare, each as the CLI and the GUI run them; their options check themselves.
#include <QFile>
#include <QTemporaryDir>
#include <QtTest>

#include "core/sim/capture.h"
#include "core/util/sha256.h"
#include "core/workflows/antera_workflow.h"
#include "core/workflows/fit_workflow.h"
#include "core/workflows/maps_workflow.h"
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
    // A search the caller prepared is used as it is (and checked by fitImages).
    workflows::FitPhotographsOptions p = g;
    p.fit.prepared = prepareLutSearch(*lut, p.fit);
    p.searchProvider = [](const std::shared_ptr<const Lut>&, const FitOptions&,
                          const JobContext&) -> std::shared_ptr<const PreparedLutSearch> {
      skin::fail("not asked for");
    };
    QCOMPARE(workflows::fitPhotographs(p).maps.channel("Cm"), b.maps.channel("Cm"));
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

  void mapsWorkflowsRecordTheirSources() {
    QVERIFY(QFile::exists(QString::fromStdString(path("maps.exr"))));
    workflows::EditMapsOptions e;
    e.input = path("maps.exr");
    e.output = path("edited.exr");
    e.strengths.tan = 0.5;
    const MapBundle edited = workflows::editMapBundle(e);
    const MapBundle back = readMapBundle(path("edited.exr"));
    QCOMPARE(back.metadata["edited_from"][path("maps.exr")].get<std::string>(),
             sha256File(path("maps.exr")));
    QCOMPARE(back.channel("Cm"), edited.channel("Cm"));

    workflows::ReconstructOptions r;
    r.mapsFile = path("maps.exr");
    r.light = "W27";
    const workflows::Reconstruction rec = workflows::reconstruct(r);
    QCOMPARE(rec.metadata["maps_sha256"].get<std::string>(), sha256File(path("maps.exr")));
    QCOMPARE(rec.linear.width, 12);
    writeImage(path("rec.exr"), rec.linear);

    workflows::CompareOptions c;
    c.a = path("rec.exr");
    c.b = path("rec.exr");
    c.deltaEOutput = path("de.exr");
    const workflows::Comparison same = workflows::compareFiles(c);
    QCOMPARE(same.stats.pixels, std::size_t(96));
    QCOMPARE(same.stats.max, 0.0);
    QCOMPARE(readImage(path("de.exr")).width, 12);
  }

  void mapsAndAnteraOptionsCheckThemselves() {
    EditStrengths s;
    s.check();
    s.drain = kNaN;
    QVERIFY(errorOf([&] { s.check(); }).contains("drain = nan"));
    workflows::EditMapsOptions e;
    QVERIFY(errorOf([&] { e.check(); }).contains("no input"));
    e.input = "a.exr";
    QVERIFY(errorOf([&] { e.check(); }).contains("no output"));
    workflows::ReconstructOptions r;
    QVERIFY(errorOf([&] { r.check(); }).contains("no light"));
    r.light = "W27";
    QVERIFY(errorOf([&] { r.check(); }).contains("no map bundle"));
    workflows::CompareOptions c;
    c.a = "a.exr";
    QVERIFY(errorOf([&] { c.check(); }).contains("two images"));

    ScalarMapSpec m;
    m.path = "pig.png";
    m.check();
    m.min = 2;
    QVERIFY(errorOf([&] { m.check(); }).contains("pig.png: the value range must have max > min"));
    m.min = kNaN;
    QVERIFY(errorOf([&] { m.check(); }).contains("map range minimum is NaN"));
    AnteraInputs in;
    QVERIFY(errorOf([&] { in.check(); }).contains("no albedo"));
    in.albedo = "albedo.png";
    in.pigmentation.path = "pig.png";
    in.redness.path = "red.png";
    in.check();
    in.pitchMm = 0;
    QVERIFY(errorOf([&] { in.check(); }).contains("pixel pitch must be positive, got 0"));
    in.pitchMm = 0.1;
    in.heightScale = kNaN;
    QVERIFY(errorOf([&] { in.check(); }).contains("height scale is NaN"));
    workflows::AnteraImportOptions a;
    a.inputs = in;
    a.inputs.heightScale = 1;
    a.check();
    a.mode = AnteraMode::AlbedoOnly;
    a.network = "antera.skinnn";
    QVERIFY(errorOf([&] { a.check(); }).contains("use mode augmented"));
  }
};

QTEST_GUILESS_MAIN(TestWorkflowsFit)
#include "test_workflows_fit.moc"

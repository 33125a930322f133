// The Render workspace, driven as a user would (offscreen): maps opened, rendered with
// subsurface scattering and specular in the background, settings kept per render, the six-LED
// row, a cancelled render, and the headless screenshot of the view from the command line; a
// change of the specular settings alone recomposes the specular layer over the kept diffuse.
#include <QDir>
#include <QImage>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QSet>
#include <QTemporaryDir>
#include <QtTest>
#include <algorithm>
#include <cmath>

#include "core/io/map_bundle.h"
#include "core/sim/subject.h"
#include "core/workflows/render_workflow.h"
#include "tests/gui_support.h"
#include "ui/image_view.h"
#include "ui/job_queue.h"
#include "ui/main_window.h"
#include "ui/render_workspace.h"

using namespace skin;
using namespace skin::ui;
using skin::test::distinctColours;

namespace {

// The scattering work a render's counters record: zero when its diffuse layer was reused.
long diffuseWork(const nlohmann::json& info) {
  const auto& c = info.at("counters");
  return c.value("blurs", 0L) + c.value("gather_taps", 0L) + c.value("profile_nodes", 0L);
}

double maxAbsDifference(const Image& a, const Image& b) {
  if (a.pixels.size() != b.pixels.size()) return INFINITY;
  double d = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    d = std::max(d, static_cast<double>(std::abs(a.pixels[i] - b.pixels[i])));
  return d;
}

// The maps open in a window's Render workspace at draft quality with sss and specular.
RenderWorkspace& openRender(MainWindow& w, const QString& maps) {
  w.resize(1280, 860);
  w.show();
  if (!QTest::qWaitForWindowExposed(&w) || !w.openPath(maps).isEmpty() ||
      !w.jobs().waitForIdle(60000) || !w.showWorkspace("render"))
    qFatal("the maps do not open in the Render workspace");
  RenderWorkspace& r = *w.render();
  r.setQuality("draft");
  r.setEffects({RenderEffect::Subsurface, RenderEffect::Specular});
  r.setLighting("point+uniform");
  return r;
}

// Renders the current settings and returns its job's state.
JobQueue::State renderNow(MainWindow& w) {
  const int id = w.render()->render();
  if (id == 0) return JobQueue::State::Failed;
  w.jobs().waitForIdle(300000);
  return w.jobs().info(id).state;
}

}  // namespace

class TestGuiRender : public QObject {
  Q_OBJECT
  QTemporaryDir home_;
  QString maps_;

 private slots:
  void initTestCase() {
    skin::test::usePrivateFolders(home_);
    SubjectSpec face;
    face.width = face.height = 96;
    maps_ = home_.filePath("face.exr");
    writeMapBundle(maps_.toStdString(), makeSubject(face));
  }

  void renderAndTheSixLeds() {
    MainWindow w;
    w.resize(1280, 860);
    w.show();
    QVERIFY(QTest::qWaitForWindowExposed(&w));
    QVERIFY2(w.openPath(maps_).isEmpty(), "the maps open");
    QVERIFY(w.jobs().waitForIdle(60000));
    QVERIFY(w.showWorkspace("render"));
    RenderWorkspace& r = *w.render();
    r.setQuality("draft");
    r.setEffects({RenderEffect::Subsurface, RenderEffect::Specular});
    r.setLighting("point+uniform");
    r.setIlluminant("W57");
    QVERIFY(!r.hasRender());
    const int id = r.render();
    QVERIFY(id > 0);
    QVERIFY(w.jobs().waitForIdle(300000));
    QCOMPARE(w.jobs().info(id).state, JobQueue::State::Done);
    QVERIFY(w.jobs().lastWorkerThread() != QThread::currentThread());
    QVERIFY(r.hasRender());
    QVERIFY2(r.summary().contains("16 nodes"), qPrintable(r.summary()));
    QVERIFY(distinctColours(r.renderView()->image()) > 50);
    QCOMPARE(r.render(), 0);  // kept: no second job for the same settings
    // Another setting is another render; going back finds the first one kept.
    r.setEffects({});
    QVERIFY(!r.hasRender());
    r.setEffects({RenderEffect::Subsurface, RenderEffect::Specular});
    QVERIFY(r.hasRender());
    // The paper's Fig. 1 row: one job for the six LEDs (W57 is already there).
    QVERIFY(r.renderLedRow() > 0);
    QVERIFY(w.jobs().waitForIdle(600000));
    QCOMPARE(r.ledRowRenders(), 6);
    QCOMPARE(r.renderLedRow(), 0);
    // A cancelled render leaves nothing behind and says so.
    r.setScattering(ScatteringMethod::Exact);
    r.setQuality("standard");
    const int slow = r.render();
    QVERIFY(slow > 0);
    w.jobs().cancel(slow);
    QVERIFY(w.jobs().waitForIdle(60000));
    QVERIFY(!r.hasRender());
    QVERIFY2(r.summary().contains("cancelled", Qt::CaseInsensitive) ||
                 r.summary().contains("Press Render"),
             qPrintable(r.summary()));
  }

  void specularChangesRecomposeOverTheKeptDiffuse() {
    MainWindow w;
    RenderWorkspace& r = openRender(w, maps_);
    r.setIlluminant("W40");
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    QVERIFY2(diffuseWork(r.renderInfo()) > 0, r.renderInfo().dump().c_str());
    QVERIFY2(r.summary().contains("Diffuse + specular"), qPrintable(r.summary()));
    // Roughness, then intensity, then the lobe: each only the specular layer.
    r.setRoughness(0.6);
    QVERIFY(!r.hasRender());
    QVERIFY2(r.summary().contains("recompose"), qPrintable(r.summary()));
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    QVERIFY2(diffuseWork(r.renderInfo()) == 0, r.renderInfo().dump().c_str());
    QVERIFY2(r.summary().contains("Specular recomposed"), qPrintable(r.summary()));
    const Image recomposed = *r.linearRender();
    r.setSpecularIntensity(0.5);
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    QCOMPARE(diffuseWork(r.renderInfo()), 0L);
    r.setSpecularModel(SpecularModel::BlinnPhong);
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    QCOMPARE(diffuseWork(r.renderInfo()), 0L);
    // The recomposed image is the full render at that roughness (a fresh window keeps nothing).
    {
      MainWindow fresh;
      RenderWorkspace& f = openRender(fresh, maps_);
      f.setIlluminant("W40");
      f.setRoughness(0.6);
      QCOMPARE(renderNow(fresh), JobQueue::State::Done);
      QVERIFY(diffuseWork(f.renderInfo()) > 0);
      const double d = maxAbsDifference(recomposed, *f.linearRender());
      QVERIFY2(d <= 1e-6, qPrintable(QString("max abs difference %1").arg(d)));
    }
    // Another light is another diffuse layer.
    r.setIlluminant("Red");
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    QVERIFY2(diffuseWork(r.renderInfo()) > 0, r.renderInfo().dump().c_str());
    QVERIFY2(r.summary().contains("Diffuse + specular"), qPrintable(r.summary()));
  }

  void aSpecularChangeQueuedBehindItsDiffuseReusesIt() {
    MainWindow w;
    RenderWorkspace& r = openRender(w, maps_);
    r.setIlluminant("W57");
    const int full = r.render();
    r.setRoughness(0.7);  // pressed again before the first render finished
    const int specular = r.render();
    QVERIFY(full > 0 && specular > 0 && specular != full);
    QVERIFY(w.jobs().info(specular).title.contains("Recompose"));
    QVERIFY(w.jobs().waitForIdle(300000));
    QCOMPARE(w.jobs().info(specular).state, JobQueue::State::Done);
    QVERIFY2(diffuseWork(r.renderInfo()) == 0, r.renderInfo().dump().c_str());
    r.setRoughness(RenderOptions{}.specular.roughness);
    QVERIFY(diffuseWork(r.renderInfo()) > 0);
  }

  void theLedRowReusesEachLedsDiffuse() {
    MainWindow w;
    RenderWorkspace& r = openRender(w, maps_);
    QVERIFY(r.renderLedRow() > 0);
    QVERIFY(w.jobs().waitForIdle(600000));
    QCOMPARE(r.ledRowRenders(), 6);
    r.setRoughness(0.8);
    QCOMPARE(r.ledRowRenders(), 0);
    const int id = r.renderLedRow();
    QVERIFY(id > 0);
    QVERIFY(w.jobs().info(id).title.contains("Recompose"));
    QVERIFY(w.jobs().waitForIdle(600000));
    QCOMPARE(r.ledRowRenders(), 6);
    for (const char* led : kLedNames) {
      r.setIlluminant(led);
      QVERIFY2(diffuseWork(r.renderInfo()) == 0, led);
    }
  }

  void withoutSpecularItsSettingsDoNotRerender() {
    MainWindow w;
    RenderWorkspace& r = openRender(w, maps_);
    r.setEffects({RenderEffect::Subsurface});
    r.setIlluminant("W27");
    QCOMPARE(renderNow(w), JobQueue::State::Done);
    r.setRoughness(0.9);
    r.setSpecularIntensity(2);
    r.setSpecularModel(SpecularModel::BlinnPhong);
    QVERIFY(r.hasRender());
    QCOMPARE(r.render(), 0);
    QVERIFY2(r.summary().startsWith("Diffuse,"), qPrintable(r.summary()));
  }

  void theWorkflowTakesOneDiffusePerIlluminant() {
    workflows::RenderWorkflowOptions o;
    o.maps = std::make_shared<const MapBundle>(readMapBundle(maps_.toStdString()));
    o.illuminants = {"leds"};
    o.reuseDiffuse.resize(2);
    QVERIFY_THROWS_EXCEPTION(Error, o.check());
    o.reuseDiffuse.resize(6);
    o.check();
    o.render.reuseDiffuse = std::make_shared<const std::vector<float>>();
    QVERIFY_THROWS_EXCEPTION(Error, o.check());
  }

  void headlessScreenshotOfTheRenderView() {
    QTemporaryDir dir;
    QProcess p;
    p.start(SKINSTUDIO_BIN, {"gui", "--open", maps_, "--view", "render", "--quality", "draft",
                             "--light", "W27", "--render", "--led-row", "--size", "1100x760",
                             "--screenshot", dir.filePath("render.png"), "--json"});
    QVERIFY(p.waitForFinished(600000));
    QVERIFY2(p.exitCode() == 0, p.readAllStandardError().constData());
    const QJsonObject out = QJsonDocument::fromJson(p.readAllStandardOutput()).object();
    QCOMPARE(out["view"].toString(), QString("render"));
    const QImage shot(dir.filePath("render.png"));
    QVERIFY(!shot.isNull());
    QVERIFY(distinctColours(shot) > 100);
  }
};

QTEST_MAIN(TestGuiRender)
#include "test_gui_render.moc"

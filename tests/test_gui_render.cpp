// The Render workspace, driven as a user would (offscreen): maps opened, rendered with
// subsurface scattering and specular in the background, settings kept per render, the six-LED
// row, a cancelled render, and the headless screenshot of the view from the command line.
#include <QDir>
#include <QImage>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QSet>
#include <QTemporaryDir>
#include <QtTest>

#include "core/io/map_bundle.h"
#include "core/sim/subject.h"
#include "tests/gui_support.h"
#include "ui/image_view.h"
#include "ui/job_queue.h"
#include "ui/main_window.h"
#include "ui/render_workspace.h"

using namespace skin;
using namespace skin::ui;
using skin::test::distinctColours;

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

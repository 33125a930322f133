// The Capture workspace, driven as an operator would (offscreen) against the built-in emulated
// rig — nine Canon EOS emulators through the real libgphoto2 and the LED controller emulator on
// a pseudo-terminal: connect, live view under both lights with the LED panel following, capture
// a session, its film strip, verify, fit every view and open the maps; an interrupted session
// (the CLI killed mid-capture) is offered on start and resumed from the workspace.
#include <QDir>
#include <QImage>
#include <QProcess>
#include <QSettings>
#include <QTemporaryDir>
#include <QTimer>
#include <QtTest>
#include <fstream>

#include "hardware/camera/emulator_rig.h"
#include "hardware/capture/capture_session.h"
#include "tests/gui_support.h"
#include "ui/capture_workspace.h"
#include "ui/fit_workspace.h"
#include "ui/inspect_workspace.h"
#include "ui/job_queue.h"
#include "ui/main_window.h"

using namespace skin;
using namespace skin::ui;

namespace {

void keepShot(const QImage& img, const QString& name) {
  const QString dir = QStringLiteral(QT_TESTCASE_BUILDDIR) + "/screenshots";
  QDir().mkpath(dir);
  QVERIFY(img.save(dir + "/" + name + ".png"));
}

bool finishedOk(JobQueue& jobs, int id) {
  const auto info = jobs.info(id);
  if (info.state != JobQueue::State::Done)
    qWarning("%s: %s", qPrintable(info.title), qPrintable(info.error));
  return info.state == JobQueue::State::Done;
}

}  // namespace

class TestGuiCapture : public QObject {
  Q_OBJECT
  QTemporaryDir home_;

 private slots:
  void initTestCase() {
    QVERIFY(home_.isValid());
    // libgphoto2's settings ($HOME/.gphoto), the camera names, the emulators' announcement and
    // the LUT cache stay inside the test's folder.
    qputenv("HOME", home_.path().toUtf8());
    skin::test::usePrivateFolders(home_);
    qputenv("XDG_RUNTIME_DIR", home_.filePath("XDG_RUNTIME_DIR").toUtf8());
    QDir().mkpath(home_.filePath("XDG_RUNTIME_DIR"));
    qunsetenv("SKINSTUDIO_CAMERA_PORTS");
    QSettings().clear();
    camera::registerEmulatorRig();  // as the executable does
  }

  void captureWalkThrough() {
    const QString sessions = home_.filePath("sessions");
    MainWindow w;
    w.resize(1400, 900);
    w.show();
    CaptureWorkspace* c = w.capture();
    QVERIFY(w.showWorkspace("capture"));
    c->setSessionsFolder(sessions);
    // A 5 ms timer on the UI thread keeps ticking while the hardware jobs run.
    int ticks = 0;
    QTimer ticker;
    connect(&ticker, &QTimer::timeout, [&] { ++ticks; });
    ticker.start(5);

    // The operator's explicit choice ("Use the emulated rig"); the reconnect below finds no
    // camera and falls back to the same rig, saying so.
    const int connectJob = c->useEmulatedRig();
    QVERIFY(w.jobs().waitForIdle(120000));
    QVERIFY(finishedOk(w.jobs(), connectJob));
    QCOMPARE(c->cameraCount(), 9);
    QVERIFY(c->emulated());
    QVERIFY(w.jobs().lastWorkerThread() != QThread::currentThread());

    // Live view under the D65 metamer, then the blue mix: frames in every tile, the LED panel
    // reports the preset the sphere shows.
    c->setLiveLight("d65m");
    c->setLiveView(true);
    QTRY_VERIFY_WITH_TIMEOUT(c->framesShown() >= 2, 60000);
    for (int i = 0; i < 9; ++i) QVERIFY(c->tile(i)->hasFrame());
    QTRY_COMPARE_WITH_TIMEOUT(QString::fromStdString(c->ledStatus().value("preset", "")),
                              QString("1"), 20000);
    c->setLiveLight("d65m-blue");
    QTRY_COMPARE_WITH_TIMEOUT(QString::fromStdString(c->ledStatus().value("preset", "")),
                              QString("2"), 20000);
    QVERIFY(c->liveViewOn());
    keepShot(w.grab().toImage(), "capture-live");

    // Capture: live view stops, the session completes, the film strip shows its 18 files.
    c->setSubject("S100");
    const int ticksBefore = ticks;
    const int captureJob = c->captureSession();
    QVERIFY(captureJob > 0);
    QVERIFY(!c->liveViewOn());
    QVERIFY(w.jobs().waitForIdle(120000));
    QVERIFY(finishedOk(w.jobs(), captureJob));
    QVERIFY(ticks - ticksBefore > 20);  // the event loop kept turning during the capture
    QCOMPARE(c->lastState(), QString("complete"));
    const QString dir = c->lastSession();
    QVERIFY(dir.startsWith(sessions + "/S100-"));
    QCOMPARE(c->filmStrip().size(), 18);
    QCOMPARE(c->filmStrip().front(), QString("EMU800D0001_d65m_0001.jpg"));  // camera, then shot
    QCOMPARE(c->sessions(), QStringList{dir});
    QCOMPARE(w.session().folder(), dir);
    QVERIFY(c->filmStrip().contains("EMU800D0007_d65m-blue_0002.jpg"));
    QCOMPARE(capture::session::readInfo(dir.toStdString())["subject"].get<std::string>(),
             std::string("S100"));
    for (int i = 0; i < 9; ++i) QVERIFY(c->tile(i)->warning().isEmpty());
    // The lights are off after the session.
    const nlohmann::json led = c->ledStatus();
    for (const auto& [channel, level] : led["levels"].items()) QCOMPARE(level.get<unsigned>(), 0u);
    QVERIFY(w.jobs().waitForIdle(60000));  // the film strip's thumbnails
    keepShot(w.grab().toImage(), "capture-session");

    const int verifyJob = c->verifySession(dir);
    QVERIFY(w.jobs().waitForIdle(60000));
    QVERIFY(finishedOk(w.jobs(), verifyJob));
    QVERIFY2(c->statusText().contains("18 file(s) checked, ok"), qPrintable(c->statusText()));

    // Every view fitted; the maps open in Inspect.
    c->setFitQuality("Draft");
    const int lastFit = c->fitAllViews();
    QVERIFY(lastFit > 0);
    QVERIFY(w.jobs().waitForIdle(300000));
    QVERIFY(finishedOk(w.jobs(), lastFit));
    const QStringList maps = QDir(dir).entryList({"maps-EMU800D000*.exr"}, QDir::Files);
    QCOMPARE(maps.size(), 9);
    QVERIFY(w.openPath(QDir(dir).filePath(maps[4])).isEmpty());
    QCOMPARE(w.currentWorkspace(), QString("inspect"));
    QCOMPARE(w.session().mapsPath(), QDir(dir).filePath(maps[4]));
    QVERIFY(w.session().maps()->pixelCount() > 0);
  }

  // The CLI killed mid-capture leaves an interrupted session; the workspace offers it on start
  // and its resume captures the rest with the workspace's rig (the same serial numbers).
  void interruptedSessionOfferedAndResumed() {
    const QString sessions = home_.filePath("sessions2");
    QDir().mkpath(sessions);
    QProcess p;
    QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
    env.insert("SKINSTUDIO_FAULT_KILL_AFTER_FILES", "11");
    p.setProcessEnvironment(env);
    p.setWorkingDirectory(sessions);
    p.start(SKINSTUDIO_BIN, {"capture", "session", "-o", "S200", "--subject", "S200"});
    QVERIFY(p.waitForFinished(120000));
    QCOMPARE(p.exitStatus(), QProcess::CrashExit);

    MainWindow w;
    w.show();
    CaptureWorkspace* c = w.capture();
    c->setSessionsFolder(sessions);
    QCOMPARE(c->interruptedSessions(), QStringList{QDir(sessions).filePath("S200")});
    c->openSession(c->interruptedSessions().front());
    QCOMPARE(c->lastState(), QString("interrupted"));
    QVERIFY(c->filmStrip().size() >= 10);  // what was journaled before the kill
    c->connectRig();
    QVERIFY(w.jobs().waitForIdle(120000));
    const int resumeJob = c->resumeSession(c->interruptedSessions().front());
    QVERIFY(w.jobs().waitForIdle(120000));
    QVERIFY(finishedOk(w.jobs(), resumeJob));
    QCOMPARE(c->lastState(), QString("complete"));
    QVERIFY(c->interruptedSessions().isEmpty());
    QVERIFY(c->statusText().contains("recovered"));
    const auto v = capture::session::verify(QDir(sessions).filePath("S200").toStdString());
    QVERIFY2(v.ok(), v.toJson().dump().c_str());
  }

  void headlessScreenshot() {
    QTemporaryDir dir;
    QProcess p;
    p.start(SKINSTUDIO_BIN, {"gui", "--view", "capture", "--size", "1200x800", "--screenshot",
                             dir.filePath("capture.png")});
    QVERIFY(p.waitForFinished(120000));
    QVERIFY2(p.exitCode() == 0, p.readAllStandardError().constData());
    const QImage shot(dir.filePath("capture.png"));
    QVERIFY(!shot.isNull());
    QCOMPARE(shot.width(), 1200);
  }
};

QTEST_MAIN(TestGuiCapture)
#include "test_gui_capture.moc"

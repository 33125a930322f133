// The Fit workspace follows the broadband shot's metadata (issue 29): the simulator's manifest
// sets the white level and the encoding the user has not chosen, the form says where they came
// from, the bundle records it; a value the user sets wins and the fit says it contradicts.
#include <QApplication>
#include <QTemporaryDir>
#include <QtTest>

#include "core/io/map_bundle.h"
#include "core/workflows/simulate_workflow.h"
#include "tests/gui_support.h"
#include "ui/fit_workspace.h"
#include "ui/job_queue.h"
#include "ui/session.h"

using namespace skin;
using namespace skin::ui;

class TestGuiFitMetadata : public QObject {
  Q_OBJECT

  QTemporaryDir home_;

  // Queues the fit and waits for it; `out` is the bundle it wrote.
  static void fitOnce(FitWorkspace& fit, JobQueue& jobs, Session& session, MapBundle& out) {
    const QString before = session.mapsPath();
    const int id = fit.startFit();
    QVERIFY2(id > 0, qPrintable(fit.statusText()));
    QTRY_VERIFY_WITH_TIMEOUT(jobs.info(id).state != JobQueue::State::Queued &&
                                 jobs.info(id).state != JobQueue::State::Running,
                             240000);
    QVERIFY2(jobs.info(id).state == JobQueue::State::Done, qPrintable(jobs.info(id).error));
    QTRY_VERIFY_WITH_TIMEOUT(session.mapsPath() != before, 10000);
    out = readMapBundle(session.mapsPath().toStdString());
  }

 private slots:
  void initTestCase() {
    QVERIFY(home_.isValid());
    skin::test::usePrivateFolders(home_);
  }

  void theFormFollowsTheManifestUntilTheUserChooses() {
    workflows::SimulateOptions sim;
    sim.scene.subject.width = sim.scene.subject.height = 32;
    sim.output = home_.filePath("sim").toStdString();
    workflows::simulateWorkflow(sim);
    const std::string manifest = sim.output + "/manifest.json";

    Session session;
    JobQueue jobs;
    FitWorkspace fit(session, jobs);
    fit.setMeasureOnFirstUse(false);
    fit.setPreset("Draft");
    fit.setBroadband(QString::fromStdString(sim.output + "/broadband.exr"));
    fit.setBlueMix(QString::fromStdString(sim.output + "/blue-mix.exr"));
    QVERIFY2(fit.shotSettingsText().contains("white level 0.8") &&
                 fit.shotSettingsText().contains(QString::fromStdString(manifest)),
             qPrintable(fit.shotSettingsText()));
    MapBundle followed;
    fitOnce(fit, jobs, session, followed);
    QVERIFY(followed.metadata.contains("settings"));
    QCOMPARE(followed.metadata["white_level"].get<double>(), 0.8);
    QCOMPARE(followed.metadata["settings"]["white_level"]["source"].get<std::string>(),
             "manifest " + manifest);
    QVERIFY2(!fit.statusText().contains("contradicts"), qPrintable(fit.statusText()));

    // The user's white level is used, and the fit says the manifest disagrees.
    fit.setWhiteLevel(1.0);
    MapBundle chosen;
    fitOnce(fit, jobs, session, chosen);
    QVERIFY(chosen.metadata.contains("settings"));
    QCOMPARE(chosen.metadata["white_level"].get<double>(), 1.0);
    QCOMPARE(chosen.metadata["settings"]["white_level"]["source"].get<std::string>(),
             std::string("Fit workspace"));
    QVERIFY2(fit.statusText().contains("white-level 1 contradicts manifest.json's 0.8"),
             qPrintable(fit.statusText()));
  }
};

QTEST_MAIN(TestGuiFitMetadata)
#include "test_gui_fit_metadata.moc"

// `skinstudio batch plan`, `batch run`, `batch status` and `batch unit` on this machine: plans
// refused with the folder or key named, a run that resumes where it stopped and gives the same
// bytes, inputs that changed since planning, retries (fault injection) and a unit killed before
// it installs its output.
#include <signal.h>

#include <QDir>
#include <QDirIterator>
#include <QElapsedTimer>
#include <QFileInfo>
#include <QJsonArray>
#include <QTemporaryDir>
#include <QThread>
#include <QtTest>

#include "tests/batch_support.h"

using namespace batchtest;

namespace {

const QString kFit = QStringLiteral("s1/fit/sim");
const QString kRender = QStringLiteral("s1/render/sim/W27");

QString text(const QByteArray& b) {
  return QString::fromUtf8(b);
}

// `batch plan SESSIONS -o PLAN --render-lights W27`.
Run plan(const QStringList& sessions, const QString& planPath,
         const QStringList& extra = {"--render-lights", "W27"}) {
  return run(QStringList{"batch", "plan"} + sessions + QStringList{"-o", planPath} + extra);
}

QJsonObject readJson(const QString& path) {
  return QJsonDocument::fromJson(bytesOf(path)).object();
}

bool writeBytes(const QString& path, const QByteArray& bytes) {
  QFile f(path);
  return f.open(QIODevice::WriteOnly | QIODevice::Truncate) && f.write(bytes) == bytes.size();
}

bool writeJson(const QString& path, const QJsonObject& o) {
  return writeBytes(path, QJsonDocument(o).toJson());
}

// The plan's unit `id` (an empty object when it has none).
QJsonObject unitOf(const QJsonObject& planJson, const QString& id) {
  for (const auto& u : planJson["units"].toArray())
    if (u.toObject()["id"].toString() == id) return u.toObject();
  return {};
}

// The plan with unit `id` changed by `edit`.
template <class Edit>
QJsonObject withUnit(QJsonObject planJson, const QString& id, Edit edit) {
  QJsonArray units = planJson["units"].toArray();
  for (int i = 0; i < units.size(); ++i) {
    QJsonObject u = units[i].toObject();
    if (u["id"].toString() != id) continue;
    edit(u);
    units[i] = u;
  }
  planJson["units"] = units;
  return planJson;
}

QJsonObject statusOf(const QString& planPath) {
  return jsonOf(run({"batch", "status", planPath, "--json"}));
}

QJsonObject statusRow(const QJsonObject& status, const QString& id) {
  for (const auto& u : status["units"].toArray())
    if (u.toObject()["unit"].toString() == id) return u.toObject();
  return {};
}

// Every unit of a run's report is accounted for once: skipped, ran, failed or not run.
bool accountedFor(const QJsonObject& r) {
  return r["units"].toInt() ==
         r["skipped"].toInt() + r["ran"].toInt() + r["failed"].toInt() + r["not_run"].toInt();
}

QString describe(const Run& r) {
  return QStringLiteral("exit %1\nstdout: %2\nstderr: %3")
      .arg(r.exitCode)
      .arg(text(r.out), text(r.err));
}

// The `skinstudio-unit-*` folders in `dir`.
QStringList unitTemporaries(const QString& dir) {
  return QDir(dir).entryList({"skinstudio-unit-*"},
                             QDir::Dirs | QDir::Hidden | QDir::NoDotAndDotDot);
}

}  // namespace

class TestBatch : public QObject {
  Q_OBJECT

 private:
  QTemporaryDir sessions_;  // two simulated sessions, copied into each test's folder
  QString master1_, master2_;
  // A planned copy of session 1 that the refused plans point at (nothing may write to it).
  QString planned_, plannedPlan_;

  // A copy of simulated session `which` (1 or 2) at `to`.
  bool session(const QString& to, int which = 1) {
    return copyFolder(which == 1 ? master1_ : master2_, to);
  }

 private slots:
  void initTestCase() {
    QVERIFY(sessions_.isValid());
    master1_ = sessions_.filePath("seed7");
    master2_ = sessions_.filePath("seed8");
    QVERIFY(simulateSession(master1_, 7));
    QVERIFY(simulateSession(master2_, 8));
    planned_ = sessions_.filePath("planned/s1");
    plannedPlan_ = sessions_.filePath("planned/plan.json");
    QVERIFY(session(planned_));
    QVERIFY(plan({planned_}, plannedPlan_).exitCode == 0);
  }

  // --- plan ----------------------------------------------------------------------------------

  void planOfOneSimulation() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    const Run r = plan({s1}, p);
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    const QJsonObject j = readJson(p);
    QCOMPARE(j["format"].toString(), QString("skinstudio-batch-plan"));
    QCOMPARE(j["version"].toInt(), 1);
    QCOMPARE(j["units"].toArray().size(), 2);
    const QJsonObject fit = unitOf(j, kFit), render = unitOf(j, kRender);
    QCOMPARE(fit["stage"].toString(), QString("fit"));
    QCOMPARE(fit["output"].toString(), QString("batch/maps-sim.exr"));
    QVERIFY(fit["after"].toArray().isEmpty());
    QCOMPARE(fit["pixels"].toInteger(), qint64(96 * 96));
    // The captured inputs carry their hash: broadband.exr's is the file's.
    bool hashed = false;
    for (const auto& in : fit["inputs"].toArray())
      if (in.toObject()["path"].toString() == "broadband.exr") {
        const QByteArray sha =
            QCryptographicHash::hash(bytesOf(s1 + "/broadband.exr"), QCryptographicHash::Sha256)
                .toHex();
        QCOMPARE(in.toObject()["sha256"].toString(), QString::fromLatin1(sha));
        hashed = true;
      }
    QVERIFY(hashed);
    QCOMPARE(render["stage"].toString(), QString("render"));
    QCOMPARE(render["output"].toString(), QString("batch/render-sim-W27.png"));
    QCOMPARE(render["after"].toArray(), QJsonArray({kFit}));
    QCOMPARE(render["inputs"].toArray().size(), 1);
    QCOMPARE(render["inputs"][0]["from"].toString(), kFit);
    QCOMPARE(render["inputs"][0]["path"].toString(), QString("batch/maps-sim.exr"));
    // Planning writes nothing into the session.
    QVERIFY(!QFileInfo::exists(s1 + "/batch"));
  }

  void planRefusesBadSessionFolders_data() {
    QTest::addColumn<QString>("kind");
    QTest::addColumn<QString>("named");  // the folder the error must name
    QTest::addColumn<QString>("says");
    QTest::newRow("missing") << "missing"
                             << "gone"
                             << "no such session folder";
    QTest::newRow("neither session nor simulation") << "empty"
                                                    << "empty"
                                                    << "not a capture session";
    QTest::newRow("a file, not a folder") << "file"
                                          << "file.exr"
                                          << "";
    QTest::newRow("two sessions with the same folder name") << "duplicate"
                                                            << "b/s1"
                                                            << "folder name s1";
  }

  void planRefusesBadSessionFolders() {
    QFETCH(QString, kind);
    QFETCH(QString, named);
    QFETCH(QString, says);
    QTemporaryDir dir;
    const QString p = dir.filePath("plan.json");
    QStringList sessions;
    if (kind == "missing") {
      QVERIFY(session(dir.filePath("s1")));
      sessions = {dir.filePath("s1"), dir.filePath("gone")};
    } else if (kind == "empty") {
      QVERIFY(QDir().mkpath(dir.filePath("empty")));
      sessions = {dir.filePath("empty")};
    } else if (kind == "file") {
      QVERIFY(writeBytes(dir.filePath("file.exr"), "not a folder"));
      sessions = {dir.filePath("file.exr")};
    } else {
      QVERIFY(session(dir.filePath("a/s1")));
      QVERIFY(session(dir.filePath("b/s1"), 2));
      sessions = {dir.filePath("a/s1"), dir.filePath("b/s1")};
    }
    const Run r = plan(sessions, p);
    // A bad folder is a skin::Error (exit 1), not a usage error (exit 2).
    QVERIFY2(r.exitCode == 1, qPrintable(describe(r)));
    QVERIFY2(text(r.err).contains(dir.filePath(named)), qPrintable(describe(r)));
    QVERIFY2(text(r.err).contains(says), qPrintable(describe(r)));
    QVERIFY2(!QFileInfo::exists(p), "a plan was written after an error");
  }

  // A capture session of the emulated rig: one fit per camera, decoded as its fit hint says,
  // each input hashed; an interrupted session (a crash after its first file) is refused.
  void planOfACaptureSession() {
    QTemporaryDir dir;
    const QString s = dir.filePath("S1"), p = dir.filePath("plan.json");
    const Run capture = run({"capture", "session", "--emulated", "--emulate-count", "2",
                             "--emulate-size", "96x64", "-o", s});
    QVERIFY2(capture.exitCode == 0, qPrintable(describe(capture)));
    QVERIFY2(plan({s}, p, {"--steps", "fit"}).exitCode == 0, "plan of a capture session");
    const QJsonObject j = readJson(p);
    QCOMPARE(j["units"].toArray().size(), 2);
    const QJsonObject fit = unitOf(j, "S1/fit/EMU800D0002");
    QCOMPARE(fit["output"].toString(), QString("batch/maps-EMU800D0002.exr"));
    const QJsonArray args = fit["args"].toArray();
    QVERIFY(args.contains(QJsonValue("EMU800D0002/EMU800D0002_d65m_0001.jpg")));
    const QJsonObject info = readJson(s + "/session.json");
    const QString white = QString::number(info["fit_hint"].toObject()["white_level"].toDouble());
    QVERIFY2(args.contains(QJsonValue(white)), "the session's white level travels with the plan");
    const QJsonObject in = fit["inputs"].toArray()[0].toObject();
    QCOMPARE(in["sha256"].toString().size(), 64);
    const Run r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QCOMPARE(jsonOf(r)["ran"].toInt(), 2);
    QVERIFY(QFileInfo::exists(s + "/batch/maps-EMU800D0001.exr"));

    const QString broken = dir.filePath("S2");
    const Run crashed = run({"capture", "session", "--emulated", "--emulate-count", "2",
                             "--emulate-size", "96x64", "-o", broken},
                            {{"SKINSTUDIO_FAULT_KILL_AFTER_FILES", "1"}});
    QVERIFY(crashed.exitCode != 0);
    const Run refused = plan({broken}, dir.filePath("plan2.json"));
    QCOMPARE(refused.exitCode, 1);
    QVERIFY2(text(refused.err).contains(broken) && text(refused.err).contains("not complete"),
             qPrintable(describe(refused)));
  }

  void planWithoutOutputIsAUsageError() {
    QTemporaryDir dir;
    QVERIFY(session(dir.filePath("s1")));
    const Run r = run({"batch", "plan", dir.filePath("s1")});
    QVERIFY2(r.exitCode == 2, qPrintable(describe(r)));
    QVERIFY2(text(r.err).contains("--output"), qPrintable(describe(r)));
  }

  // --- hand-edited plans -----------------------------------------------------------------------

  void editedPlansAreRefused_data() {
    QTest::addColumn<QString>("edit");
    QTest::addColumn<QString>("says");
    QTest::newRow("cycle") << "cycle"
                           << "cycle";
    QTest::newRow("output above the session") << "../x.exr"
                                              << "under batch/";
    QTest::newRow("output over a captured file") << "broadband.exr"
                                                 << "under batch/";
    QTest::newRow("output out of batch/ through ..") << "batch/../broadband.exr"
                                                     << "under batch/";
    QTest::newRow("absolute output") << "/tmp/x.exr"
                                     << "under batch/";
    QTest::newRow("version 2") << "version"
                               << "version 2";
    QTest::newRow("not JSON") << "not json"
                              << "not valid JSON";
    QTest::newRow("wrong format") << "format"
                                  << "format";
    QTest::newRow("unknown dependency") << "unknown after"
                                        << "unknown unit";
    QTest::newRow("a unit running batch") << "batch args"
                                          << "batch commands";
  }

  void editedPlansAreRefused() {
    QFETCH(QString, edit);
    QFETCH(QString, says);
    QTemporaryDir dir;
    const QString s1 = planned_, p = dir.filePath("plan.json");
    QJsonObject j = readJson(plannedPlan_);
    QVERIFY(!unitOf(j, kFit).isEmpty());
    if (edit == "cycle") {
      // The fit waits for the render, which waits for the fit.
      j = withUnit(j, kFit, [](QJsonObject& u) { u["after"] = QJsonArray({kRender}); });
    } else if (edit == "version") {
      j["version"] = 2;
    } else if (edit == "format") {
      j["format"] = "skinstudio-something-else";
    } else if (edit == "unknown after") {
      j = withUnit(j, kRender, [](QJsonObject& u) {
        u["after"] = QJsonArray({kFit, QString("s1/fit/elsewhere")});
      });
    } else if (edit == "batch args") {
      j = withUnit(j, kFit, [](QJsonObject& u) {
        u["args"] = QJsonArray({"batch", "run", "plan.json", "{output}"});
      });
    } else if (edit != "not json") {
      j = withUnit(j, kFit, [&](QJsonObject& u) { u["output"] = edit; });
    }
    if (edit == "not json")
      QVERIFY(writeBytes(p, "{\"format\": \"skinstudio-batch-plan\", \"version\": 1, units"));
    else
      QVERIFY(writeJson(p, j));
    for (const QString& command : {QString("run"), QString("status")}) {
      const Run r = run({"batch", command, p, "--json"});
      QVERIFY2(r.exitCode == 1, qPrintable(command + ": " + describe(r)));
      QVERIFY2(text(r.err).contains(p), qPrintable(command + ": " + describe(r)));
      QVERIFY2(text(r.err).contains(says), qPrintable(command + ": " + describe(r)));
    }
    // Nothing ran: no outputs, nothing written outside the session either.
    QVERIFY(!QFileInfo::exists(s1 + "/batch"));
    QVERIFY(!QFileInfo::exists(QFileInfo(s1).absolutePath() + "/x.exr"));
    QCOMPARE(bytesOf(s1 + "/broadband.exr"), bytesOf(master1_ + "/broadband.exr"));
  }

  // An output must be a file under batch/, beside the others: not the folder itself, and not in
  // the records' folder (where it could replace another unit's record).
  void outputsAreFilesBesideTheOthers_data() {
    QTest::addColumn<QString>("output");
    QTest::newRow("the batch folder itself") << "batch";
    QTest::newRow("the batch folder with a slash") << "batch/";
    QTest::newRow("in the records folder") << "batch/.units/maps-sim.exr.json";
  }

  void outputsAreFilesBesideTheOthers() {
    QFETCH(QString, output);
    QTemporaryDir dir;
    const QString p = dir.filePath("plan.json");
    // The render writes `output` (nothing reads it).
    QVERIFY(writeJson(p, withUnit(readJson(plannedPlan_), kRender,
                                  [&](QJsonObject& u) { u["output"] = output; })));
    const Run r = run({"batch", "status", p, "--json"});
    QVERIFY2(r.exitCode == 1 && text(r.err).contains("under batch/"), qPrintable(describe(r)));
  }

  // --- local runs ----------------------------------------------------------------------------

  void runResumesWhereItStopped() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    QVERIFY(plan({s1}, p).exitCode == 0);

    Run r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QJsonObject j = jsonOf(r);
    QCOMPARE(j["units"].toInt(), 2);
    QCOMPARE(j["ran"].toInt(), 2);
    QCOMPARE(j["skipped"].toInt(), 0);
    QCOMPARE(j["failed"].toInt(), 0);
    QCOMPARE(j["not_run"].toInt(), 0);
    QVERIFY(j["failures"].toArray().isEmpty());
    QCOMPARE(outputsOf(s1), QStringList({"maps-sim.exr", "render-sim-W27.png"}));
    QVERIFY(QFileInfo(s1 + "/batch/maps-sim.exr").size() > 0);
    QVERIFY(QFileInfo(s1 + "/batch/render-sim-W27.png").size() > 0);
    QVERIFY(QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.json"));
    QVERIFY(QFileInfo::exists(s1 + "/batch/.units/render-sim-W27.png.json"));
    // Only records in .units: no failure record after success.
    QCOMPARE(QDir(s1 + "/batch/.units").entryList(QDir::Files | QDir::Hidden, QDir::Name),
             QStringList({"maps-sim.exr.json", "render-sim-W27.png.json"}));
    const QByteArray render = bytesOf(s1 + "/batch/render-sim-W27.png");
    const QByteArray maps = bytesOf(s1 + "/batch/maps-sim.exr");

    QJsonObject st = statusOf(p);
    QCOMPARE(st["total"].toInt(), 2);
    QCOMPARE(st["counts"].toObject(), QJsonObject({{"done", 2}}));
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("done"));
    QCOMPARE(statusRow(st, kFit)["stage"].toString(), QString("fit"));
    QCOMPARE(statusRow(st, kRender)["state"].toString(), QString("done"));

    // Again: nothing to do.
    r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    j = jsonOf(r);
    QCOMPARE(j["ran"].toInt(), 0);
    QCOMPARE(j["skipped"].toInt(), 2);
    QCOMPARE(bytesOf(s1 + "/batch/maps-sim.exr"), maps);

    // One output lost: that unit (only) is not done, and the next run makes it (only) again.
    QVERIFY(QFile::remove(s1 + "/batch/render-sim-W27.png"));
    st = statusOf(p);
    const QString state = statusRow(st, kRender)["state"].toString();
    QVERIFY2(state == "stale" || state == "ready", qPrintable(state));
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("done"));
    r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    j = jsonOf(r);
    QCOMPARE(j["ran"].toInt(), 1);
    QCOMPARE(j["skipped"].toInt(), 1);
    QCOMPARE(bytesOf(s1 + "/batch/render-sim-W27.png"), render);
    QCOMPARE(bytesOf(s1 + "/batch/maps-sim.exr"), maps);
    QCOMPARE(statusOf(p)["counts"].toObject(), QJsonObject({{"done", 2}}));

    // An output changed by hand is not done either: the fit runs again, and so does the render
    // that read the old maps.
    QVERIFY(writeBytes(s1 + "/batch/maps-sim.exr", maps + "tampered"));
    st = statusOf(p);
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("stale"));
    r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QCOMPARE(jsonOf(r)["ran"].toInt(), 2);
    QCOMPARE(bytesOf(s1 + "/batch/maps-sim.exr"), maps);
    QCOMPARE(bytesOf(s1 + "/batch/render-sim-W27.png"), render);

    // A captured input changed after the run: the fit is stale, and running it is refused
    // (the plan must be made again).
    QVERIFY(writeBytes(s1 + "/broadband.exr", bytesOf(s1 + "/broadband.exr") + "x"));
    st = statusOf(p);
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("stale"));
    QVERIFY2(statusRow(st, kFit)["why"].toString().contains("broadband.exr"),
             qPrintable(QJsonDocument(st).toJson()));
    r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 1, qPrintable(describe(r)));
    QVERIFY2(jsonOf(r)["failures"][0]["error"].toString().contains("changed since the plan"),
             qPrintable(describe(r)));
    QCOMPARE(bytesOf(s1 + "/batch/maps-sim.exr"), maps);  // the old output stays
  }

  void unitSkipsADoneUnitUnlessForced() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    QVERIFY(plan({s1}, p, {"--steps", "fit"}).exitCode == 0);
    QCOMPARE(readJson(p)["units"].toArray().size(), 1);
    Run r = run({"batch", "unit", p, "--unit", kFit, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    const QString record = s1 + "/batch/.units/maps-sim.exr.json";
    const QByteArray first = bytesOf(record);
    QVERIFY(!first.isEmpty());
    r = run({"batch", "unit", p, "--unit", kFit, "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QCOMPARE(bytesOf(record), first);  // skipped: the record is untouched
    r = run({"batch", "unit", p, "--unit", kFit, "--force", "--json"});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QVERIFY(bytesOf(record) != first);  // ran again: a new record (its time)
    r = run({"batch", "unit", p, "--unit", "s1/fit/nothing"});
    QVERIFY2(r.exitCode != 0 && text(r.err).contains("s1/fit/nothing"), qPrintable(describe(r)));
  }

  void changedInputIsRefused_data() {
    QTest::addColumn<bool>("sameSize");
    QTest::newRow("bytes appended") << false;
    QTest::newRow("one byte changed, same size") << true;
  }

  void changedInputIsRefused() {
    QFETCH(bool, sameSize);
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    QVERIFY(plan({s1}, p).exitCode == 0);
    QByteArray bb = bytesOf(s1 + "/broadband.exr");
    if (sameSize)
      bb[bb.size() - 10] = char(bb[bb.size() - 10] ^ 0x5a);
    else
      bb += "appended";
    QVERIFY(writeBytes(s1 + "/broadband.exr", bb));

    const Run r = run({"batch", "run", p, "--json"});
    QVERIFY2(r.exitCode == 1, qPrintable(describe(r)));
    const QJsonObject j = jsonOf(r);
    QVERIFY2(!j.isEmpty(), qPrintable(describe(r)));  // the report, although it failed
    QCOMPARE(j["units"].toInt(), 2);
    QCOMPARE(j["ran"].toInt(), 0);
    QCOMPARE(j["failed"].toInt(), 1);
    const QJsonArray failures = j["failures"].toArray();
    QCOMPARE(failures.size(), 1);
    QCOMPARE(failures[0]["unit"].toString(), kFit);
    const QString error = failures[0]["error"].toString();
    QVERIFY2(error.contains("broadband.exr"), qPrintable(error));
    QVERIFY2(error.contains("changed since the plan was made"), qPrintable(error));
    // The render waits for a fit that failed: not run, and counted so.
    QCOMPARE(j["not_run"].toInt(), 1);
    QVERIFY2(accountedFor(j), qPrintable(text(r.out)));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/maps-sim.exr"));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/render-sim-W27.png"));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.json"));
    const QJsonObject st = statusOf(p);
    QCOMPARE(statusRow(st, kRender)["state"].toString(), QString("waiting"));
    // The refusal is what status shows for the fit, until the plan is made again.
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("failed"));
    QVERIFY(statusRow(st, kFit)["why"].toString().contains("changed since the plan was made"));

    // `batch unit` refuses it the same way.
    const Run u = run({"batch", "unit", p, "--unit", kFit});
    QVERIFY2(u.exitCode == 1, qPrintable(describe(u)));
    QVERIFY2(text(u.err).contains("changed since the plan was made"), qPrintable(describe(u)));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/maps-sim.exr"));
  }

  void failedAttemptIsRetried() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    QVERIFY(plan({s1}, p).exitCode == 0);
    const Run r =
        run({"batch", "run", p, "--json"}, {{"SKINSTUDIO_BATCH_FAULT", "fail-once:" + kFit}});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    const QJsonObject j = jsonOf(r);
    QCOMPARE(j["ran"].toInt(), 2);
    QCOMPARE(j["failed"].toInt(), 0);
    QVERIFY(j["failures"].toArray().isEmpty());
    QCOMPARE(outputsOf(s1), QStringList({"maps-sim.exr", "render-sim-W27.png"}));
    // The success replaced the failure record.
    QVERIFY(!QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.failed.json"));
    QCOMPARE(statusOf(p)["counts"].toObject(), QJsonObject({{"done", 2}}));
  }

  void noRetriesLeavesTheFailureForTheNextRun() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    QVERIFY(session(s1));
    QVERIFY(plan({s1}, p).exitCode == 0);
    const std::vector<std::pair<QString, QString>> fault = {
        {"SKINSTUDIO_BATCH_FAULT", "hold:nothing,fail-once:" + kFit}};
    Run r = run({"batch", "run", p, "--retries", "0", "--json"}, fault);
    QVERIFY2(r.exitCode == 1, qPrintable(describe(r)));
    QJsonObject j = jsonOf(r);
    QVERIFY2(!j.isEmpty(), qPrintable(describe(r)));
    QCOMPARE(j["ran"].toInt(), 0);
    QCOMPARE(j["failed"].toInt(), 1);
    QCOMPARE(j["not_run"].toInt(), 1);
    QVERIFY2(accountedFor(j), qPrintable(text(r.out)));
    const QJsonArray failures = j["failures"].toArray();
    QCOMPARE(failures.size(), 1);
    QCOMPARE(failures[0]["unit"].toString(), kFit);
    QCOMPARE(failures[0]["attempts"].toInt(), 1);
    QVERIFY2(failures[0]["error"].toString().contains("injected fault"), qPrintable(describe(r)));
    QVERIFY(outputsOf(s1).isEmpty());
    QVERIFY(QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.failed.json"));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.json"));

    const QJsonObject st = statusOf(p);
    QCOMPARE(statusRow(st, kFit)["state"].toString(), QString("failed"));
    QCOMPARE(statusRow(st, kFit)["failed_attempts"].toInt(), 1);
    QVERIFY(statusRow(st, kFit)["why"].toString().contains("injected fault"));
    QCOMPARE(statusRow(st, kRender)["state"].toString(), QString("waiting"));
    QCOMPARE(st["counts"].toObject(), QJsonObject({{"failed", 1}, {"waiting", 1}}));

    // The fault fails only the first attempt: the next run completes.
    r = run({"batch", "run", p, "--retries", "0", "--json"}, fault);
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    j = jsonOf(r);
    QCOMPARE(j["ran"].toInt(), 2);
    QCOMPARE(j["failed"].toInt(), 0);
    QCOMPARE(outputsOf(s1), QStringList({"maps-sim.exr", "render-sim-W27.png"}));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.failed.json"));
    QCOMPARE(statusOf(p)["counts"].toObject(), QJsonObject({{"done", 2}}));
  }

  void runOptionsAreChecked() {
    const QString s1 = planned_, p = plannedPlan_;
    for (const QStringList& bad : {QStringList{"--jobs", "0"}, QStringList{"--retries", "-1"},
                                   QStringList{"--retries", "11"}}) {
      const Run r = run(QStringList{"batch", "run", p} + bad);
      QVERIFY2(r.exitCode != 0 && text(r.err).contains(bad[0]), qPrintable(describe(r)));
    }
    QVERIFY(!QFileInfo::exists(s1 + "/batch"));
  }

  // The same sessions give the same bytes, one unit at a time or two at once (each with half
  // the threads).
  void jobsDoNotChangeTheBytes() {
    QTemporaryDir dir;
    for (const QString& copy : {QString("a"), QString("b")}) {
      QVERIFY(session(dir.filePath(copy + "/s1"), 1));
      QVERIFY(session(dir.filePath(copy + "/s2"), 2));
      QVERIFY(plan({dir.filePath(copy + "/s1"), dir.filePath(copy + "/s2")},
                   dir.filePath(copy + ".json"))
                  .exitCode == 0);
    }
    Run r = run({"batch", "run", dir.filePath("a.json"), "--jobs", "1", "--json"});
    QVERIFY2(r.exitCode == 0 && jsonOf(r)["ran"].toInt() == 4, qPrintable(describe(r)));
    r = run({"batch", "run", dir.filePath("b.json"), "--jobs", "2", "--json"});
    QVERIFY2(r.exitCode == 0 && jsonOf(r)["ran"].toInt() == 4, qPrintable(describe(r)));
    for (const QString& s : {QString("s1"), QString("s2")}) {
      const QString a = dir.filePath("a/" + s), b = dir.filePath("b/" + s);
      QCOMPARE(outputsOf(a), QStringList({"maps-sim.exr", "render-sim-W27.png"}));
      QCOMPARE(outputsOf(b), outputsOf(a));
      for (const QString& f : outputsOf(a)) {
        const QByteArray x = bytesOf(a + "/batch/" + f);
        QVERIFY(!x.isEmpty());
        QVERIFY2(x == bytesOf(b + "/batch/" + f), qPrintable(s + "/batch/" + f + " differs"));
      }
    }
    // Two different sessions gave different maps (the comparison above can tell).
    QVERIFY(bytesOf(dir.filePath("a/s1/batch/maps-sim.exr")) !=
            bytesOf(dir.filePath("a/s2/batch/maps-sim.exr")));
  }

  // SIGTERM after the command finished and before the output is moved into place: nothing is
  // installed or recorded, and the temporary folder is gone.
  void killedUnitLeavesNothing() {
    QTemporaryDir dir;
    const QString s1 = dir.filePath("s1"), p = dir.filePath("plan.json");
    const QString tmp = dir.filePath("tmp");
    QVERIFY(session(s1));
    QVERIFY(QDir().mkpath(tmp));
    QVERIFY(plan({s1}, p).exitCode == 0);

    QProcess unit;
    QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
    env.insert("SKINSTUDIO_BATCH_FAULT", "hold:" + kFit);
    env.insert("TMPDIR", tmp);
    unit.setProcessEnvironment(env);
    unit.start(QStringLiteral(SKINSTUDIO_BIN), {"batch", "unit", p, "--unit", kFit});
    QVERIFY2(unit.waitForStarted(10000), qPrintable(unit.errorString()));

    QElapsedTimer t;
    t.start();
    QString held;
    while (held.isEmpty() && t.elapsed() < 60000 && unit.state() == QProcess::Running) {
      for (const QString& d : unitTemporaries(tmp))
        if (QFileInfo::exists(tmp + "/" + d + "/maps-sim.exr")) held = d;
      if (held.isEmpty()) QThread::msleep(50);
    }
    if (held.isEmpty()) {
      unit.kill();
      unit.waitForFinished(10000);
      QFAIL(qPrintable("the unit never held its output: " + text(unit.readAllStandardError())));
    }
    // The command wrote its output; the unit holds it until stopped.
    QThread::msleep(200);
    QCOMPARE(unit.state(), QProcess::Running);
    QVERIFY(!QFileInfo::exists(s1 + "/batch/maps-sim.exr"));
    QCOMPARE(::kill(static_cast<pid_t>(unit.processId()), SIGTERM), 0);
    QVERIFY2(unit.waitForFinished(30000), "the unit did not end after SIGTERM");
    const QString err = text(unit.readAllStandardError());
    // It ended itself (cleaning up), rather than being ended by the signal.
    QCOMPARE(unit.exitStatus(), QProcess::NormalExit);
    QVERIFY2(unit.exitCode() != 0, qPrintable(err));
    QVERIFY2(err.contains("signal"), qPrintable(err));

    QVERIFY(!QFileInfo::exists(s1 + "/batch/maps-sim.exr"));
    QVERIFY(!QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.json"));
    const QStringList left =
        QDir(s1 + "/batch").entryList(QDir::AllEntries | QDir::Hidden | QDir::NoDotAndDotDot);
    for (const QString& f : left)
      QVERIFY2(f == ".units" || !f.startsWith('.'), qPrintable("left in batch/: " + f));
    QVERIFY2(outputsOf(s1).isEmpty(), qPrintable(outputsOf(s1).join(", ")));
    QVERIFY2(unitTemporaries(tmp).isEmpty(), qPrintable(unitTemporaries(tmp).join(", ")));

    // Not done; it runs to completion without the fault.
    QCOMPARE(statusRow(statusOf(p), kFit)["state"].toString(), QString("ready"));
    const Run r = run({"batch", "unit", p, "--unit", kFit}, {{"TMPDIR", tmp}});
    QVERIFY2(r.exitCode == 0, qPrintable(describe(r)));
    QCOMPARE(outputsOf(s1), QStringList({"maps-sim.exr"}));
    QVERIFY(QFileInfo::exists(s1 + "/batch/.units/maps-sim.exr.json"));
    QVERIFY(unitTemporaries(tmp).isEmpty());
  }
};

QTEST_GUILESS_MAIN(TestBatch)
#include "test_batch.moc"

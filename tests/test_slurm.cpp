// `skinstudio batch slurm` and `batch status` against a real single-node Slurm cluster (Debian's
// slurm-wlm and munge), started in a folder of the test by tests/slurm/cluster.sh and stopped at
// the end. Skipped, saying so, where the cluster cannot run (not root).
#include <signal.h>

#include <QDir>
#include <QElapsedTimer>
#include <QJsonArray>
#include <QTemporaryDir>
#include <QThread>
#include <QtTest>

#include "tests/batch_support.h"

using namespace batchtest;

namespace {

QJsonObject status(const QString& plan) {
  return jsonOf(run({"batch", "status", plan, "--json"}));
}

QJsonObject unitRow(const QJsonObject& status, const QString& id) {
  for (const auto& u : status["units"].toArray())
    if (u.toObject()["unit"].toString() == id) return u.toObject();
  return {};
}

// Polls `batch status` until no unit is pending, starting, running or completing (at most
// `seconds`): a cancelled task is "completing" while Slurm waits for its processes to end.
QJsonObject settled(const QString& plan, int seconds = 180) {
  QElapsedTimer t;
  t.start();
  QJsonObject s;
  while (t.elapsed() < seconds * 1000) {
    s = status(plan);
    const QJsonObject counts = s["counts"].toObject();
    const bool active = counts.contains("pending") || counts.contains("configuring") ||
                        counts.contains("running") || counts.contains("completing");
    if (!s.isEmpty() && !active) return s;
    QThread::msleep(250);
  }
  qWarning("still not settled: %s", QJsonDocument(s).toJson().constData());
  return {};
}

QString stateOf(const QJsonObject& status, const QString& id) {
  return unitRow(status, id)["state"].toString();
}

}  // namespace

class TestSlurm : public QObject {
  Q_OBJECT

 private:
  QTemporaryDir dir_;
  bool started_ = false;

  QString path(const QString& name) const { return dir_.filePath(name); }

 private slots:
  void initTestCase() {
    QVERIFY(dir_.isValid());
    QProcess p;
    p.start("bash", {SKIN_CLUSTER_SCRIPT, "start", path("cluster")});
    QVERIFY(p.waitForFinished(120000));
    const QByteArray err = p.readAllStandardError();
    if (p.exitCode() == 77) QSKIP(qPrintable("no Slurm cluster here: " + err.trimmed()));
    QVERIFY2(p.exitCode() == 0, err.constData());
    started_ = true;
    const QByteArray line = p.readAllStandardOutput().trimmed();
    QVERIFY2(line.startsWith("SLURM_CONF="), line.constData());
    // The skinstudio processes (sbatch, squeue) and the jobs (sbatch exports the submitter's
    // environment) find the private cluster through it.
    qputenv("SLURM_CONF", line.mid(int(strlen("SLURM_CONF="))));
  }

  void cleanupTestCase() {
    if (!started_) return;
    QProcess p;
    p.start("bash", {SKIN_CLUSTER_SCRIPT, "stop", path("cluster")});
    p.waitForFinished(120000);
  }

  // Two sessions through job arrays end byte-identical to a local run; a unit that fails once is
  // reported as failed (its stage's dependants cancelled by Slurm) and the next submission runs
  // only what is left.
  void arraysMatchALocalRun() {
    for (const QString s : {"a", "b"})
      QVERIFY(simulateSession(path("local/" + s), s == "a" ? 5 : 6));
    QVERIFY(copyFolder(path("local"), path("cluster-run")));
    const QString local = path("local/plan.json"), remote = path("cluster-run/plan.json");
    for (const auto& [plan, base] :
         {std::pair{local, path("local")}, {remote, path("cluster-run")}})
      QCOMPARE(run({"batch", "plan", base + "/a", base + "/b", "--render-lights", "W27,Blue", "-o",
                    plan})
                   .exitCode,
               0);
    const Run here = run({"batch", "run", local, "--json"});
    QVERIFY2(here.exitCode == 0, here.err.constData());

    const Run first = run({"batch", "slurm", remote, "--cpus", "1", "--submit", "--json"},
                          {{"SKINSTUDIO_BATCH_FAULT", "fail-once:b/fit/sim"}});
    QVERIFY2(first.exitCode == 0, first.err.constData());
    const QJsonArray stages = jsonOf(first)["stages"].toArray();
    QCOMPARE(stages.size(), 2);
    QCOMPARE(stages[0].toObject()["units"].toInt(), 2);
    QCOMPARE(stages[1].toObject()["units"].toInt(), 4);
    QVERIFY(!stages[1].toObject()["job_id"].toString().isEmpty());
    QVERIFY(bytesOf(stages[1].toObject()["script"].toString()).contains("#SBATCH --array=0-3"));

    const QJsonObject s1 = settled(remote);
    QVERIFY(!s1.isEmpty());
    QCOMPARE(stateOf(s1, "a/fit/sim"), QString("done"));
    QCOMPARE(stateOf(s1, "b/fit/sim"), QString("failed"));
    QCOMPARE(unitRow(s1, "b/fit/sim")["slurm"].toObject()["state"].toString(), QString("FAILED"));
    QVERIFY(unitRow(s1, "b/fit/sim")["why"].toString().contains("injected"));
    for (const QString id : {"a/render/sim/W27", "b/render/sim/Blue"})
      QCOMPARE(stateOf(s1, id), QString("cancelled"));  // afterok never satisfied
    QVERIFY(!QFile::exists(path("cluster-run/b/batch/maps-sim.exr")));

    const Run second = run({"batch", "slurm", remote, "--cpus", "1", "--submit", "--json"},
                           {{"SKINSTUDIO_BATCH_FAULT", "fail-once:b/fit/sim"}});
    QVERIFY2(second.exitCode == 0, second.err.constData());
    QCOMPARE(jsonOf(second)["done"].toInt(), 1);  // a's fit is not submitted again
    QCOMPARE(jsonOf(second)["stages"].toArray()[0].toObject()["units"].toInt(), 1);
    const QJsonObject s2 = settled(remote);
    QCOMPARE(s2["counts"].toObject()["done"].toInt(), 6);

    for (const QString s : {"a", "b"}) {
      const QStringList files = outputsOf(path("local/" + s));
      QCOMPARE(files, outputsOf(path("cluster-run/" + s)));
      QCOMPARE(files.size(), 3);  // maps and two renders, nothing hidden
      for (const QString& f : files) {
        QVERIFY2(bytesOf(path("local/" + s + "/batch/" + f)) ==
                     bytesOf(path("cluster-run/" + s + "/batch/" + f)),
                 qPrintable(s + "/batch/" + f + " differs between the local and the Slurm run"));
      }
    }
  }

  // scancel of a running array task: the unit ends, nothing lands in the session and its
  // node-local temporary folder is gone; a submission while a task is active is refused.
  void killedTaskLeavesNothing() {
    QVERIFY(simulateSession(path("killed/c"), 7));
    const QString plan = path("killed/plan.json");
    QCOMPARE(run({"batch", "plan", path("killed/c"), "--steps", "fit", "-o", plan}).exitCode, 0);
    QDir().mkpath(path("node-tmp"));
    const std::vector<std::pair<QString, QString>> env = {
        {"SKINSTUDIO_BATCH_FAULT", "hold:c/fit/sim"}, {"TMPDIR", path("node-tmp")}};
    QCOMPARE(run({"batch", "slurm", plan, "--cpus", "1", "--submit"}, env).exitCode, 0);
    // Running, its command finished: the output waits in the temporary folder.
    QElapsedTimer t;
    t.start();
    QString task;
    while (t.elapsed() < 120000) {
      const QJsonObject s = status(plan);
      const QStringList held = QDir(path("node-tmp")).entryList({"skinstudio-unit-*"}, QDir::Dirs);
      if (stateOf(s, "c/fit/sim") == "running" && held.size() == 1 &&
          QFile::exists(path("node-tmp/" + held[0] + "/maps-sim.exr"))) {
        task = unitRow(s, "c/fit/sim")["slurm"].toObject()["task"].toString();
        break;
      }
      QThread::msleep(100);
    }
    QVERIFY2(!task.isEmpty(), "the held unit never ran");
    const Run again = run({"batch", "slurm", plan, "--cpus", "1", "--submit"});
    QCOMPARE(again.exitCode, 1);
    QVERIFY2(again.err.contains("RUNNING") && again.err.contains("scancel"), again.err.constData());

    QProcess cancel;
    cancel.start("scancel", {task});
    QVERIFY(cancel.waitForFinished(30000));
    QCOMPARE(cancel.exitCode(), 0);
    const QJsonObject s = settled(plan, 60);
    QCOMPARE(stateOf(s, "c/fit/sim"), QString("cancelled"));
    QCOMPARE(outputsOf(path("killed/c")), QStringList{});  // no output, no hidden temporary
    QVERIFY(!QFile::exists(path("killed/c/batch/.units/maps-sim.exr.json")));
    QCOMPARE(QDir(path("node-tmp")).entryList(QDir::AllEntries | QDir::NoDotAndDotDot),
             QStringList{});
  }
};

QTEST_GUILESS_MAIN(TestSlurm)
#include "test_slurm.moc"

#pragma once
// What the batch tests share: the real skinstudio binary with extra environment, and small
// simulated sessions to plan over.
#include <QDir>
#include <QDirIterator>
#include <QFile>
#include <QFileInfo>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QProcessEnvironment>
#include <QString>
#include <QStringList>
#include <QtTest>
#include <utility>
#include <vector>

namespace batchtest {

struct Run {
  int exitCode = -1;
  QByteArray out, err;
};

// skinstudio ARGS with `env` on top of this environment; -1 when it did not end in 4 minutes.
inline Run run(const QStringList& args, const std::vector<std::pair<QString, QString>>& env = {}) {
  QProcess p;
  QProcessEnvironment e = QProcessEnvironment::systemEnvironment();
  for (const auto& [k, v] : env) e.insert(k, v);
  p.setProcessEnvironment(e);
  p.start(QStringLiteral(SKINSTUDIO_BIN), args);
  if (!p.waitForFinished(240000)) {
    p.kill();
    p.waitForFinished();
    return {};
  }
  return {p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1, p.readAllStandardOutput(),
          p.readAllStandardError()};
}

// The one JSON object `--json` printed (also for a run that failed with a report).
inline QJsonObject jsonOf(const Run& r) {
  return QJsonDocument::fromJson(r.out).object();
}

// A small simulated capture pair (96 × 96 face) in a new folder `dir` (its parent is made).
inline bool simulateSession(const QString& dir, int seed) {
  QDir().mkpath(QFileInfo(dir).absolutePath());  // the simulator makes `dir`, not its parent
  const Run r = run(
      {"simulate", "capture-pair", "--size", "96x96", "--seed", QString::number(seed), "-o", dir});
  if (r.exitCode != 0) qWarning("simulate: %s", r.err.constData());
  return r.exitCode == 0;
}

inline bool copyFolder(const QString& from, const QString& to) {
  if (!QDir().mkpath(to)) return false;
  QDirIterator it(from, QDir::Files | QDir::Hidden | QDir::NoDotAndDotDot,
                  QDirIterator::Subdirectories);
  while (it.hasNext()) {
    const QString f = it.next();
    const QString target = to + "/" + QDir(from).relativeFilePath(f);
    QDir().mkpath(QFileInfo(target).absolutePath());
    if (!QFile::copy(f, target)) return false;
  }
  return true;
}

inline QByteArray bytesOf(const QString& path) {
  QFile f(path);
  return f.open(QIODevice::ReadOnly) ? f.readAll() : QByteArray();
}

// The files of a session's batch folder, hidden ones too (not the records folder), by name.
inline QStringList outputsOf(const QString& session) {
  return QDir(session + "/batch").entryList(QDir::Files | QDir::Hidden, QDir::Name);
}

}  // namespace batchtest

#pragma once
// Running the skinstudio executable from a test: its exit code and both output streams.
#include <QByteArray>
#include <QProcess>
#include <QStringList>

namespace skin::test {

struct Run {
  int exitCode = -1;  // -1: it crashed or did not finish within four minutes
  QByteArray out, err;
};

inline Run run(const QStringList& args) {
  QProcess p;
  p.start(QStringLiteral(SKINSTUDIO_BIN), args);
  if (!p.waitForFinished(240000)) {
    p.kill();
    return {};
  }
  return {p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1, p.readAllStandardOutput(),
          p.readAllStandardError()};
}

}  // namespace skin::test

// The command line against hostile outputs and arguments (docs/hard-cases.md has the readers'
// and formulas' cases): a run never writes through a device, FIFO, folder or link, never
// overwrites one of its inputs, and a path that is not UTF-8 never turns a finished run into an
// "internal error".
#include <sys/stat.h>

#include <QJsonDocument>
#include <QProcess>
#include <QTemporaryDir>
#include <QtTest>
#include <filesystem>
#include <fstream>

#include "core/util/sha256.h"

namespace {

struct Run {
  int exitCode = -1;
  QByteArray out, err;
};

Run run(const QStringList& args, const QString& dir = {}) {
  QProcess p;
  if (!dir.isEmpty()) p.setWorkingDirectory(dir);
  p.start(QStringLiteral(SKINSTUDIO_BIN), args);
  if (!p.waitForFinished(120000)) {
    p.kill();
    return {};
  }
  return {p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1, p.readAllStandardOutput(),
          p.readAllStandardError()};
}

void writeFile(const QString& path, const std::string& bytes) {
  std::ofstream(path.toStdString(), std::ios::binary | std::ios::trunc) << bytes;
}

const QStringList kTinyLut = {"lut", "build", "--condition", "D65", "--bins", "8,3,8,2"};

}  // namespace

class HostileCliTest : public QObject {
  Q_OBJECT
 private slots:
  // As root, renaming over /dev/full turned the device into a file; a FIFO stands in for any
  // node that is not a regular file.
  void outputsThatAreNotRegularFilesAreRefused() {
    QTemporaryDir dir;
    const QString fifo = dir.filePath("out.skinlut");
    QCOMPARE(::mkfifo(fifo.toLocal8Bit().constData(), 0600), 0);
    Run r = run(kTinyLut + QStringList{"-o", fifo});
    QCOMPARE(r.exitCode, 1);
    QVERIFY2(r.err.contains("out.skinlut") && r.err.contains("not a regular file"), r.err);
    QVERIFY(std::filesystem::is_fifo(fifo.toStdString()));

    const QString real = dir.filePath("real.skinlut"), link = dir.filePath("link.skinlut");
    writeFile(real, "keep");
    std::filesystem::create_symlink(real.toStdString(), link.toStdString());
    r = run(kTinyLut + QStringList{"-o", link});
    QCOMPARE(r.exitCode, 1);
    QVERIFY2(r.err.contains("symbolic link"), r.err);
    QCOMPARE(skin::sha256File(real.toStdString()), skin::sha256Hex("keep"));

    r = run(kTinyLut + QStringList{"-o", dir.path()});
    QCOMPARE(r.exitCode, 1);
    QVERIFY2(r.err.contains("is a folder") && !r.err.contains("Success"), r.err);
    r = run(kTinyLut + QStringList{"-o", ""});
    QCOMPARE(r.exitCode, 1);
    QVERIFY2(r.err.contains("output path is empty") && !r.err.contains("Success"), r.err);
    // Nothing but the FIFO, the file and its link is left in the folder (no temporaries).
    QCOMPARE(QDir(dir.path())
                 .entryList(QDir::AllEntries | QDir::Hidden | QDir::System | QDir::NoDotAndDotDot)
                 .size(),
             3);
  }

  // Every command that reads files and writes one refuses to write over one of its inputs, by
  // the same path or another path to the same file, before it reads anything.
  void anOutputThatIsAnInputIsRefused_data() {
    QTest::addColumn<QStringList>("args");
    QTest::newRow("fit") << QStringList{"fit",     "--broadband", "in.exr",  "--blue-mix",
                                        "mix.exr", "-o",          "./in.exr"};
    QTest::newRow("isolate") << QStringList{"isolate", "--broadband", "in.exr", "--blue-mix",
                                            "mix.exr", "-o",          "mix.exr"};
    QTest::newRow("reconstruct") << QStringList{"reconstruct", "in.exr", "--illuminant",
                                                "D65",         "-o",     "in.exr"};
    QTest::newRow("edit") << QStringList{"edit", "in.exr", "--tan", "0.1", "-o", "in.exr"};
    QTest::newRow("lut build") << QStringList{
        "lut", "build", "--condition", "D65", "--config", "config.json", "-o", "config.json"};
    QTest::newRow("nn train") << QStringList{"nn",          "train", "--config",
                                             "config.json", "-o",    "config.json"};
    QTest::newRow("render") << QStringList{"render", "in.exr", "-o", "in.exr"};
    QTest::newRow("chart detect") << QStringList{"chart", "detect", "in.exr", "-o", "in.exr"};
    QTest::newRow("antera import")
        << QStringList{"antera",  "import",    "--albedo", "in.exr", "--pigmentation",
                       "mix.exr", "--redness", "mix.exr",  "-o",     "in.exr"};
  }
  void anOutputThatIsAnInputIsRefused() {
    QFETCH(QStringList, args);
    QTemporaryDir dir;
    for (const char* name : {"in.exr", "mix.exr", "config.json"})
      writeFile(dir.filePath(name), std::string("the user's ") + name);
    const Run r = run(args, dir.path());
    QCOMPARE(r.exitCode, 1);
    QVERIFY2(r.err.contains("is an input of this command"), r.err);
    for (const char* name : {"in.exr", "mix.exr", "config.json"})
      QCOMPARE(skin::sha256File(dir.filePath(name).toStdString()),
               skin::sha256Hex(std::string("the user's ") + name));
  }

  // A file name that is not UTF-8 (legal on Linux) in a --json result printed U+FFFD-free JSON
  // only by failing with "internal error: type_error.316" after the file was written.
  void aPathThatIsNotUtf8PrintsValidJson() {
    QTemporaryDir dir;
    QProcess p;
    p.setWorkingDirectory(dir.path());
    p.start("/bin/sh", {"-c",
                        "exec \"$0\" lut build --condition D65 --bins 8,3,8,2 -o "
                        "\"$(printf 'lut-\\377.skinlut')\" --json",
                        QStringLiteral(SKINSTUDIO_BIN)});
    QVERIFY(p.waitForFinished(120000));
    const QByteArray out = p.readAllStandardOutput();
    QVERIFY2(p.exitCode() == 0, p.readAllStandardError());
    QJsonParseError e;
    const QJsonDocument doc = QJsonDocument::fromJson(out, &e);
    QVERIFY2(e.error == QJsonParseError::NoError && doc.isObject(), out);
    QVERIFY(doc.object().value("file").toString().contains(QChar(0xFFFD)));
    QVERIFY(std::filesystem::exists(dir.path().toStdString() + "/lut-\xff.skinlut"));
  }

  // `gui --size 10xab` was an internal error (std::stoi); a bad number is a usage error naming
  // the option, before any window opens.
  void aBadNumberIsAUsageErrorNamingTheOption() {
    const std::vector<std::pair<QStringList, QByteArray>> cases = {
        {{"gui", "--size", "10xab"}, "--size"},
        {{"gui", "--size", "0x10"}, "--size"},
        {{"calibrate", "metamer", "--weights", "1,x", "-o", "rig.json"}, "--weights"}};
    QTemporaryDir dir;
    for (const auto& [args, option] : cases) {
      const Run r = run(args, dir.path());
      QCOMPARE(r.exitCode, 2);
      QVERIFY2(r.err.contains(option) && !r.err.contains("internal"), r.err);
    }
  }
};

QTEST_GUILESS_MAIN(HostileCliTest)
#include "test_hostile_cli.moc"

// Capture sessions against the emulated rig (PTP/IP camera emulators driven by the real
// libgphoto2, the LED controller emulator on a pseudo-terminal): the two-light protocol end to
// end with a fit of one view, a camera that drops mid-session and a resume, a crash (the CLI
// killed between a file landing and its journal record) and a resume that loses nothing, a full
// disk, presets and their errors.
#include <sys/resource.h>

#include <QFile>
#include <QFileInfo>
#include <QProcess>
#include <QTemporaryDir>
#include <QTest>
#include <filesystem>
#include <fstream>
#include <map>

#include "core/fit/fit.h"
#include "core/io/image_io.h"
#include "core/lut/lut.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"
#include "hardware/capture/capture_session.h"
#include "hardware/capture/journal.h"
#include "hardware/capture/rig_connection.h"
#include "tests/camera_fixtures.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::camera;
using namespace skin::capture;
using skin::test::errorOf;
namespace fs = std::filesystem;

namespace {

EmulatorRigSpec smallRig(int count) {
  return skin::test::smallEmulatorRig(count, true, /*led=*/true);
}

RigOptions quickOptions() {
  return skin::test::quickRigOptions();
}

std::vector<nlohmann::json> journal(const fs::path& dir) {
  std::vector<nlohmann::json> out;
  std::ifstream in(dir / "journal.jsonl");
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

int countEvents(const std::vector<nlohmann::json>& events, const std::string& name) {
  int n = 0;
  for (const auto& e : events) n += e.value("event", "") == name;
  return n;
}

// Every regular file under the session's camera folders with its SHA-256.
std::map<std::string, std::string> filesOf(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().parent_path() != dir)
      out[fs::relative(e.path(), dir).string()] = sha256File(e.path());
  return out;
}

double channelMean(const Image& image, int c) {
  double sum = 0;
  for (std::size_t p = 0; p < image.pixelCount(); ++p) sum += image.at(p, c);
  return sum / static_cast<double>(image.pixelCount());
}

// The controller's own report: every channel at level 0.
bool lightsDark(SphereLights& lights) {
  const nlohmann::json status = lights.status();
  for (const auto& [channel, level] : status["levels"].items())
    if (level.get<unsigned>() != 0) return false;
  return true;
}

struct Cli {
  QProcessEnvironment env;
  QString cwd;
  int code = 0;
  QProcess::ExitStatus status = QProcess::NormalExit;
  QByteArray err;
  QByteArray run(const QStringList& args, const QString& program = SKINSTUDIO_BIN,
                 QStringList prefix = {}) {
    QProcess p;
    p.setProcessEnvironment(env);
    p.setWorkingDirectory(cwd);
    p.start(prefix.isEmpty() ? program : prefix.takeFirst(), prefix + args);
    p.waitForFinished(120000);
    code = p.exitCode();
    status = p.exitStatus();
    err = p.readAllStandardError();
    return p.readAllStandardOutput();
  }
};

const QStringList kSmallBuiltInRig = {"--emulate-count", "3", "--emulate-size", "180x120"};

}  // namespace

class TestCapture : public QObject {
  Q_OBJECT

  QTemporaryDir home_;
  Cli cli_;

 private slots:
  void initTestCase() {
    QVERIFY(home_.isValid());
    qputenv("HOME", home_.path().toUtf8());
    qputenv("XDG_CONFIG_HOME", (home_.path() + "/config").toUtf8());
    qputenv("XDG_RUNTIME_DIR", (home_.path() + "/run").toUtf8());
    qunsetenv("SKINSTUDIO_CAMERA_PORTS");
    cli_.env = QProcessEnvironment::systemEnvironment();
    cli_.cwd = home_.path();
  }

  void presets() {
    const CapturePreset two = CapturePreset::builtIn("two-light");
    QCOMPARE(two.steps.size(), std::size_t(2));
    QCOMPARE(two.steps[1].setting.preset, std::string("d65m-blue"));
    QCOMPARE(CapturePreset::builtIn("two-light-chart").steps[0].role, std::string("chart"));
    const CapturePreset cal = CapturePreset::builtIn("chart-calibration");
    QCOMPARE(cal.steps.size(), std::size_t(18));  // six LEDs at three intensities
    QCOMPARE(cal.steps[1].setting.weights.at("W27"), 0.5);
    // A round trip through JSON keeps every field.
    const CapturePreset back = CapturePreset::fromJson(cal.toJson(), "round trip");
    QCOMPARE(back.toJson().dump(), cal.toJson().dump());
    QVERIFY(errorOf([] { CapturePreset::builtIn("three-light"); }).contains("two-light-chart"));
    nlohmann::json j = two.toJson();
    j["steps"][1]["light"] = "d65m";
    QVERIFY(errorOf([&] {
              CapturePreset::fromJson(j, "p.json");
            }).contains("p.json: 'steps[1].light': repeated"));
    j = two.toJson();
    j["steps"][0]["weights"] = {{"UV", 0.5}};
    j["steps"][0].erase("preset");
    QVERIFY(errorOf([&] {
              CapturePreset::fromJson(j, "p.json");
            }).contains("'steps[0].weights.UV': not an LED"));
    j = two.toJson();
    j["trigger"] = "flash";
    QVERIFY(errorOf([&] { CapturePreset::fromJson(j, "p.json"); }).contains("'trigger'"));
    j = two.toJson();
    j["colour"] = 1;
    QVERIFY(errorOf([&] { CapturePreset::fromJson(j, "p.json"); }).contains("'colour': unknown"));
  }

  // check(): a bad value per field group names the field (as the file spells it) and the value.
  void optionsCheck() {
    for (const auto& name : CapturePreset::builtInNames()) CapturePreset::builtIn(name).check();
    auto presetError = [](auto change) {
      CapturePreset p = CapturePreset::builtIn("two-light");
      change(p);
      return errorOf([&] { p.check(); });
    };
    QVERIFY(
        presetError([](CapturePreset& p) { p.filesPerCamera = 3; }).contains("'files_per_camera'"));
    QVERIFY(presetError([](CapturePreset& p) { p.settleMs = -1; }).contains("'settle_ms'"));
    QVERIFY(presetError([](CapturePreset& p) {
              p.exposure.minP99 = 2;
            }).contains("'exposure.min_p99'"));
    QVERIFY(presetError([](CapturePreset& p) { p.steps.clear(); }).contains("'steps'"));
    QVERIFY(presetError([](CapturePreset& p) {
              p.steps[1].light = p.steps[0].light;
            }).contains("repeated"));
    QVERIFY(presetError([](CapturePreset& p) { p.steps[0].role = "x"; }).contains("got 'x'"));
    QVERIFY(presetError([](CapturePreset& p) {
              p.steps[0].setting.preset.clear();
              p.steps[0].setting.weights = {{"Blue", 1.5}};
            }).contains("steps[0].weights.Blue"));
    SessionInfo info;
    info.check();
    info.fitHint = {{"input_encoding", "linear"}, {"white_level", 0.8}};
    info.check();
    info.fitHint["input_encoding"] = "log";
    QVERIFY(errorOf([&] { info.check(); }).contains("input_encoding \"log\""));
    info.fitHint["input_encoding"] = "srgb";
    info.fitHint["white_level"] = -1;
    QVERIFY(errorOf([&] { info.check(); }).contains("white_level -1"));
    RigConnectionOptions rig;
    rig.check();
    rig.builtInCount = 10;
    QVERIFY(errorOf([&] { rig.check(); }).contains("builtInCount = 10"));
    rig = {};
    rig.rig.fileTimeoutS = -1;
    QVERIFY(errorOf([&] { connectRig(rig); }).contains("fileTimeoutS = -1"));
  }

  // The journal reader: records by line, a torn tail, progress per camera.
  void journalReader() {
    const JournalText t = parseJournal("{\"event\":\"a\"}\n\nnot json\n[1]\n{\"event\":\"b\"");
    QCOMPARE(t.lines.size(), std::size_t(4));
    QCOMPARE(t.lines[1].number, 3);
    QCOMPARE(t.lines[0].record.at("event").get<std::string>(), std::string("a"));
    for (std::size_t i = 1; i < 4; ++i) QVERIFY(t.lines[i].record.is_null());  // the torn tail too
    QVERIFY(t.tornTail);
    QVERIFY(!parseJournal("{}\n").tornTail);
    const fs::path dir = fs::path(home_.path().toStdString()) / "journal-only";
    fs::create_directories(dir);
    QVERIFY(readJournal(dir).empty());
    QVERIFY(!readProgress(dir).started);
    std::ofstream(dir / "journal.jsonl")
        << R"({"event":"file","camera":"A","path":"A/A_d65m_0001.jpg"})"
        << "\n"
        << R"({"event":"exposure","path":"A/A_d65m_0001.jpg","problem":"clipped"})"
        << "\n"
        << R"({"event":"camera-failed","camera":"B","error":"gone"})"
        << "\n{\"eve";
    const CaptureProgress p = readProgress(dir);
    QVERIFY(!p.started);  // no session.json: the journal alone
    QCOMPARE(p.cameras.at("A").files, 1);
    QCOMPARE(p.cameras.at("A").warning, std::string("clipped"));
    QCOMPARE(p.cameras.at("B").warning, std::string("gone"));
    QCOMPARE(p.files, std::vector<std::string>{"A/A_d65m_0001.jpg"});
  }

  void exposureChecks() {
    QTemporaryDir d;
    const fs::path dir = d.path().toStdString();
    Image img;
    img.width = 10;
    img.height = 10;
    img.channels = 3;
    img.pixels.assign(300, 0.5f);
    writeImage(dir / "ok.png", img, PixelFormat::UInt8);
    QVERIFY(checkExposure(dir / "ok.png", {}).problem.empty());
    for (int p = 0; p < 10; ++p) img.at(static_cast<std::size_t>(p), 0) = 1.0f;  // 10 % clipped
    writeImage(dir / "clipped.png", img, PixelFormat::UInt8);
    const ExposureCheck c = checkExposure(dir / "clipped.png", {});
    QCOMPARE(c.clippedFraction, 0.1);
    QVERIFY(QString::fromStdString(c.problem).startsWith("clipped"));
    img.pixels.assign(300, 0.01f);
    writeImage(dir / "dark.png", img, PixelFormat::UInt8);
    QVERIFY(QString::fromStdString(checkExposure(dir / "dark.png", {}).problem)
                .startsWith("underexposed"));
    std::ofstream(dir / "broken.jpg") << "not a jpeg";
    QVERIFY(QString::fromStdString(checkExposure(dir / "broken.jpg", {}).problem)
                .startsWith("unreadable"));
  }

  // Nine cameras, the two lights, verify, and a joint fit of one view.
  void fullSession() {
    const EmulatorRigSpec spec = smallRig(9);
    EmulatorRig emulators(spec);
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    const RigProfile profile;
    SphereLights lights(emulators.ledDevice(), profile);
    QTemporaryDir out;
    const fs::path dir = fs::path(out.path().toStdString()) / "S001";
    SessionInfo info;
    info.subject = "S001";
    info.operatorName = "tester";
    const SessionResult r =
        session::run(dir, CapturePreset::builtIn("two-light"), info, profile, rig, lights);
    QVERIFY2(r.state == "complete", r.toJson().dump().c_str());
    QCOMPARE(r.steps.size(), std::size_t(2));
    QVERIFY(lightsDark(lights));
    const nlohmann::json s = session::readInfo(dir);
    QCOMPARE(s["subject"].get<std::string>(), std::string("S001"));
    QCOMPARE(s["state"].get<std::string>(), std::string("complete"));
    QCOMPARE(s["rig_profile"]["hash"].get<std::string>(), profile.hash());
    QCOMPARE(s["cameras"].size(), std::size_t(9));
    QCOMPARE(s["cameras"][8]["serial"].get<std::string>(), std::string("EMU800D0009"));
    const auto events = journal(dir);
    QCOMPARE(countEvents(events, "file"), 18);
    QCOMPARE(countEvents(events, "exposure"), 18);
    QCOMPARE(countEvents(events, "session-close"), 1);
    QCOMPARE(events.back()["event"].get<std::string>(), std::string("session-close"));
    for (const auto& e : events)
      if (e["event"] == "file")
        QCOMPARE(sha256File(dir / e["path"].get<std::string>()), e["sha256"].get<std::string>());
    QVERIFY(fs::exists(dir / "EMU800D0004" / "EMU800D0004_d65m-blue_0002.jpg"));
    const VerifyReport v = session::verify(dir);
    QVERIFY2(v.ok() && v.problems.empty(), v.toJson().dump().c_str());
    QCOMPARE(v.files, 18);
    QCOMPARE(v.state, std::string("complete"));

    // Each view's pair: the blue LED shows in the second shot; a joint fit of one view.
    const auto pairs = session::viewPairs(dir);
    QCOMPARE(pairs.size(), std::size_t(9));
    const Image broadband = readImage(pairs[4].broadband), blue = readImage(pairs[4].blueMix);
    QVERIFY(channelMean(blue, 2) > 1.2 * channelMean(broadband, 2));
    LutBuildOptions lo;
    lo.bins = {32, 6, 32, 3};
    const SkinModel model;
    const Lut lut = buildLut(model, makeLutCondition("led-sphere", profile, model.grid()), lo);
    FitOptions fo;
    fo.pixels.whiteLevel = spec.scene.camera.whiteLevel;
    const FitResult fit = fitImages(model, profile, lut, broadband, &blue, nullptr, fo);
    QVERIFY2(fit.stats.counts.fitted > broadband.pixelCount() / 4,
             QByteArray::number(static_cast<qulonglong>(fit.stats.counts.fitted)));
    QVERIFY2(fit.stats.residualMedian < 3, QByteArray::number(fit.stats.residualMedian));
    // A second session never writes into the first.
    QVERIFY(errorOf([&] {
              session::run(dir, CapturePreset::builtIn("two-light"), info, profile, rig, lights);
            }).contains("exists"));
    QVERIFY(errorOf([&] { session::resume(dir, rig, lights); }).contains("already closed"));
  }

  // A camera unplugged after the first light: the session stops there with the lights off and
  // the first light's files kept; after the replug, resume captures the second light again.
  void cameraDropsAndResume() {
    EmulatorRig emulators(smallRig(3));
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    const RigProfile profile;
    SphereLights lights(emulators.ledDevice(), profile);
    QTemporaryDir out;
    const fs::path dir = fs::path(out.path().toStdString()) / "drop";
    CapturePreset preset = CapturePreset::builtIn("two-light");
    preset.steps[1].prompt = "keep still";  // logged before the second light: unplug there
    const SessionResult first =
        session::run(dir, preset, {}, profile, rig, lights, {}, [&](const std::string& line) {
          if (line.find("keep still") != std::string::npos) emulators.unplug(1);
        });
    QCOMPARE(first.state, std::string("interrupted"));
    QVERIFY2(first.interruption.find("d65m-blue") != std::string::npos &&
                 first.interruption.find("EMU800D0002") != std::string::npos,
             first.interruption.c_str());
    QVERIFY(lightsDark(lights));
    const auto before = filesOf(dir);
    QCOMPARE(before.count("EMU800D0002/EMU800D0002_d65m_0001.jpg"), std::size_t(1));
    VerifyReport v = session::verify(dir);
    QVERIFY(!v.ok());
    bool stepProblem = false;
    for (const auto& p : v.problems)
      stepProblem =
          stepProblem || (p.kind == "step" && p.message.find("EMU800D0002") != std::string::npos);
    QVERIFY2(stepProblem, v.toJson().dump().c_str());
    QCOMPARE(session::interrupted(dir.parent_path()), std::vector<fs::path>{dir});

    emulators.replug(1);
    SessionResult resumed = session::resume(dir, rig, lights);
    if (resumed.state != "complete") {
      // The reconnect queued by the failure may take the first attempt.
      qInfo("first resume: %s", resumed.toJson().dump().c_str());
      resumed = session::resume(dir, rig, lights);
    }
    QVERIFY2(resumed.state == "complete", resumed.toJson().dump().c_str());
    QVERIFY(lightsDark(lights));
    const auto after = filesOf(dir);
    for (const auto& [path, hash] : before) QCOMPARE(after.at(path), hash);  // nothing lost
    v = session::verify(dir);
    QVERIFY2(v.ok(), v.toJson().dump().c_str());
    QVERIFY(session::interrupted(dir.parent_path()).empty());
    // The first light's shot stays the one resumed against; the second light has a new shot.
    const auto pairs = session::viewPairs(dir);
    QCOMPARE(pairs[1].broadband.filename().string(), std::string("EMU800D0002_d65m_0001.jpg"));
    QVERIFY(pairs[1].blueMix.filename().string() != "EMU800D0002_d65m-blue_0002.jpg");
  }

  // Cancel between the two lights (the GUI's Cancel, the CLI's Ctrl-C): the lights go dark, the
  // second light never fires, the session is interrupted and a resume completes it.
  void cancelMidSession() {
    EmulatorRig emulators(smallRig(2));
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    const RigProfile profile;
    SphereLights lights(emulators.ledDevice(), profile);
    QTemporaryDir out;
    const fs::path dir = fs::path(out.path().toStdString()) / "cancelled";
    CapturePreset preset = CapturePreset::builtIn("two-light");
    preset.steps[1].prompt = "keep still";
    CancelToken token;
    JobContext ctx;
    ctx.cancel = &token;
    QCOMPARE(errorOf([&] {
               session::run(dir, preset, {}, profile, rig, lights, ctx,
                            [&](const std::string& line) {
                              if (line.find("keep still") != std::string::npos) token.cancel();
                            });
             }),
             QString("cancelled"));
    QVERIFY(lightsDark(lights));
    const auto events = journal(dir);
    QCOMPARE(countEvents(events, "file"), 2);  // the first light's, on both cameras
    QCOMPARE(events.back()["event"].get<std::string>(), std::string("session-interrupted"));
    QCOMPARE(session::readInfo(dir)["state"].get<std::string>(), std::string("interrupted"));
    // A crash mid-write leaves a torn last line: verify names it, resume ends and records it.
    std::ofstream(dir / "journal.jsonl", std::ios::app) << "{\"event\":\"fi";
    QVERIFY(errorOf([&] { session::verify(dir); }).isEmpty());
    QVERIFY(!session::verify(dir).ok());
    const int tornLine = static_cast<int>(events.size()) + 1;
    const SessionResult r = session::resume(dir, rig, lights);
    QCOMPARE(r.state, std::string("complete"));
    QVERIFY(session::verify(dir).ok());
    bool repaired = false;
    for (const auto& e : readJournal(dir))
      repaired = repaired ||
                 (e.value("event", "") == "journal-repaired" && e.value("line", 0) == tornLine);
    QVERIFY(repaired);
  }

  // The CLI killed right after a file is renamed into place and before its journal record: the
  // resume records that file, removes partial downloads, captures the rest and loses nothing.
  void crashAndResume() {
    cli_.env.insert("SKINSTUDIO_FAULT_KILL_AFTER_FILES", "4");
    cli_.run(QStringList{"capture", "session", "-o", "crashed", "--subject", "S002"} +
             kSmallBuiltInRig);
    cli_.env.remove("SKINSTUDIO_FAULT_KILL_AFTER_FILES");
    QCOMPARE(cli_.status, QProcess::CrashExit);
    const fs::path dir = fs::path(home_.path().toStdString()) / "crashed";
    const auto before = filesOf(dir);
    QVERIFY(before.size() >= 4);
    QByteArray out = cli_.run({"capture", "verify", "crashed", "--json"});
    QCOMPARE(cli_.code, 1);
    nlohmann::json v = nlohmann::json::parse(out.toStdString());
    QVERIFY(!v["ok"].get<bool>());
    bool unjournaled = false;
    for (const auto& p : v["problems"]) unjournaled = unjournaled || p["kind"] == "unjournaled";
    QVERIFY2(unjournaled, out.constData());
    // Starting another session next to it points at the interrupted one.
    cli_.run(QStringList{"capture", "session", "-o", "other"} + kSmallBuiltInRig);
    QVERIFY2(cli_.code == 0, cli_.err.constData());
    QVERIFY(cli_.err.contains("crashed is an interrupted session"));

    out = cli_.run(QStringList{"capture", "resume", "crashed", "--json"} + kSmallBuiltInRig);
    QVERIFY2(cli_.code == 0, cli_.err.constData());
    const nlohmann::json r = nlohmann::json::parse(out.toStdString());
    QCOMPARE(r["state"].get<std::string>(), std::string("complete"));
    QVERIFY(!r["recovered"].empty());
    const auto after = filesOf(dir);
    for (const auto& [path, hash] : before)
      if (path.find(".tmp") == std::string::npos) QCOMPARE(after.at(path), hash);
    out = cli_.run({"capture", "verify", "crashed", "--json"});
    QVERIFY2(cli_.code == 0, out.constData());
    QCOMPARE(session::readInfo(dir)["subject"].get<std::string>(), std::string("S002"));
    // Resuming or closing a finished session is refused.
    cli_.run({"capture", "resume", "crashed", "--close"});
    QCOMPARE(cli_.code, 1);
    QVERIFY(cli_.err.contains("already closed"));
  }

  // Not enough room: refused before any light or shutter; a disk that fills mid-download (a
  // file-size limit makes every write past it fail): no partial file, lights off, interrupted.
  void diskFull() {
    nlohmann::json preset = CapturePreset::builtIn("two-light").toJson();
    preset["expected_file_mib"] = 900000;  // 3 cameras × 2 files: about 5 TiB
    std::ofstream(home_.path().toStdString() + "/huge.json") << preset.dump();
    cli_.run(QStringList{"capture", "session", "-o", "huge", "--preset", "huge.json"} +
             kSmallBuiltInRig);
    QCOMPARE(cli_.code, 1);
    QVERIFY2(cli_.err.contains("needs about") && cli_.err.contains("MiB free"),
             cli_.err.constData());
    QVERIFY(!QFileInfo::exists(home_.path() + "/huge"));

    // The cameras in another process (the limit would stop their own encoder), found through
    // its announcement; frames of about 20 KB as JPEG at 600x400, session.json and the journal
    // stay smaller than the limit.
    QProcess emulator;
    emulator.setProcessEnvironment(cli_.env);
    emulator.start(SKINSTUDIO_BIN,
                   {"camera", "emulate", "--count", "2", "--canon", "--led", "--base-port", "0"});
    for (int i = 0; i < 2; ++i) {
      while (!emulator.canReadLine()) QVERIFY(emulator.waitForReadyRead(20000));
      emulator.readLine();
    }
    QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(home_.path() + "/run/skinstudio/camera-emulators.json"),
                             5000);
    const QByteArray out = cli_.run({"capture", "session", "-o", "full", "--json"}, "",
                                    {"prlimit", "--fsize=12000", SKINSTUDIO_BIN});
    emulator.terminate();
    QVERIFY(emulator.waitForFinished(10000));
    QCOMPARE(cli_.code, 1);
    QVERIFY2(cli_.err.contains("interrupted at step d65m"), cli_.err.constData());
    const nlohmann::json r = nlohmann::json::parse(out.toStdString());
    QCOMPARE(r["state"].get<std::string>(), std::string("interrupted"));
    const fs::path dir = fs::path(home_.path().toStdString()) / "full";
    QVERIFY2(filesOf(dir).empty(), nlohmann::json(filesOf(dir)).dump().c_str());  // no partial
    const auto events = journal(dir);
    QCOMPARE(countEvents(events, "camera-failed"), 2);
    QCOMPARE(countEvents(events, "lights-off"), 1);
    QCOMPARE(countEvents(events, "step-begin"), 1);  // the second light never fired
    cli_.run({"capture", "resume", "full", "--close", "--json"});
    QCOMPARE(cli_.code, 0);
    const QByteArray verify = cli_.run({"capture", "verify", "full", "--json"});
    QCOMPARE(cli_.code, 0);  // closed incomplete: the missing steps are warnings
    QVERIFY(verify.contains("\"state\":\"closed\""));
  }

  void badInput() {
    cli_.run({"capture", "verify", "nosuch"});
    QCOMPARE(cli_.code, 1);
    QVERIFY2(cli_.err.contains("nosuch/session.json: no such file"), cli_.err.constData());
    cli_.run({"capture", "session", "-o", "x", "--preset", "nosuch"});
    QCOMPARE(cli_.code, 1);
    QVERIFY(cli_.err.contains("capture preset 'nosuch'"));
    cli_.run({"capture", "session"});
    QCOMPARE(cli_.code, 2);
    const QByteArray list = cli_.run({"capture", "preset"});
    QVERIFY(list.contains("two-light: d65m d65m-blue"));
  }
};

QTEST_GUILESS_MAIN(TestCapture)
#include "test_capture.moc"

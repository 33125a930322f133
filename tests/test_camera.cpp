// The camera rig: the project's PTP/IP emulators on loopback driven by the real libgphoto2
// (generic and Canon EOS modes), nine cameras at once, configuration read-back, simultaneous
// capture of two lighting conditions, checksummed downloads, live view, and the faults: a camera
// that hangs mid-download, one unplugged and replugged, a full card.
#include <QJsonArray>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QTemporaryDir>
#include <QTest>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/io/image_io.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"
#include "hardware/camera/ptp.h"
#include "tests/camera_fixtures.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::camera;
using skin::test::errorOf;

namespace {

EmulatorRigSpec smallRig(int count, bool canon) {
  return skin::test::smallEmulatorRig(count, canon);
}

RigOptions quickOptions() {
  return skin::test::quickRigOptions();
}

double channelMean(const Image& image, int c) {
  double sum = 0;
  for (std::size_t p = 0; p < image.pixelCount(); ++p) sum += image.at(p, c);
  return sum / static_cast<double>(image.pixelCount());
}

}  // namespace

class TestCamera : public QObject {
  Q_OBJECT

  QTemporaryDir home_;

 private slots:
  // A setting written one way and read back another ("1/125" → "0.0080s", "f/5.6" → "5.6").
  void settingsMatchAcrossSpellings() {
    using skin::camera::settingsMatch;
    QVERIFY(settingsMatch("1/125", "0.0080s"));
    QVERIFY(settingsMatch("f/5.6", "5.6"));
    QVERIFY(settingsMatch("30s", "30"));
    QVERIFY(settingsMatch("Auto", "Auto"));
    QVERIFY(!settingsMatch("1/125", "1/250"));
    QVERIFY(!settingsMatch("1/0", "0"));     // no division by zero
    QVERIFY(!settingsMatch("5.6x", "5.6"));  // trailing junk is not a number
    QVERIFY(!settingsMatch("1/12x5", "0.08"));
    QVERIFY(!settingsMatch("", "0"));
  }

  void initTestCase() {
    // libgphoto2 keeps process-global settings in $HOME/.gphoto (§1.2): a private one.
    QVERIFY(home_.isValid());
    qputenv("HOME", home_.path().toUtf8());
    qputenv("XDG_CONFIG_HOME", (home_.path() + "/config").toUtf8());
  }

  void ptpPacking() {
    ptp::Writer w;
    w.u16(0x1234).u32(0xAABBCCDD).str("EOS").str("");
    const std::string& d = w.data();
    QCOMPARE(d.size(), std::size_t(2 + 4 + 1 + 8 + 1));
    QCOMPARE(static_cast<unsigned char>(d[6]), 4);  // 3 characters and the NUL
    ptp::Reader r(d, "test data");
    QCOMPARE(r.u16(), 0x1234);
    QCOMPARE(r.u32(), 0xAABBCCDDu);
    r.u8();
    QVERIFY(errorOf([&] {
              ptp::Reader(std::string_view("\x01", 1), "short data").u32();
            }).contains("short data: truncated"));
  }

  void faultSpecs() {
    const CameraFaults f = CameraFaults::parse("hang-after-bytes=2MiB,rate=4MB/s,card=10MB");
    QCOMPARE(f.hangAfterBytes, std::uint64_t(2u << 20));
    QCOMPARE(f.bytesPerSecond, 4e6);
    QCOMPARE(f.cardBytes, std::uint64_t(10000000));
    QVERIFY(errorOf([] { CameraFaults::parse("speed=3"); }).contains("unknown key 'speed'"));
    QVERIFY(errorOf([] { CameraFaults::parse("rate=-1MB"); }).contains("rate"));
    // A size beyond 2^64 bytes (an undefined cast before) is refused.
    QVERIFY(errorOf([] { CameraFaults::parse("card=1e30GB"); }).contains("too large"));
    QVERIFY(errorOf([] { CameraFaults::parse("hang-after-bytes=2e19"); }).contains("too large"));
  }

  // check(): a bad value per field group names the field and the value.
  void optionsCheck() {
    RigOptions{}.check();
    CaptureOptions{}.check();
    EmulatedCameraSpec{}.check();
    EmulatorRigSpec{}.check();
    RigOptions rig;
    rig.captureTarget = "disk";
    QVERIFY(errorOf([&] { rig.check(); }).contains("'disk'"));
    rig = {};
    rig.callTimeoutS = 0;
    QVERIFY(errorOf([&] { CameraRig{rig}; }).contains("callTimeoutS = 0"));
    rig = {};
    rig.chunkBytes = 10;
    QVERIFY(errorOf([&] { rig.check(); }).contains("chunkBytes = 10"));
    CaptureOptions capture;
    capture.filesPerCamera = 0;
    QVERIFY(errorOf([&] { capture.check(); }).contains("filesPerCamera = 0"));
    capture = {};
    capture.prefix = "a/b-";
    QVERIFY(errorOf([&] { capture.check(); }).contains("prefix 'a/b-'"));
    EmulatedCameraSpec camera;
    camera.serial = "../x";
    QVERIFY(errorOf([&] { camera.check(); }).contains("serial '../x'"));
    camera = {};
    camera.viewpoint = -1;
    QVERIFY(errorOf([&] { camera.check(); }).contains("viewpoint = -1"));
    camera = {};
    camera.faults.bytesPerSecond = -5;
    QVERIFY(errorOf([&] { camera.check(); }).contains("bytesPerSecond = -5"));
    EmulatorRigSpec spec;
    spec.count = 0;
    QVERIFY(errorOf([&] { spec.check(); }).contains("1..64, got 0"));
    spec = {};
    spec.serialPrefix = "";
    QVERIFY(errorOf([&] { spec.check(); }).contains("serialPrefix"));
    spec = {};
    spec.count = 2;
    spec.faults[5] = {};
    QVERIFY(errorOf([&] { spec.check(); }).contains("camera 6 of 2"));
  }

  void namesBySerial() {
    const auto path = std::filesystem::path(home_.path().toStdString()) / "names.json";
    CameraNames names = CameraNames::load(path);
    names.set("EMU800D0002", "left-45");
    QVERIFY(errorOf([&] { names.set("EMU800D0003", "left-45"); }).contains("already camera"));
    QVERIFY(errorOf([&] { names.set("EMU800D0003", "a/b"); }).contains("file-name part"));
    names.save();
    QCOMPARE(CameraNames::load(path).nameOf("EMU800D0002"), std::string("left-45"));
    QCOMPARE(CameraNames::load(path).nameOf("EMU800D0009"), std::string("EMU800D0009"));
    std::ofstream(path) << "{not json";
    QVERIFY(errorOf([&] { CameraNames::load(path); }).contains("names.json"));
  }

  // Nine Canon emulators: detection, serials, names, configuration read-back, two conditions
  // captured on all nine, downloads verified, live view.
  void nineCamerasThroughLibgphoto2() {
    EmulatorRig emulators(smallRig(9, true));
    const auto path = std::filesystem::path(home_.path().toStdString()) / "nine-names.json";
    CameraNames names = CameraNames::load(path);
    names.set("EMU800D0005", "front");
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()), names);
    QCOMPARE(rig.cameras().size(), std::size_t(9));
    for (int i = 0; i < 9; ++i) {
      const auto& c = rig.cameras()[static_cast<std::size_t>(i)];
      QCOMPARE(c.serial, "EMU800D000" + std::to_string(i + 1));
      QCOMPARE(c.name, i == 4 ? std::string("front") : c.serial);
    }
    QCOMPARE(rig.indexOf("front"), 4);
    QVERIFY(errorOf([&] { rig.indexOf("back"); }).contains("no camera 'back'"));

    const auto checks =
        rig.configure({{"iso", "400"}, {"shutterspeed", "1/125"}, {"aperture", "8"}});
    QCOMPARE(checks.size(), std::size_t(27));
    for (const auto& c : checks)
      QVERIFY2(c.ok(), (c.camera + " " + c.key + ": " + c.readBack + c.error).c_str());
    QCOMPARE(rig.setting(3, "iso"), std::string("400"));
    const auto bad = rig.configure({{"iso", "12345"}});
    QCOMPARE(bad.size(), std::size_t(9));
    QVERIFY(!bad[0].ok());
    QVERIFY(bad[0].error.find("not one of") != std::string::npos);

    QTemporaryDir out;
    const std::filesystem::path dir = out.path().toStdString();
    LightWeights broadband = emulators.light();
    CaptureOptions first;
    first.prefix = "d65m-";
    const CaptureReport a = rig.capture(dir, first);
    QVERIFY2(a.complete(), a.toJson().dump().c_str());
    LightWeights blue = broadband;
    blue[5] = 1.0;
    emulators.setLight(blue);
    CaptureOptions second;
    second.prefix = "d65m-blue-";
    const CaptureReport b = rig.capture(dir, second);
    QVERIFY2(b.complete(), b.toJson().dump().c_str());
    QVERIFY(a.trigger == Trigger::Software);
    QVERIFY(a.spreadS >= 0 && a.spreadS < 5);
    for (int i = 0; i < 9; ++i) {
      const auto& fa = a.cameras[static_cast<std::size_t>(i)].files;
      const auto& fb = b.cameras[static_cast<std::size_t>(i)].files;
      QCOMPARE(fa.size(), std::size_t(1));
      QCOMPARE(fb.size(), std::size_t(1));
      QCOMPARE(sha256File(fa[0].path), fa[0].sha256);
      QCOMPARE(std::filesystem::file_size(fb[0].path), fb[0].bytes);
      QVERIFY(fa[0].path.filename().string().rfind(
                  "d65m-" + rig.cameras()[static_cast<std::size_t>(i)].name, 0) == 0);
      // The blue LED shows in the second condition's blue channel.
      const Image ia = readImage(fa[0].path), ib = readImage(fb[0].path);
      QVERIFY(channelMean(ib, 2) > 1.2 * channelMean(ia, 2));
    }
    // Downloaded files were deleted from the cards; nothing is left behind.
    QCOMPARE(emulators.camera(0).capturesTaken(), 2);

    const auto frames = rig.liveView(4, 3, 20, dir);
    QCOMPARE(frames.size(), std::size_t(3));
    for (const auto& f : frames) QVERIFY(readImage(f).width > 0);
    QVERIFY(frames[0].filename().string().rfind("front-live-", 0) == 0);
    for (const auto& h : rig.health()) QCOMPARE(h.state, std::string("ok"));
  }

  // Generic PTP cameras (no vendor extension): InitiateCapture with ObjectAdded events.
  void genericCameras() {
    EmulatorRig emulators(smallRig(2, false));
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    const auto checks = rig.configure({{"iso", "200"}, {"whitebalance", "Daylight"}});
    for (const auto& c : checks) QVERIFY2(c.ok(), (c.key + ": " + c.readBack + c.error).c_str());
    QTemporaryDir out;
    const CaptureReport r = rig.capture(out.path().toStdString(), {});
    QVERIFY2(r.complete(), r.toJson().dump().c_str());
    QCOMPARE(readImage(r.cameras[1].files[0].path).width, 160);  // 8/9 of the subject's width
    QCOMPARE(rig.liveView(0, 2, 0, out.path().toStdString()).size(), std::size_t(2));
  }

  // RAW+JPEG: two files per shot, both downloaded.
  void rawPlusJpeg() {
    EmulatorRig emulators(smallRig(1, true));
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    const auto names = rig.settingNames(0);
    QVERIFY(std::find(names.begin(), names.end(), "/main/imgsettings/imageformat") != names.end());
    const auto c = rig.configure({{"imageformat", "RAW + Large Fine JPEG"}});
    QVERIFY2(c[0].ok(), (c[0].readBack + c[0].error).c_str());
    QTemporaryDir out;
    CaptureOptions o;
    o.filesPerCamera = 2;
    const CaptureReport r = rig.capture(out.path().toStdString(), o);
    QVERIFY2(r.complete(), r.toJson().dump().c_str());
    QCOMPARE(r.cameras[0].files.size(), std::size_t(2));
    bool tiff = false;
    for (const auto& f : r.cameras[0].files) tiff = tiff || f.path.extension() == ".TIF";
    QVERIFY(tiff);
  }

  // A camera that stops answering mid-download: detected, the others finish, nothing already
  // downloaded is lost; and an unplugged camera comes back after a replug.
  void faults() {
    EmulatorRigSpec spec = smallRig(3, true);
    spec.faults[1].hangAfterBytes = 1;  // its first data piece of file data is its last
    spec.faults[2].cardBytes = 1000;    // a full card
    EmulatorRig emulators(spec);
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    QTemporaryDir out;
    const std::filesystem::path dir = out.path().toStdString();
    const CaptureReport r = rig.capture(dir, {});
    QVERIFY(!r.complete());
    QVERIFY(r.cameras[0].error.empty());
    QVERIFY(std::filesystem::exists(r.cameras[0].files.at(0).path));
    QVERIFY(!r.cameras[1].error.empty());
    QVERIFY(!r.cameras[2].error.empty());
    // No partial file of the hung camera is left.
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.is_regular_file();
    QCOMPARE(files, 1);
    QVERIFY(rig.health()[1].state != "ok");
  }

  void unplugAndReplug() {
    EmulatorRig emulators(smallRig(2, true));
    CameraRig rig(quickOptions());
    rig.open(detectCameras(emulators.ports()));
    QTemporaryDir out;
    const std::filesystem::path dir = out.path().toStdString();
    emulators.unplug(1);
    CaptureOptions o;
    o.prefix = "a-";
    const CaptureReport a = rig.capture(dir, o);
    QVERIFY(a.cameras[0].error.empty());
    QVERIFY(!a.cameras[1].error.empty());
    emulators.replug(1);
    // The reconnect queued by the failure runs first; then the camera captures again.
    o.prefix = "b-";
    CaptureReport b = rig.capture(dir, o);
    if (!b.complete()) {
      qInfo("first capture after the replug: %s", b.toJson().dump().c_str());
      o.prefix = "c-";
      b = rig.capture(dir, o);
    }
    QVERIFY2(b.complete(), b.toJson().dump().c_str());
    QVERIFY(rig.health()[1].reconnects >= 1);
  }

  // The CLI against `camera emulate --led` in another process: found through its announcement,
  // fired in hardware by the LED emulator's camera outputs; clear errors for bad input.
  void commandLine() {
    QTemporaryDir dir;
    QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
    env.insert("HOME", dir.path());
    env.insert("XDG_RUNTIME_DIR", dir.path() + "/run");
    env.insert("XDG_CONFIG_HOME", dir.path() + "/config");
    env.remove("SKINSTUDIO_CAMERA_PORTS");
    QProcess emulator;
    emulator.setProcessEnvironment(env);
    emulator.start(QStringLiteral(SKINSTUDIO_BIN),
                   {"camera", "emulate", "--count", "3", "--canon", "--led", "--base-port", "0",
                    "--size", "120x80"});
    QStringList ports;
    for (int i = 0; i < 3; ++i) {
      while (!emulator.canReadLine()) QVERIFY(emulator.waitForReadyRead(10000));
      ports << QString::fromUtf8(emulator.readLine()).trimmed();
    }
    QVERIFY(ports[0].startsWith("ptpip:127.0.0.1:"));
    QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(dir.path() + "/run/skinstudio/camera-emulators.json"),
                             5000);
    auto cli = [&](const QStringList& args, int& code, QByteArray* err = nullptr) {
      QProcess p;
      p.setProcessEnvironment(env);
      p.setWorkingDirectory(dir.path());
      p.start(QStringLiteral(SKINSTUDIO_BIN), args);
      p.waitForFinished(60000);
      code = p.exitCode();
      if (err) *err = p.readAllStandardError();
      return p.readAllStandardOutput();
    };
    int code = 0;
    QByteArray err;
    const QJsonObject r =
        QJsonDocument::fromJson(cli({"camera", "capture", "--all", "--trigger", "hardware",
                                     "--preset", "d65m-blue", "-o", "shots", "--json"},
                                    code, &err))
            .object();
    QVERIFY2(code == 0, err.constData());
    QCOMPARE(r["trigger"].toString(), QString("hardware"));
    QCOMPARE(r["cameras"].toArray().size(), 3);
    for (const auto& c : r["cameras"].toArray()) {
      QVERIFY(c.toObject()["xsync_s"].toDouble() > 0.05);  // the cable-release lag
      const QString file = c.toObject()["files"].toArray()[0].toObject()["file"].toString();
      QVERIFY(QFile::exists(dir.path() + "/shots/" + file));
    }
    QVERIFY(QFile::exists(dir.path() + "/shots/capture.json"));
    // Never into an existing folder.
    cli({"camera", "capture", "--all", "-o", "shots"}, code, &err);
    QCOMPARE(code, 1);
    QVERIFY(err.contains("exists"));
    cli({"camera", "config", "--set", "iso=12345"}, code, &err);
    QCOMPARE(code, 1);
    QVERIFY2(err.contains("not one of"), err.constData());
    cli({"camera", "liveview", "--camera", "nosuch", "-o", "lv"}, code, &err);
    QCOMPARE(code, 1);
    QVERIFY(err.contains("no camera 'nosuch'"));
    cli({"camera", "capture", "--all", "--trigger", "flash", "-o", "x"}, code, &err);
    QCOMPARE(code, 2);
    cli({"camera", "list", "--call-timeout", "soon"}, code, &err);
    QCOMPARE(code, 2);
    QVERIFY2(err.contains("--call-timeout"), err.constData());
    // --emulated: the built-in rig, although a `camera emulate` is announced.
    const QJsonObject listed =
        QJsonDocument::fromJson(cli({"camera", "list", "--emulated", "--json"}, code, &err))
            .object();
    QVERIFY2(code == 0, err.constData());
    QVERIFY(listed["emulated"].toBool());
    QCOMPARE(listed["cameras"].toArray().size(), 9);
    cli({"camera", "list", "--emulated", "--port", ports[0]}, code, &err);
    QCOMPARE(code, 2);
    QVERIFY(err.contains("--emulated and --port"));
    emulator.terminate();
    QVERIFY(emulator.waitForFinished(10000));
    QVERIFY(!QFile::exists(dir.path() + "/run/skinstudio/camera-emulators.json"));
    // No camera found or configured: the built-in rig, and the CLI says so.
    const QJsonObject fallback =
        QJsonDocument::fromJson(cli({"camera", "list", "--json"}, code, &err)).object();
    QVERIFY2(code == 0, err.constData());
    QVERIFY(fallback["emulated"].toBool());
    QVERIFY2(err.contains("using the built-in emulated rig"), err.constData());
  }
};

QTEST_GUILESS_MAIN(TestCamera)
#include "test_camera.moc"

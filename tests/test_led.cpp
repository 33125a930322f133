// The LED sphere controller: firmware logic at chosen times, the host controller against the
// emulator on a real pseudo-terminal (with injected faults), and the CLI against `led emulate`.
#include <QCoreApplication>
#include <QDir>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QTemporaryDir>
#include <QTest>
#include <csignal>
#include <thread>

#include "hardware/led/firmware.h"
#include "hardware/led/led_controller.h"
#include "hardware/led/pty_emulator.h"
#include "hardware/led/sphere_presets.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::led;
using skin::test::errorOf;

namespace {

// The reply (first line) to one request at time t.
std::string reply(LedFirmware& fw, const std::string& line, Micros t = 0) {
  return fw.handle(line, t).reply;
}

Message ok(LedFirmware& fw, const std::string& line, Micros t = 0) {
  const Message m = parseMessage(reply(fw, line, t));
  if (m.kind != Message::Kind::Ok) qWarning("not OK: %s -> %s", line.c_str(), m.name.c_str());
  return m;
}

std::string errorCode(LedFirmware& fw, const std::string& line, Micros t = 0) {
  const Message m = parseMessage(reply(fw, line, t));
  return m.kind == Message::Kind::Error ? m.name : "(ok)";
}

QStringList names(const std::vector<std::string>& events) {
  QStringList out;
  for (const auto& e : events) out << QString::fromStdString(parseMessage(e).name);
  return out;
}

// The emulator serving on its own thread for the duration of a test.
struct RunningEmulator {
  std::atomic<bool> stop{false};
  PtyEmulator emulator;
  std::thread thread;
  RunningEmulator(FirmwareOptions fw = {}, FaultSpec faults = {}, std::filesystem::path link = {})
      : emulator(std::move(fw), faults, std::move(link)),
        thread([this] { emulator.serve(stop); }) {}
  ~RunningEmulator() {
    stop = true;
    thread.join();
  }
};

LedController::Options quick(int timeoutMs = 300, int retries = 3) {
  LedController::Options o;
  o.timeoutMs = timeoutMs;
  o.retries = retries;
  o.backoffMs = 20;
  return o;
}

}  // namespace

class TestLed : public QObject {
  Q_OBJECT

 private slots:
  void protocolParsing() {
    const Request r = parseRequest("17 preset RECALL 2");
    QCOMPARE(r.id, 17u);
    QCOMPARE(r.command, std::string("PRESET"));
    QCOMPARE(r.args.size(), std::size_t{2});
    const Message m = parseMessage("17 OK LEDSPHERE proto=1 uid=AB");
    QVERIFY(m.kind == Message::Kind::Ok);
    QCOMPARE(m.words.at(0), std::string("LEDSPHERE"));
    QCOMPARE(m.fields.at("proto"), std::string("1"));
    const Message e = parseMessage("3 ERR bad-value W27 '9' is out of range");
    QVERIFY(e.kind == Message::Kind::Error);
    QCOMPARE(e.name, std::string("bad-value"));
    QCOMPARE(e.text, std::string("W27 '9' is out of range"));
    QCOMPARE(parseMessage("! XSYNC cam=3 t=5").name, std::string("XSYNC"));
    QCOMPARE(parseMessage("0 ERR syntax no id").id, 0u);  // the reply to an unparseable line
    QVERIFY(!errorOf([] { parseRequest("0 HELLO"); }).isEmpty());
    for (const char* bad :
         {"", "OK", "x OK", "-1 OK", "4294967296 OK", "5 MAYBE", "! ", "5 ERR", "\x01\xfe garbage"})
      QVERIFY2(!errorOf([&] { parseMessage(bad); }).isEmpty(), bad);
    QVERIFY(!errorOf([] { parseFields({"A=1", "A=2"}); }).isEmpty());
    QCOMPARE(fixedPoint(0.5, 3), std::string("0.500"));
  }

  void helloAndErrorsNeverSilent() {
    LedFirmware fw;
    const Message hello = ok(fw, "1 HELLO");
    QCOMPARE(hello.words.at(0), std::string("LEDSPHERE"));
    QCOMPARE(hello.fields.at("proto"), std::string("1"));
    QCOMPARE(hello.fields.at("channels"), std::string("W27,W40,W57,Red,Green,Blue"));
    QCOMPARE(reply(fw, "HELLO").substr(0, 11), std::string("0 ERR synta"));
    QCOMPARE(errorCode(fw, "5 FLY"), std::string("unknown-command"));
    QCOMPARE(errorCode(fw, "6 SET W99=1"), std::string("bad-channel"));
    QCOMPARE(errorCode(fw, "7 SET W27=65536"), std::string("bad-value"));
    QCOMPARE(errorCode(fw, "8 SET W27=-1"), std::string("bad-value"));
    QCOMPARE(errorCode(fw, "9 SET W27=abc"), std::string("bad-value"));
    QCOMPARE(errorCode(fw, "10 SET"), std::string("syntax"));
    QCOMPARE(errorCode(fw, "11 SET W27=1 W27=2"), std::string("syntax"));
    QCOMPARE(errorCode(fw, "12 PRESET RECALL 3"), std::string("bad-preset"));
    QCOMPARE(errorCode(fw, "13 PRESET DEF 0 W27=1"), std::string("bad-preset"));
    QCOMPARE(errorCode(fw, "14 PRESET DEF 16 W27=1"), std::string("bad-value"));
    QCOMPARE(errorCode(fw, "15 HELLO extra"), std::string("syntax"));
    QCOMPARE(errorCode(fw, "16 RUN"), std::string("no-sequence"));
    QCOMPARE(errorCode(fw, "16 PRESET FOO 3"), std::string("syntax"));
    QCOMPARE(errorCode(fw, "16 PRESET GET 0 extra"), std::string("syntax"));
    QCOMPARE(errorCode(fw, "17 SEQ 1:settle=5"), std::string("bad-preset"));
    QCOMPARE(errorCode(fw, "18 WATCHDOG soon"), std::string("bad-value"));
    const std::string longLine = "19 SET W27=1 " + std::string(300, 'x');
    QCOMPARE(reply(fw, longLine).substr(0, 14), std::string("0 ERR overflow"));
    // Nothing above changed the outputs.
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));
  }

  void setGainsAndMix() {
    LedFirmware fw;
    ok(fw, "1 SET W27=1000 Blue=7");
    ok(fw, "2 SET W40=5");  // other channels keep their level
    const Message s = ok(fw, "3 STATUS");
    QCOMPARE(s.fields.at("W27"), std::string("1000"));
    QCOMPARE(s.fields.at("W40"), std::string("5"));
    QCOMPARE(s.fields.at("Blue"), std::string("7"));
    QCOMPARE(s.fields.at("preset"), std::string("none"));
    ok(fw, "4 GAIN W27=0.5");
    ok(fw, "5 MIX W27=1");
    QCOMPARE(fw.levels()[0], 32768u);  // round(1 × 0.5 × 65535)
    ok(fw, "6 MIX W27=0");
    QCOMPARE(fw.levels()[0], 0u);
    QCOMPARE(errorCode(fw, "7 MIX W27=2.5"), std::string("bad-value"));  // above full duty
    QCOMPARE(errorCode(fw, "8 GAIN W27=0"), std::string("bad-value"));
    QCOMPARE(ok(fw, "9 GAIN ?").fields.at("W27"), std::string("0.500000"));
  }

  void presetsRecallWhole() {
    LedFirmware fw;
    ok(fw, "1 PRESET DEF 1 W27=100 W57=200");
    ok(fw, "2 PRESET MIX 2 Blue=1 W27=0.5");
    ok(fw, "3 SET Green=999");
    ok(fw, "4 PRESET RECALL 1");
    // A recall replaces every channel at once: Green is not left over from SET.
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{100, 0, 200, 0, 0, 0}));
    QCOMPARE(ok(fw, "5 STATUS").fields.at("preset"), std::string("1"));
    QCOMPARE(ok(fw, "6 PRESET GET 2").fields.at("Blue"), std::string("65535"));
    ok(fw, "7 PRESET RECALL 2");
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{32768, 0, 0, 0, 0, 65535}));
    ok(fw, "8 OFF");
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));
  }

  void sequenceTimeline() {
    LedFirmware fw;
    ok(fw, "1 PRESET DEF 1 W27=100");
    ok(fw, "2 PRESET DEF 2 W27=100 Blue=50");
    ok(fw, "3 SEQ 1:settle=50:fire=3:hold=200 2:settle=10:fire=1:hold=100");
    const auto run = fw.handle("4 RUN", 1000);
    QCOMPARE(names(run.caused), QStringList({"STEP"}));  // step 1 at once
    QVERIFY(fw.running());
    QCOMPARE(fw.levels()[0], 100u);
    QCOMPARE(errorCode(fw, "5 SET W27=1", 2000), std::string("busy"));
    QCOMPARE(errorCode(fw, "6 PRESET RECALL 2", 2000), std::string("busy"));
    QVERIFY(fw.advance(50999).empty());
    const auto shot = fw.advance(51000);
    QCOMPARE(names(shot), QStringList({"SHOT"}));
    QCOMPARE(parseMessage(shot[0]).fields.at("cams"), std::string("3"));
    // X-sync of camera 1 (91 ms lag) before camera 0 (97 ms), at the fire time plus the lag.
    const auto xsync = fw.advance(148000);
    QCOMPARE(names(xsync), QStringList({"XSYNC", "XSYNC"}));
    QCOMPARE(parseMessage(xsync[0]).fields.at("cam"), std::string("1"));
    QCOMPARE(parseMessage(xsync[0]).fields.at("t"), std::string("142000"));
    QCOMPARE(parseMessage(xsync[1]).fields.at("t"), std::string("148000"));
    const auto step2 = fw.advance(251000);
    QCOMPARE(names(step2), QStringList({"STEP"}));
    QCOMPARE(fw.levels()[kBlueChannel], 50u);
    const auto end = fw.advance(400000);
    QCOMPARE(names(end), QStringList({"SHOT", "XSYNC", "DONE"}));
    QCOMPARE(parseMessage(end[2]).fields.at("t"), std::string("361000"));
    QVERIFY(!fw.running());
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));
    // Abort mid-run: lights off, an ABORTED event.
    fw.handle("7 RUN", 500000);
    const auto abort = fw.handle("8 ABORT", 510000);
    QVERIFY(abort.due.empty());
    QCOMPARE(names(abort.caused), QStringList({"ABORTED"}));
    QCOMPARE(parseMessage(abort.reply).fields.at("aborted"), std::string("1"));
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));
    QVERIFY(fw.advance(2000000).empty());
  }

  void sequenceEdgeCases() {
    LedFirmware fw;
    ok(fw, "1 PRESET DEF 1 W27=100");
    // A hold shorter than the shutter lag: every X-sync is still reported, DONE comes last.
    ok(fw, "2 SEQ 1:settle=10:fire=3:hold=50");
    QCOMPARE(parseMessage(fw.handle("3 RUN", 0).reply).fields.at("end"), std::string("107000"));
    QCOMPARE(errorCode(fw, "4 PRESET DEF 1 W27=5", 1000), std::string("busy"));
    QCOMPARE(names(fw.advance(60000)), QStringList({"SHOT"}));
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));  // off after the hold
    QVERIFY(fw.running());  // still waiting for the X-syncs
    const auto events = fw.advance(1000000);
    QCOMPARE(names(events), QStringList({"XSYNC", "XSYNC", "DONE"}));
    QCOMPARE(parseMessage(events[2]).fields.at("t"), std::string("107000"));
    // The events that fall due before a request precede its reply.
    ok(fw, "5 SEQ 1:settle=10:fire=1:hold=200", 2000000);
    fw.handle("6 RUN", 2000000);
    const auto status = fw.handle("7 STATUS", 2015000);
    QCOMPARE(names(status.due), QStringList({"SHOT"}));
    QVERIFY(status.caused.empty());
  }

  void watchdogSwitchesLightsOff() {
    LedFirmware fw;
    ok(fw, "1 WATCHDOG 100", 0);
    ok(fw, "2 SET W57=500", 10000);
    QVERIFY(fw.advance(100000).empty());
    const auto tripped = fw.advance(120001);
    QCOMPARE(names(tripped), QStringList({"WATCHDOG"}));
    QCOMPARE(fw.levels()[2], 0u);
    QVERIFY(fw.faults() & kFaultWatchdog);
    QVERIFY(fw.advance(400000).empty());  // reported once
    ok(fw, "3 PING", 410000);
    ok(fw, "4 CLEAR", 410000);
    QCOMPARE(fw.faults(), 0u);
    ok(fw, "5 WATCHDOG 0", 410000);
    QVERIFY(fw.advance(100000000).empty());
  }

  void blueLimitEnforced() {
    FirmwareOptions o;
    o.blueLimit = 1.0;  // one full-intensity second per window
    LedFirmware fw(o);
    ok(fw, "1 SET Blue=65535 W27=10", 0);
    QVERIFY(fw.advance(500000).empty());
    QVERIFY(fw.blueDose() > 0.49 && fw.blueDose() < 0.5);  // 60 s × (1 - e^(-0.5/60))
    const auto fault = fw.advance(1100000);
    QCOMPARE(names(fault), QStringList({"FAULT"}));
    QCOMPARE(parseMessage(fault[0]).fields.at("code"), std::string("blue-limit"));
    QCOMPARE(fw.levels()[kBlueChannel], 0u);
    QCOMPARE(fw.levels()[0], 10u);  // only blue is cut
    QCOMPARE(errorCode(fw, "2 SET Blue=1", 1200000), std::string("blue-limit"));
    ok(fw, "3 SET W40=3", 1200000);
    QCOMPARE(ok(fw, "4 CLEAR", 1300000).fields.at("faults"), std::string("blue-limit"));
    QCOMPARE(ok(fw, "5 CLEAR", 200000000).fields.at("faults"), std::string("none"));
    // A sequence whose planned dose would pass the limit is refused before it starts.
    ok(fw, "6 PRESET DEF 1 Blue=65535", 200000000);
    ok(fw, "7 SEQ 1:settle=0:fire=1:hold=1500", 200000000);
    QCOMPARE(errorCode(fw, "8 RUN", 200000000), std::string("blue-limit"));
    QVERIFY(!fw.running());
  }

  void blueFreeRunAfterABlueTrip() {
    FirmwareOptions o;
    o.blueLimit = 0.5;
    LedFirmware fw(o);
    ok(fw, "1 SET Blue=65535", 0);
    QCOMPARE(names(fw.advance(1000000)), QStringList({"FAULT"}));
    ok(fw, "2 PRESET DEF 1 W27=100", 1000000);
    ok(fw, "3 PRESET DEF 2 W27=100 Blue=1", 1000000);
    ok(fw, "4 SEQ 2:settle=0:fire=1:hold=100", 1000000);
    QCOMPARE(errorCode(fw, "5 RUN", 1000000), std::string("blue-limit"));
    ok(fw, "6 SEQ 1:settle=0:fire=1:hold=100", 1000000);
    ok(fw, "7 RUN", 1000000);  // no blue in it: allowed while the blue fault stands
  }

  void overTemperatureLatches() {
    FirmwareOptions o;
    o.overTemperatureC = 35;
    o.riseAtFullC = 20;
    o.thermalTauS = 1;
    LedFirmware fw(o);
    ok(fw, "1 SET W27=65535", 0);
    const auto warm = fw.advance(300000);
    QVERIFY(warm.empty());
    QVERIFY(fw.temperatures()[0] > 25 && fw.temperatures()[0] < 35);
    QVERIFY(fw.temperatures()[1] == 25);  // an unlit board stays at ambient
    const auto hot = fw.advance(5000000);
    QCOMPARE(names(hot), QStringList({"FAULT"}));
    QCOMPARE(parseMessage(hot[0]).fields.at("channel"), std::string("W27"));
    QVERIFY(fw.levels() == (std::array<std::uint32_t, kChannelCount>{}));
    QCOMPARE(errorCode(fw, "2 SET W40=1", 5000000), std::string("fault"));
    ok(fw, "2 SET W27=0", 5000000);  // dark settings stay allowed
    ok(fw, "2 PRESET RECALL 0", 5000000);
    QVERIFY(ok(fw, "3 CLEAR", 5000000).fields.at("faults") == "over-temperature");  // still hot
    QVERIFY(ok(fw, "4 CLEAR", 60000000).fields.at("faults") == "none");             // cooled down
    ok(fw, "5 SET W40=1", 60000000);
  }

  void faultSpecParsing() {
    const FaultSpec f = FaultSpec::parse("drop=0.25,delay=20ms,disconnect-after=4,seed=9");
    QCOMPARE(f.dropReplies, 0.25);
    QCOMPARE(f.delayUs, Micros{20000});
    QCOMPARE(f.disconnectAfter, 4);
    QCOMPARE(f.seed, 9u);
    // Beyond the range of the field's type (undefined casts before): refused.
    for (const char* bad :
         {"drop=2", "delay=20", "fly=1", "drop", "disconnect-after=0", "disconnect-after=1e30",
          "disconnect-after=2.5", "seed=-1", "seed=4294967296", "delay=1e300ms", "delay=-5ms"})
      QVERIFY2(!errorOf([&] { FaultSpec::parse(bad); }).isEmpty(), bad);
  }

  // check(): a bad value per field group names the field and the value.
  void optionsCheck() {
    FaultSpec{}.check();
    FirmwareOptions{}.check();
    auto faultError = [](auto change) {
      FaultSpec f;
      change(f);
      return errorOf([&] { f.check(); });
    };
    QVERIFY(faultError([](FaultSpec& f) { f.dropReplies = 1.5; }).contains("dropReplies = 1.5"));
    QVERIFY(faultError([](FaultSpec& f) { f.garbage = -0.1; }).contains("garbage = -0.1"));
    QVERIFY(faultError([](FaultSpec& f) { f.delayUs = -1; }).contains("delayUs = -1"));
    QVERIFY(faultError([](FaultSpec& f) { f.disconnectAfter = -2; }).contains("disconnectAfter"));
    QVERIFY(faultError([](FaultSpec& f) {
              f.overTemperatureAfterS = -1;
            }).contains("overTemperatureAfterS = -1"));
    auto firmwareError = [](auto change) {
      FirmwareOptions o;
      change(o);
      return errorOf([&] { LedFirmware{o}; });
    };
    QVERIFY(firmwareError([](FirmwareOptions& o) { o.uid = "two words"; }).contains("uid"));
    QVERIFY(
        firmwareError([](FirmwareOptions& o) { o.thermalTauS = 0; }).contains("thermalTauS = 0"));
    QVERIFY(firmwareError([](FirmwareOptions& o) {
              o.overTemperatureC = 20;
            }).contains("overTemperatureC = 20"));
    QVERIFY(firmwareError([](FirmwareOptions& o) { o.blueLimit = -3; }).contains("blueLimit = -3"));
    QVERIFY(firmwareError([](FirmwareOptions& o) { o.supplyV = 0; }).contains("supplyV = 0"));
    QVERIFY(firmwareError([](FirmwareOptions& o) {
              o.shutterLagUs[3] = -1;
            }).contains("shutterLagUs[3] = -1"));
  }

  void controllerOverPty() {
    RunningEmulator emu;
    LedController c(quick());
    c.open(emu.emulator.devicePath());
    QCOMPARE(c.identity().at("proto"), std::string("1"));
    const LedState idle = c.status();
    QCOMPARE(idle.preset, std::string("0"));
    QCOMPARE(idle.temperatures.size(), std::size_t{kChannelCount});
    c.setWeights({{"W27", 0.5}, {"Red", 0.25}});
    QCOMPARE(c.status().levels[0], 32768u);
    // A device error arrives as ProtocolError with its code; the controller stays usable.
    try {
      c.request("PRESET RECALL 9");
      QFAIL("no error");
    } catch (const ProtocolError& e) {
      QCOMPARE(e.code(), std::string("bad-preset"));
    }
    QVERIFY(!errorOf([&] { c.setWeights({{"Purple", 1}}); }).isEmpty());
    c.off();
    QCOMPARE(c.status().levels[0], 0u);
    c.close();
    QVERIFY(errorOf([&] { c.status(); }).contains("no port is open"));
  }

  void presetsSwitchAtomicallyForAReader() {
    RunningEmulator emu;
    LedController c(quick());
    c.open(emu.emulator.devicePath());
    const SpherePresets p = spherePresets(RigProfile{});
    c.definePreset(kPresetD65Metamer, p.d65m);
    c.definePreset(kPresetD65MetamerBlue, p.d65mBlue);
    std::array<std::array<unsigned, kChannelCount>, 3> stored{};
    for (int n = 1; n <= 2; ++n) {
      const Message m = c.request("PRESET GET " + std::to_string(n));
      for (std::size_t ch = 0; ch < kChannelCount; ++ch)
        stored[static_cast<std::size_t>(n)][ch] =
            static_cast<unsigned>(std::stoul(m.fields.at(kChannels[ch])));
    }
    QVERIFY(stored[1] != stored[2]);
    QVERIFY(stored[2][kBlueChannel] > stored[1][kBlueChannel]);
    for (int i = 0; i < 40; ++i) {
      c.recallPreset(1 + i % 2);
      const LedState s = c.status();
      QVERIFY2(s.levels == stored[1] || s.levels == stored[2], "a mixture of two presets");
      QCOMPARE(s.preset, std::to_string(1 + i % 2));
    }
  }

  void garbageAndDroppedRepliesAreSurvived() {
    FaultSpec f;
    f.garbage = 0.5;
    f.dropReplies = 0.25;
    f.seed = 3;
    RunningEmulator emu({}, f);
    LedController c(quick(150, 6));
    c.open(emu.emulator.devicePath());
    for (int i = 0; i < 30; ++i) QCOMPARE(c.status().supplyV, 24.0);
    QVERIFY(c.ignoredLines() > 0);
  }

  void silentControllerTimesOut() {
    FaultSpec f;
    f.delayUs = 2000000;
    RunningEmulator emu({}, f);
    LedController c(quick(100, 1));
    const QString e = errorOf([&] { c.open(emu.emulator.devicePath()); });
    QVERIFY2(e.contains("no reply to 'HELLO' within 100 ms (2 attempts)"), qPrintable(e));
  }

  void reconnectsAndResyncsAfterUnplug() {
    QTemporaryDir dir;
    const std::filesystem::path link = dir.filePath("ledsphere").toStdString();
    FaultSpec f;
    f.disconnectAfter = 6;
    RunningEmulator emu({}, f, link);
    LedController c(quick(300, 4));
    const QString error = errorOf([&] {
      c.open(link.string());                   // HELLO: request 1
      c.definePreset(3, {{"W40", 0.5}});       // 2
      c.setWatchdog(60000);                    // 3
      c.setGains({{"W27", 0.5}});              // 4
      c.setGains({{"Red", 0.25}});             // 5
      for (int i = 0; i < 6; ++i) c.status();  // the unplug comes after request 6
    });
    QVERIFY2(error.isEmpty(), qPrintable(error));
    QVERIFY(c.reconnects() >= 1);
    // The replugged firmware restarted empty; the controller re-sent preset, watchdog and gains.
    QCOMPARE(c.request("PRESET GET 3").fields.at("W40"), std::string("32768"));
    QCOMPARE(c.status().watchdogMs, 60000);
    const Message gains = c.request("GAIN ?");
    QCOMPARE(gains.fields.at("W27"), std::string("0.500000"));
    QCOMPARE(gains.fields.at("Red"), std::string("0.250000"));
  }

  void watchdogThroughTheController() {
    RunningEmulator emu;
    LedController c(quick());
    c.open(emu.emulator.devicePath());
    c.setWatchdog(150);
    c.setWeights({{"W57", 0.5}});
    QVERIFY(c.waitForEvent("WATCHDOG", 3000).has_value());
    const LedState s = c.status();
    QCOMPARE(s.levels[2], 0u);
    QVERIFY(s.faults & kFaultWatchdog);
    c.setWatchdog(0);
  }

  void sequenceEventsReachTheHost() {
    RunningEmulator emu;
    LedController c(quick());
    c.open(emu.emulator.devicePath());
    c.definePreset(1, {{"W27", 0.2}});
    c.defineSequence({"1:settle=5:fire=1FF:hold=120"});
    QVERIFY(c.run().count("end"));
    QVERIFY(c.waitForEvent("DONE", 3000).has_value());
    QVERIFY(!c.waitForEvent("DONE", 100).has_value());  // consumed: a second wait waits anew
    int xsync = 0, shots = 0;
    for (const Message& m : c.takeEvents()) {
      xsync += m.name == "XSYNC";
      shots += m.name == "SHOT";
    }
    QCOMPARE(shots, 1);
    QCOMPARE(xsync, kCameraOutputs);
    LedController::Options bad;
    bad.retries = 99;
    QVERIFY(errorOf([&] { LedController x(bad); }).contains("99 retries"));
    bad.retries = 3;
    bad.timeoutMs = 0;
    QVERIFY(errorOf([&] { c.setOptions(bad); }).contains("timeout 0 ms"));
  }

  void cliDrivesTheEmulator() {
    QTemporaryDir dir;
    const QString link = dir.filePath("sphere");
    QProcess emulator;
    emulator.start(QStringLiteral(SKINSTUDIO_BIN), {"led", "emulate", "--pty", "--link", link});
    QVERIFY(emulator.waitForReadyRead(10000));
    QCOMPARE(QString::fromUtf8(emulator.readLine()).trimmed(), link);
    auto cli = [](const QStringList& args) {
      QProcess p;
      p.start(QStringLiteral(SKINSTUDIO_BIN), args);
      p.waitForFinished(30000);
      return std::pair{p.exitCode(), p.readAllStandardOutput() + p.readAllStandardError()};
    };
    const auto status = cli({"led", "status", "--port", link, "--json"});
    QCOMPARE(status.first, 0);
    QCOMPARE(QJsonDocument::fromJson(status.second).object()["preset"].toString(), QString("0"));
    const auto preset = cli({"led", "preset", "d65m-blue", "--port", link, "--json"});
    QCOMPARE(preset.first, 0);
    const QJsonObject p = QJsonDocument::fromJson(preset.second).object();
    QCOMPARE(p["state"].toObject()["preset"].toString(), QString("2"));
    QVERIFY(p["weights"].toObject()["d65m-blue"].toObject()["Blue"].toDouble() > 0);
    const auto bad = cli({"led", "preset", "sunset", "--port", link});
    QCOMPARE(bad.first, 1);
    QVERIFY(bad.second.contains("preset 'sunset'"));
    const auto seq = cli(
        {"led", "sequence", "--port", link, "--steps", "d65m:settle=5:fire=3:hold=110", "--json"});
    QCOMPARE(seq.first, 0);
    QVERIFY(seq.second.contains("\"XSYNC\""));
    const auto off = cli({"led", "preset", "off", "--port", link});
    QCOMPARE(off.first, 0);
    QVERIFY(off.second.contains("preset 0"));
    ::kill(static_cast<pid_t>(emulator.processId()), SIGTERM);
    QVERIFY(emulator.waitForFinished(10000));
    QCOMPARE(emulator.exitCode(), 0);
    QVERIFY(!QFileInfo::exists(link));  // the emulator removed its link
    const auto gone = cli({"led", "status", "--port", link, "--timeout", "100"});
    QCOMPARE(gone.first, 1);
    QVERIFY(gone.second.contains("cannot open"));
  }
};

QTEST_GUILESS_MAIN(TestLed)
#include "test_led.moc"

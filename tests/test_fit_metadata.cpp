// What a capture knows travels with it (issue 29): `fit` takes the white level, the input
// encoding and the rig (with its γ) from the shots' own metadata — the simulator's manifest, a
// capture session's session.json, the shot's header — says where each came from, and warns when
// the command line contradicts them.
#include <QDir>
#include <QFile>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QTemporaryDir>
#include <QtTest>
#include <cmath>
#include <filesystem>

#include "core/io/map_bundle.h"
#include "core/util/json_io.h"
#include "core/workflows/fit_workflow.h"
#include "core/workflows/simulate_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
namespace fs = std::filesystem;

#include "tests/cli_support.h"

namespace {

using skin::test::Run;
using skin::test::run;

// Mean absolute error of ∛Cm over the pixels both the truth and the fit cover.
double cubeRootCmError(const MapBundle& fit, const MapBundle& truth) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
    if (truth.channel("mask")[p] < 0.5f || fit.channel("mask")[p] < 0.5f) continue;
    sum += std::abs(std::cbrt(fit.channel("Cm")[p]) - std::cbrt(truth.channel("Cm")[p]));
    ++n;
  }
  return n ? sum / static_cast<double>(n) : 1e9;
}

std::string manifestSource(const std::string& dir) {
  return "manifest " + fs::absolute(fs::path(dir) / "manifest.json").lexically_normal().string();
}

}  // namespace

class TestFitMetadata : public QObject {
  Q_OBJECT

  QTemporaryDir dir_;
  std::string path(const std::string& name) const {
    return dir_.filePath(QString::fromStdString(name)).toStdString();
  }

  // A small face pair from the simulator (white level 0.8 by default) in a new folder.
  std::string simulate(const std::string& name, Scene scene) {
    workflows::SimulateOptions o;
    scene.subject.kind = "face";
    scene.subject.width = scene.subject.height = 48;
    o.scene = scene;
    o.output = path(name);
    workflows::simulateWorkflow(o);
    return o.output;
  }

  // The fit of a simulated folder's pair with nothing chosen, as `skinstudio fit` without
  // --white-level, --input-encoding or --rig runs it.
  static workflows::FitPhotographsOptions fitOf(const std::string& dir) {
    workflows::FitPhotographsOptions o;
    o.broadband = dir + "/broadband.exr";
    o.blueMix = dir + "/blue-mix.exr";
    return o;
  }

 private slots:
  void initTestCase() {
    QVERIFY(dir_.isValid());
    simulate("clean", Scene{});
  }

  void whiteLevelComesFromTheManifest() {
    const std::string sim = path("clean");
    QCOMPARE(readJsonFile(sim + "/manifest.json")["fit"]["white_level"].get<double>(), 0.8);
    workflows::FitPhotographsOptions o = fitOf(sim);
    o.output = path("clean-maps.exr");
    const workflows::FitPhotographsResult r = workflows::fitPhotographs(o);
    QCOMPARE(r.settings["white_level"]["value"].get<double>(), 0.8);
    QCOMPARE(r.settings["white_level"]["source"].get<std::string>(), manifestSource(sim));
    QCOMPARE(r.settings["input_encoding"]["value"].get<std::string>(), std::string("linear"));
    QVERIFY(r.warnings.empty());
    const MapBundle back = readMapBundle(*o.output);
    QCOMPARE(back.metadata["white_level"].get<double>(), 0.8);
    QCOMPARE(back.metadata["settings"]["white_level"]["source"].get<std::string>(),
             manifestSource(sim));

    // The Cm error is the small one: a third of the one with the old default white level.
    const MapBundle truth = readMapBundle(sim + "/truth.exr");
    workflows::FitPhotographsOptions wrong = fitOf(sim);
    wrong.fit.pixels.whiteLevel = 1;
    wrong.chosen.whiteLevel = true;
    const workflows::FitPhotographsResult w = workflows::fitPhotographs(wrong);
    QCOMPARE(w.warnings.size(), std::size_t(1));
    const double good = cubeRootCmError(r.maps, truth), bad = cubeRootCmError(w.maps, truth);
    QVERIFY2(good < 0.012 && good < 0.6 * bad,
             qPrintable(QString("cube-root Cm MAE %1 with the manifest's white level, %2 with 1")
                            .arg(good)
                            .arg(bad)));
  }

  void aContradictingWhiteLevelIsAWarning() {
    const QString sim = QString::fromStdString(path("clean"));
    const QStringList pair = {"fit", "--broadband", sim + "/broadband.exr", "--blue-mix",
                              sim + "/blue-mix.exr"};
    const Run given = run(pair + QStringList{"--white-level", "1", "-o",
                                             QString::fromStdString(path("w1.exr")), "--json"});
    QCOMPARE(given.exitCode, 0);
    QVERIFY2(
        given.err.contains("skinstudio: warning: --white-level 1 contradicts manifest.json's 0.8"),
        given.err.constData());
    const QJsonObject j = QJsonDocument::fromJson(given.out).object();
    QCOMPARE(j["white_level"].toObject()["value"].toDouble(), 1.0);
    QCOMPARE(j["white_level"].toObject()["source"].toString(), QString("command line"));

    // Without --white-level: the manifest's, no warning, and the text output says so.
    const Run plain = run(pair + QStringList{"-o", QString::fromStdString(path("w08.exr"))});
    QCOMPARE(plain.exitCode, 0);
    QVERIFY2(!plain.err.contains("warning"), plain.err.constData());
    QVERIFY2(plain.out.contains("white level 0.8 (" +
                                QByteArray::fromStdString(manifestSource(sim.toStdString())) + ")"),
             plain.out.constData());
  }

  void aResponsePairGetsItsGammaAndRigFromTheManifest() {
    // Shots encoded with γ 0.5 by a rig whose calibrated profile says so (a response fit).
    Scene scene;
    scene.effects = {Effect::Response};
    scene.camera.gamma = Vec3(0.5, 0.5, 0.5);
    scene.rig.name = "calibrated";
    scene.rig.gamma = Vec3(0.5, 0.5, 0.5);
    const std::string sim = simulate("response", scene);
    const nlohmann::json manifest = readJsonFile(sim + "/manifest.json");
    QCOMPARE(manifest["fit"]["input_encoding"].get<std::string>(), std::string("camera"));

    const workflows::FitPhotographsResult r = workflows::fitPhotographs(fitOf(sim));
    QCOMPARE(r.settings["input_encoding"]["value"].get<std::string>(), std::string("camera"));
    QCOMPARE(r.settings["rig"]["source"].get<std::string>(), manifestSource(sim));
    QCOMPARE(r.settings["rig"]["value"]["name"].get<std::string>(), std::string("calibrated"));
    QCOMPARE(r.maps.metadata["rig_sha256"].get<std::string>(),
             manifest["rig_sha256"].get<std::string>());
    QCOMPARE(r.maps.metadata["input_encoding"].get<std::string>(), std::string("camera"));
    const MapBundle truth = readMapBundle(sim + "/truth.exr");
    const double err = cubeRootCmError(r.maps, truth);
    QVERIFY2(err < 0.012, qPrintable(QString("cube-root Cm MAE %1").arg(err)));

    // A response γ the rig profile does not have (not fittable as the manifest says) decodes
    // with the simulated camera's γ.
    Scene other = scene;
    other.rig = RigProfile{};
    const std::string sim2 = simulate("response-uncalibrated", other);
    QVERIFY(!readJsonFile(sim2 + "/manifest.json")["fit"]["fittable"].get<bool>());
    const workflows::FitPhotographsResult r2 = workflows::fitPhotographs(fitOf(sim2));
    QCOMPARE(r2.settings["rig"]["value"]["gamma"][0].get<double>(), 0.5);
    const double err2 = cubeRootCmError(r2.maps, readMapBundle(sim2 + "/truth.exr"));
    QVERIFY2(err2 < 0.012, qPrintable(QString("cube-root Cm MAE %1").arg(err2)));

    // A rig on the command line that is not the manifest's is used, and said.
    workflows::FitPhotographsOptions chosen = fitOf(sim);
    chosen.chosen.rig = true;
    const workflows::FitPhotographsResult c = workflows::fitPhotographs(chosen);
    QCOMPARE(c.warnings.size(), std::size_t(1));
    QVERIFY(QString::fromStdString(c.warnings[0]).contains("contradicts manifest.json's rig"));
    QCOMPARE(c.maps.metadata["rig_sha256"].get<std::string>(), RigProfile{}.hash());
  }

  void aMalformedManifestIsAClearError() {
    const fs::path clean = path("clean"), bad = path("bad");
    fs::create_directories(bad);
    for (const char* f : {"broadband.exr", "blue-mix.exr"}) fs::copy_file(clean / f, bad / f);
    nlohmann::json m = readJsonFile(clean / "manifest.json");
    m["fit"]["white_level"] = "bright";
    {
      QFile out(QString::fromStdString((bad / "manifest.json").string()));
      QVERIFY(out.open(QIODevice::WriteOnly));
      out.write(QByteArray::fromStdString(m.dump()));
    }
    const QString e = errorOf([&] { workflows::fitPhotographs(fitOf(bad.string())); });
    QVERIFY2(e.contains(QString::fromStdString((bad / "manifest.json").string())) &&
                 e.contains("white_level") && e.contains("bright"),
             qPrintable(e));
    {
      QFile out(QString::fromStdString((bad / "manifest.json").string()));
      QVERIFY(out.open(QIODevice::WriteOnly));
      out.write("{\"format\": \"skinstudio-simulation\", \"files\": [");
    }
    const QString e2 = errorOf([&] { workflows::fitPhotographs(fitOf(bad.string())); });
    QVERIFY2(e2.contains(QString::fromStdString((bad / "manifest.json").string())), qPrintable(e2));
  }

  void aCaptureSessionsHintAndTheShotHeaderAreRead() {
    // session/camera/shot with the session's fit hint and rig profile.
    const fs::path session = path("session");
    fs::create_directories(session / "cam1");
    for (const char* f : {"broadband.exr", "blue-mix.exr"})
      fs::copy_file(fs::path(path("clean")) / f, session / "cam1" / f);
    RigProfile rig;
    rig.name = "sphere-2";
    const nlohmann::json info = {
        {"format", "skinstudio-capture-session"},
        {"version", 1},
        {"rig_profile",
         {{"source", "built-in default"}, {"hash", rig.hash()}, {"profile", rig.toJson()}}},
        {"fit_hint", {{"input_encoding", "linear"}, {"white_level", 0.8}}}};
    {
      QFile out(QString::fromStdString((session / "session.json").string()));
      QVERIFY(out.open(QIODevice::WriteOnly));
      out.write(QByteArray::fromStdString(info.dump()));
    }
    const workflows::ShotMetadata m =
        workflows::readShotMetadata(session / "cam1" / "broadband.exr");
    QVERIFY(m.whiteLevel && m.rig);
    QCOMPARE(m.whiteLevel->value, 0.8);
    QCOMPARE(m.rig->value.name, std::string("sphere-2"));
    QVERIFY(QString::fromStdString(m.whiteLevel->source).startsWith("session /"));

    // A lone shot whose header carries the hint.
    Image img = readImage(path("clean") + "/broadband.exr");
    img.attributes["skinstudio:metadata"] =
        nlohmann::json{{"fit", {{"input_encoding", "linear"}, {"white_level", 0.75}}}}.dump();
    const workflows::ShotMetadata h = workflows::headerShotMetadata(img, "lone.exr");
    QVERIFY(h.whiteLevel && !h.rig);
    QCOMPARE(h.whiteLevel->value, 0.75);

    // No metadata: the defaults, as before.
    fs::create_directories(path("plain"));
    QVERIFY(workflows::readShotMetadata(fs::path(path("plain")) / "broadband.exr").empty());
  }
};

QTEST_GUILESS_MAIN(TestFitMetadata)
#include "test_fit_metadata.moc"

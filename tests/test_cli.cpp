// The CLI contract, exercised through the real skinstudio binary.
#include <QDir>
#include <QFile>
#include <QFileInfo>
#include <QJsonArray>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QScopeGuard>
#include <QTemporaryDir>
#include <QtTest>

#include "core/io/map_bundle.h"
#include "core/maps/maps_ops.h"
#include "core/render/mesh.h"
#include "core/sim/capture.h"

#include "tests/cli_support.h"

namespace {

using skin::test::Run;
using skin::test::run;

// --json output must be exactly one JSON object.
QJsonObject runJson(const QStringList& args) {
  QStringList all = args;
  all << "--json";
  const Run r = run(all);
  if (r.exitCode != 0) qWarning("stderr: %s", r.err.constData());
  QJsonParseError e;
  const QJsonDocument doc = QJsonDocument::fromJson(r.out, &e);
  if (r.exitCode != 0 || e.error != QJsonParseError::NoError || !doc.isObject()) {
    qWarning("not one JSON object: %s", r.out.constData());
    return {};
  }
  return doc.object();
}

double num(const QJsonValue& v) {
  return v.toDouble();
}

}  // namespace

class CliTest : public QObject {
  Q_OBJECT
 private slots:
  void manPageFollowsTheCommandTable() {
    // The man page is generated from the same table as --help: every command and option is in
    // it, so the two cannot drift apart.
    const Run man = run({"--man"});
    QCOMPARE(man.exitCode, 0);
    QVERIFY(man.out.startsWith(".TH SKINSTUDIO 1"));
    const Run top = run({"--help"});
    int commands = 0;
    for (const QByteArray& line : top.out.split('\n')) {
      if (!line.startsWith("  ") || line.startsWith("   ")) continue;
      const QList<QByteArray> words = line.trimmed().split(' ');
      QByteArray name = words[0];
      if (words.size() > 1 && !words[1].isEmpty() && words[1][0] >= 'a' && words[1][0] <= 'z' &&
          top.out.contains("  " + words[0] + " " + words[1] + " "))
        name += " " + words[1];
      const Run help = run((QString::fromUtf8(name).split(' ') << "--help"));
      if (help.exitCode != 0) continue;  // a group line, not a command
      ++commands;
      QByteArray roffName = name;
      QVERIFY2(man.out.contains(".SS \"skinstudio " + roffName.replace("-", "\\-")),
               name.constData());
      for (const QByteArray& h : help.out.split('\n')) {
        const qsizetype at = h.indexOf("--");
        if (!h.startsWith("  ") || at < 0) continue;
        QByteArray option = h.mid(at + 2);
        option = option.left(option.indexOf(' ') < 0 ? option.size() : option.indexOf(' '));
        if (option == "json" || option == "help") continue;
        QVERIFY2(man.out.contains("\\-\\-" + option.replace("-", "\\-")),
                 (name + " --" + option).constData());
      }
    }
    QVERIFY2(commands > 40, QByteArray::number(commands).constData());
  }

  void renderCommand() {
    QTemporaryDir dir;
    const QString sim = dir.filePath("sim");
    QCOMPARE(run({"simulate", "capture-pair", "--subject", "patch", "--size", "48x48", "-o", sim})
                 .exitCode,
             0);
    const QString maps = sim + "/truth.exr", out = dir.filePath("row.exr");
    // A cache folder of its own: the first process computes the profiles, the next reads them.
    const QByteArray previousCache = qgetenv("XDG_CACHE_HOME");
    qputenv("XDG_CACHE_HOME", dir.filePath("cache").toUtf8());
    const auto restoreCache =
        qScopeGuard([&previousCache] { qputenv("XDG_CACHE_HOME", previousCache); });
    const QStringList row = {"render",
                             maps,
                             "--illuminant",
                             "W27,Blue",
                             "--effects",
                             "sss,specular,shading",
                             "--light",
                             "point:0,0,100+uniform::0.3",
                             "--profile-bins",
                             "3,1,3,1",
                             "--layers",
                             "-o",
                             out};
    const QJsonObject r = runJson(row);
    QCOMPARE(r["width"].toInt(), 2 * 48 + 4);  // two renders side by side
    QCOMPARE(r["renders"].toArray().size(), 2);
    const QJsonObject first = r["renders"].toArray()[0].toObject();
    const QJsonObject second = r["renders"].toArray()[1].toObject();
    QCOMPARE(first["counters"].toObject()["profile_nodes"].toInt(), 9);
    QCOMPARE(first["profiles"].toArray()[0].toObject()["source"].toString(), QString("built"));
    // Blue weights the spectral profiles W27 computed.
    QCOMPARE(second["counters"].toObject()["profile_nodes"].toInt(), 0);
    QCOMPARE(second["profiles"].toArray()[0].toObject()["source"].toString(), QString("weighted"));
    QVERIFY(QFile::remove(out));
    const QJsonObject again = runJson(row);
    for (const auto& render : again["renders"].toArray()) {
      QCOMPARE(render.toObject()["counters"].toObject()["profile_nodes"].toInt(), 0);
      QCOMPARE(render.toObject()["profiles"].toArray()[0].toObject()["source"].toString(),
               QString("disk"));
    }
    QCOMPARE(first["counters"].toObject()["shadow_rays"].toInt(), 0);  // not asked for
    const skin::Image img = skin::readImage(out.toStdString());
    QCOMPARE(img.channels, 9);
    const auto meta = nlohmann::json::parse(img.attributes.at("skinstudio:metadata"));
    QCOMPARE(QString::fromStdString(meta["format"]), QString("skinstudio-render"));
    QVERIFY(meta["inputs_sha256"].contains(maps.toStdString()));
    // A mesh over the same maps, through its camera.
    const QString obj = dir.filePath("patch.obj");
    skin::writeObj(obj.toStdString(),
                   skin::meshFromHeightMap(std::vector<float>(48 * 48, 0.0f), 48, 48, 1.0));
    const QJsonObject m = runJson({"render", maps, "--mesh", obj, "--size", "64x48",
                                   "--profile-bins", "2,1,2,1", "-o", dir.filePath("mesh.png")});
    QCOMPARE(m["width"].toInt(), 64);
    QCOMPARE(m["encoding"].toString(), QString("srgb"));
    // Bad geometry and values: the file or value named, nothing written.
    skin::Image small;
    small.width = small.height = 10;
    small.channels = 1;
    small.channelNames = {"Y"};
    small.pixels.assign(100, 0.0f);
    const QString height = dir.filePath("height.exr");
    skin::writeImage(height.toStdString(), small);
    const QString none = dir.filePath("never.png");
    Run bad = run({"render", maps, "--height", height, "-o", none});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY2(bad.err.contains("height.exr") && bad.err.contains("size"), bad.err.constData());
    QFile noUv(dir.filePath("nouv.obj"));
    QVERIFY(noUv.open(QIODevice::WriteOnly));
    noUv.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    noUv.close();
    bad = run({"render", maps, "--mesh", noUv.fileName(), "-o", none});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY2(bad.err.contains("missing UVs") && bad.err.contains("nouv.obj"), bad.err.constData());
    bad = run({"render", maps, "--effects", "sss,glow", "-o", none});
    QCOMPARE(bad.exitCode, 2);
    QVERIFY(bad.err.contains("glow"));
    bad = run({"render", maps, "--effects", "shadows", "-o", none});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY(bad.err.contains("point light"));
    bad = run({"render", maps, "-o", maps});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY2(bad.err.contains("is an input of this command"), bad.err.constData());
    QVERIFY(!QFileInfo::exists(none));
  }

  void version() {
    const Run r = run({"--version"});
    QCOMPARE(r.exitCode, 0);
    QVERIFY(r.out.startsWith("skinstudio 0."));
    QVERIFY(!runJson({"--version"})["version"].toString().isEmpty());
  }

  void helpForEveryCommand() {
    const Run top = run({"--help"});
    QCOMPARE(top.exitCode, 0);
    for (const char* c : {"color convert",
                          "color delta-e",
                          "color adapt",
                          "spectrum info",
                          "spectrum color",
                          "spectrum list",
                          "model spectrum",
                          "model color",
                          "model diffusion",
                          "model profile",
                          "model gamut",
                          "lut build",
                          "lut info",
                          "simulate",
                          "simulate capture-pair",
                          "led status",
                          "led emulate",
                          "simulate chart-series",
                          "chart detect",
                          "calibrate response",
                          "calibrate metamer",
                          "calibrate illuminant",
                          "gui",
                          "bench"}) {
      QVERIFY2(top.out.contains(c), c);
      QStringList args = QString(c).split(' ');
      args << "--help";
      const Run r = run(args);
      QCOMPARE(r.exitCode, 0);
      QVERIFY2(r.out.startsWith("usage: skinstudio " + QByteArray(c)), r.out.constData());
      QVERIFY(r.out.contains("--json"));
    }
  }

  void colorConvert() {
    // colour-science's XYZ_to_Lab test value: XYZ (Y = 1) to Lab against the xy-derived D65 white.
    const auto o =
        runJson({"color", "convert", "--from", "xyz", "--to", "lab", "--scale", "1", "--white",
                 "0.95045593,1,1.08905775", "0.20654008", "0.12197225", "0.05136952"});
    const QJsonArray v = o["values"].toArray();
    QCOMPARE(v.size(), 3);
    QVERIFY(std::abs(num(v[0]) - 41.52787529) < 1e-6);
    QVERIFY(std::abs(num(v[1]) - 52.63858304) < 1e-6);
    QVERIFY(std::abs(num(v[2]) - 26.92317922) < 1e-6);
    const auto s = runJson({"color", "convert", "--from", "xyz", "--to", "srgb", "--scale", "1",
                            "0.20654008", "0.12197225", "0.05136952"});
    QVERIFY(std::abs(num(s["values"].toArray()[0]) - 0.70573936) < 1e-6);
    // Negative values are numbers, not options.
    const auto lch =
        runJson({"color", "convert", "--from", "lab", "--to", "lch", "50", "-20", "-30"});
    QVERIFY(std::abs(num(lch["values"].toArray()[1]) - std::hypot(20.0, 30.0)) < 1e-9);
    const auto s8 =
        runJson({"color", "convert", "--from", "srgb8", "--to", "srgb8", "255", "0", "128"});
    QCOMPARE(s8["values"].toArray()[2].toDouble(), 128.0);
    const auto rt =
        runJson({"color", "convert", "--from", "srgb8", "--to", "lab", "255", "255", "255"});
    QVERIFY(std::abs(num(rt["values"].toArray()[0]) - 100.0) < 0.1);
  }

  void colorDeltaE() {
    const auto o = runJson({"color", "delta-e", "50", "2.6772", "-79.7751", "50", "0", "-82.7485"});
    QVERIFY(std::abs(num(o["delta_e"]) - 2.0425) < 1e-4);
    const auto o76 =
        runJson({"color", "delta-e", "--formula", "cie76", "50", "0", "0", "53", "4", "0"});
    QVERIFY(std::abs(num(o76["delta_e"]) - 5.0) < 1e-12);
  }

  void colorAdapt() {
    const auto o = runJson({"color", "adapt", "--transform", "cat02", "--from-white", "D65",
                            "--to-white", "0.9642956764,1,0.8251046025", "0.95", "1", "1.08"});
    QCOMPARE(o["matrix"].toArray().size(), 3);
    QCOMPARE(o["transform"].toString(), QString("cat02"));
    // The source white maps to the destination white (whites computed from the spectra).
    const QJsonArray whiteA = runJson({"spectrum", "color", "--reflectance",
                                       "colorchecker-ohta:white_9.5", "--illuminant", "A"})["white"]
                                  .toArray();
    QCOMPARE(whiteA.size(), 3);
    const auto w = runJson({"color", "adapt", "--transform", "bianco-2010", "--from-white", "A",
                            "--to-white", "D65", QString::number(num(whiteA[0]), 'g', 17),
                            QString::number(num(whiteA[1]), 'g', 17),
                            QString::number(num(whiteA[2]), 'g', 17)});
    const QJsonArray out = w["xyz"].toArray(), d65 = w["to_white"].toArray();
    for (int i = 0; i < 3; ++i) QVERIFY(std::abs(num(out[i]) - num(d65[i])) < 1e-9);
  }

  void spectrumInfo() {
    const auto o = runJson({"spectrum", "info", "D65"});
    QCOMPARE(o["kind"].toString(), QString("illuminant"));
    QCOMPARE(num(o["step_nm"]), 5.0);
    QCOMPARE(o["sha256"].toString().size(), 64);
    const double cct = num(o["emitters"].toArray()[0].toObject()["cct_K"]);
    QVERIFY(std::abs(cct - 6504) < 2);
    const auto c = runJson({"spectrum", "info", "colorchecker-ohta"});
    QCOMPARE(c["columns"].toArray().size(), 24);
    QVERIFY(!c.contains("emitters"));
    const auto m = runJson({"spectrum", "info", "eumelanin"});
    QVERIFY(m["step_nm"].isNull());  // irregular digitised points
  }

  void spectrumColor() {
    const auto o = runJson({"spectrum", "color", "--reflectance", "colorchecker-ohta",
                            "--illuminant", "D65", "--camera", "canon-eos-200d"});
    const QJsonArray samples = o["samples"].toArray();
    QCOMPARE(samples.size(), 24);
    const QJsonObject light = samples[1].toObject();
    QCOMPARE(light["name"].toString(), QString("light_skin"));
    for (const char* key : {"xyz", "lab", "srgb", "camera_rgb"})
      QVERIFY2(light[key].toArray().size() == 3, key);
    QVERIFY(std::abs(num(o["white"].toArray()[1]) - 100.0) < 1e-9);
    // The chart's white patch is close to the white in Lab.
    QVERIFY(num(samples[18].toObject()["lab"].toArray()[0]) > 90);
    const auto ten =
        runJson({"spectrum", "color", "--reflectance", "colorchecker-ohta:red", "--illuminant",
                 "LED-B3", "--observer", "10", "--grid", "380:780:10"});
    QCOMPARE(ten["samples"].toArray().size(), 1);
  }

  void userFiles() {
    QTemporaryDir dir;
    const QString good = dir.filePath("grey.csv");
    QFile f(good);
    QVERIFY(f.open(QIODevice::WriteOnly));
    f.write("wavelength_nm,grey\n380,0.18\n780,0.18\n");
    f.close();
    const auto o = runJson({"spectrum", "color", "--reflectance", good, "--illuminant", "D65"});
    QVERIFY(std::abs(num(o["samples"].toArray()[0].toObject()["xyz"].toArray()[1]) - 18.0) < 1e-9);
    const QString bad = dir.filePath("bad.csv");
    QFile b(bad);
    QVERIFY(b.open(QIODevice::WriteOnly));
    b.write("wavelength_nm,grey\n380,0.18\n400,oops\n");
    b.close();
    const Run r = run({"spectrum", "info", bad, "--json"});
    QCOMPARE(r.exitCode, 1);
    QVERIFY(r.out.isEmpty());
    QVERIFY2(r.err.contains((bad + ":3").toUtf8()), r.err.constData());
    QCOMPARE(r.err.count('\n'), 1);
    // A partial-range file is an error unless an outside policy is given.
    QFile n(dir.filePath("narrow.csv"));
    QVERIFY(n.open(QIODevice::WriteOnly));
    n.write("wavelength_nm,grey\n400,0.5\n700,0.5\n");
    n.close();
    const Run narrow =
        run({"spectrum", "color", "--reflectance", n.fileName(), "--illuminant", "D65", "--json"});
    QCOMPARE(narrow.exitCode, 1);
    QVERIFY(narrow.err.contains("400-700"));
    QVERIFY(!runJson({"spectrum", "color", "--reflectance", n.fileName(), "--illuminant", "D65",
                      "--outside", "clamp"})
                 .isEmpty());
  }

  void errors_data() {
    QTest::addColumn<QStringList>("args");
    QTest::addColumn<int>("exitCode");
    QTest::addColumn<QString>("needle");
    QTest::newRow("unknown command") << QStringList{"paint"} << 2 << "paint";
    QTest::newRow("unknown space")
        << QStringList{"color", "convert", "--from", "labx", "--to", "xyz", "1", "2", "3"} << 2
        << "labx";
    QTest::newRow("missing option")
        << QStringList{"color", "convert", "--to", "xyz", "1", "2", "3"} << 2 << "--from";
    QTest::newRow("too few values") << QStringList{"color", "delta-e", "1", "2", "3"} << 2 << "6";
    QTest::newRow("not a number") << QStringList{"color", "delta-e", "1", "2", "x", "1", "2", "3"}
                                  << 2 << "'x'";
    QTest::newRow("nan value") << QStringList{"color", "delta-e", "nan", "2", "3", "1", "2", "3"}
                               << 2 << "not finite";
    QTest::newRow("unknown option")
        << QStringList{"color", "delta-e", "--fast", "1", "2", "3", "1", "2", "3"} << 2 << "--fast";
    QTest::newRow("bad formula") << QStringList{"color", "delta-e", "--formula", "cmc", "1",
                                                "2",     "3",       "1",         "2",   "3"}
                                 << 1 << "cmc";
    QTest::newRow("bad transform")
        << QStringList{"color", "adapt", "--transform", "hpe", "--from-white", "D65", "--to-white",
                       "A",     "1",     "1",           "1"}
        << 1 << "bianco-2010";
    QTest::newRow("bad white") << QStringList{"color", "adapt",      "--from-white",
                                              "0,0,0", "--to-white", "A",
                                              "1",     "1",          "1"}
                               << 1 << "0,0,0";
    QTest::newRow("missing file") << QStringList{"spectrum", "info", "/no/such/file.csv"} << 1
                                  << "/no/such/file.csv";
    QTest::newRow("unknown builtin")
        << QStringList{"spectrum",          "color",        "--reflectance",
                       "colorchecker-ohta", "--illuminant", "D66"}
        << 1 << "D66";
    QTest::newRow("bad column") << QStringList{"spectrum", "info", "colorchecker-ohta:skin"} << 1
                                << "light_skin";
    QTest::newRow("bad grid") << QStringList{"spectrum",      "color",
                                             "--reflectance", "colorchecker-ohta",
                                             "--illuminant",  "D65",
                                             "--grid",        "380:781:5"}
                              << 1 << "380:781:5";
    QTest::newRow("srgb8 not integer")
        << QStringList{"color", "convert", "--from", "srgb8", "--to", "lab", "1.5", "2", "3"} << 1
        << "1.5";
    QTest::newRow("bench filter") << QStringList{"bench", "--filter", "nothing-matches"} << 2
                                  << "--filter";
  }
  void errors() {
    QFETCH(QStringList, args);
    QFETCH(int, exitCode);
    QFETCH(QString, needle);
    args << "--json";
    const Run r = run(args);
    QCOMPARE(r.exitCode, exitCode);
    QVERIFY2(r.out.isEmpty(), r.out.constData());
    QVERIFY2(r.err.contains(needle.toUtf8()), r.err.constData());
    QCOMPARE(r.err.count('\n'), 1);
  }

  void modelCommands() {
    const auto s = runJson(
        {"model", "spectrum", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07", "--che", "0.25"});
    const QJsonArray r = s["reflectance"].toArray();
    QCOMPARE(r.size(), 81);
    QCOMPARE(s["wavelength_nm"].toArray().size(), 81);
    for (const auto& v : r) QVERIFY(v.toDouble() > 0 && v.toDouble() < 1);
    QCOMPARE(s["model_config_sha256"].toString().size(), 64);
    const Run out = run({"model", "spectrum", "--cm", "0.6", "--betam", "0.5", "--ch", "0.07",
                         "--che", "0.25", "--json"});
    QCOMPARE(out.exitCode, 1);
    QVERIFY(out.err.contains("Cm") && out.out.isEmpty());
    const auto clamped = runJson({"model", "spectrum", "--cm", "0.6", "--betam", "0.5", "--ch",
                                  "0.07", "--che", "0.25", "--clamp"});
    QCOMPARE(clamped["parameters"].toObject()["cm"].toDouble(), 0.5);

    const auto c = runJson({"model", "color", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07",
                            "--che", "0.25", "--illuminant", "D65", "--camera", "canon-eos-200d"});
    for (const char* key : {"xyz", "lab", "srgb", "camera_rgb"})
      QVERIFY2(c[key].toArray().size() == 3, key);

    const auto mix = runJson({"model", "color", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07",
                              "--che", "0.25", "--led-mix", "W57=1,Blue=0.5"});
    QVERIFY(num(mix["white"].toArray()[2]) > num(c["white"].toArray()[2]));  // bluer white
    QCOMPARE(run({"model", "color", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07", "--che",
                  "0.25", "--led-mix", "UV=1", "--json"})
                 .exitCode,
             1);
    QCOMPARE(run({"model", "color", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07", "--che",
                  "0.25", "--json"})
                 .exitCode,
             2);
    // Jensen et al. 2001 Table 1, Skin1 red: R_d 0.44.
    const auto d = runJson({"model", "diffusion", "--sigma-a", "0.032", "--sigma-s-prime", "0.74",
                            "--eta-top", "1.3"});
    QVERIFY(std::abs(num(d["R_total"]) - 0.44) < 0.01);
    const auto slab = runJson({"model", "diffusion", "--sigma-a", "0.1", "--sigma-s-prime", "5",
                               "--thickness", "0.1", "--poles", "12"});
    QVERIFY(slab["thin_slab_clamped"].toBool());
    QCOMPARE(slab["pole_pairs"].toInt(), 12);
    QVERIFY(num(slab["T_total"]) >= 0 && num(slab["R_total"]) >= 0);
    const Run badPoles = run({"model", "diffusion", "--sigma-a", "0.1", "--sigma-s-prime", "5",
                              "--thickness", "0.1", "--poles", "-3", "--json"});
    QCOMPARE(badPoles.exitCode, 2);

    const auto p = runJson({"model", "profile", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07",
                            "--che", "0.25", "--r-max", "2", "--samples", "5", "--wavelength",
                            "650", "--q-samples", "2048"});
    QCOMPARE(p["R"].toArray().size(), 5);
    QVERIFY(num(p["R"].toArray()[0]) > num(p["R"].toArray()[4]));
    const auto rgb = runJson({"model", "profile", "--cm", "0.0135", "--betam", "0.5", "--ch",
                              "0.07", "--che", "0.25", "--r-max", "1", "--samples", "3",
                              "--illuminant", "D65", "--q-samples", "1024"});
    QCOMPARE(rgb["R"].toArray()[0].toArray().size(), 3);
    const Run offGrid =
        run({"model", "profile", "--cm", "0.0135", "--betam", "0.5", "--ch", "0.07", "--che",
             "0.25", "--r-max", "1", "--samples", "3", "--wavelength", "652", "--json"});
    QCOMPARE(offGrid.exitCode, 1);
    QVERIFY(offGrid.err.contains("652"));

    const auto g = runJson(
        {"model", "gamut", "--illuminant", "D65", "--reference", "colorchecker-ohta:dark_skin"});
    QCOMPARE(g["matches"].toArray().size(), 1);
    QVERIFY(g.contains("coverage"));
  }

  void lutCommands() {
    QTemporaryDir dir;
    const QString file = dir.filePath("d65.skinlut");
    const auto b =
        runJson({"lut", "build", "--condition", "D65", "--bins", "16,3,16,2", "-o", file});
    QCOMPARE(b["entries"].toInt(), 16 * 3 * 16 * 2);
    const auto info = runJson({"lut", "info", file});
    QCOMPARE(info["condition"].toString(), QString("D65"));
    QCOMPARE(info["features"].toArray().size(), 3);
    QVERIFY(info["hashes"].toObject().contains("model_config"));
    QVERIFY(!info.contains("axes"));
    QVERIFY(runJson({"lut", "info", file, "--axes"}).contains("axes"));
    QFile f(file);
    QVERIFY(f.open(QIODevice::ReadWrite));
    f.seek(f.size() - 4);
    f.write("oops");
    f.close();
    const Run bad = run({"lut", "info", file, "--json"});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY2(bad.err.contains("checksum") && bad.err.contains(file.toUtf8()), bad.err.constData());
    const Run noDir = run({"lut", "build", "--condition", "D65", "--bins", "16,3,16,2", "-o",
                           dir.filePath("missing/x.skinlut"), "--json"});
    QCOMPARE(noDir.exitCode, 1);
    QVERIFY(noDir.err.contains("missing"));
    // --cache builds into the user cache once, then reuses it.
    const QByteArray previousCache = qgetenv("XDG_CACHE_HOME");
    qputenv("XDG_CACHE_HOME", dir.path().toUtf8());
    const auto c1 = runJson({"lut", "build", "--condition", "A", "--bins", "16,3,16,2", "--cache"});
    const auto c2 = runJson({"lut", "build", "--condition", "A", "--bins", "16,3,16,2", "--cache"});
    qputenv("XDG_CACHE_HOME", previousCache);
    QVERIFY(c1["file"].toString().startsWith(dir.path()));
    QCOMPARE(c1["file"].toString(), c2["file"].toString());
    QVERIFY(QFile::exists(c1["file"].toString()));
    const Run badCondition = run({"lut", "build", "--condition", "D66", "-o", file, "--json"});
    QCOMPARE(badCondition.exitCode, 1);
  }

  void fitPipelineOnRealFiles() {
    // A rendered capture pair of known maps, written as EXR files; the search trees the fits
    // keep go to a cache folder of the test's own.
    QTemporaryDir dir;
    const auto path = [&](const char* n) { return dir.filePath(n); };
    const QByteArray previousCache = qgetenv("XDG_CACHE_HOME");
    qputenv("XDG_CACHE_HOME", dir.filePath("cache").toUtf8());
    const auto restoreCache =
        qScopeGuard([&previousCache] { qputenv("XDG_CACHE_HOME", previousCache); });
    skin::MapBundle truth = skin::MapBundle::create(24, 16);
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      truth.channel("Cm")[p] = 0.005f + 0.0004f * static_cast<float>(p % 24);
      truth.channel("betam")[p] = 0.5f;
      truth.channel("Ch")[p] = 0.01f + 0.005f * static_cast<float>(p / 24);
      truth.channel("Che")[p] = 0.2f;
      truth.channel("mask")[p] = 1;
    }
    const skin::CapturePair pair =
        skin::renderCapturePair(skin::SkinModel{}, skin::RigProfile{}, truth, 0.7);
    skin::writeImage(path("bb.exr").toStdString(), pair.broadband);
    skin::writeImage(path("mix.exr").toStdString(), pair.blueMix);
    const QString lut = path("led.skinlut");
    QVERIFY(
        !runJson({"lut", "build", "--condition", "led-sphere", "--bins", "48,10,48,4", "-o", lut})
             .isEmpty());
    const auto fit = runJson({"fit", "--broadband", path("bb.exr"), "--blue-mix", path("mix.exr"),
                              "--lut", lut, "--white-level", "0.7", "-o", path("maps.exr")});
    QCOMPARE(fit["fitted"].toInt(), 24 * 16);
    QVERIFY(fit["residual_delta_e00"].toObject()["median"].toDouble() < 1.0);
    QVERIFY(fit.contains("seconds"));
    // The first kd-tree fit with a LUT builds the search tree and keeps it; the next reads it.
    QCOMPARE(fit["search_tree"].toObject()["source"].toString(), QString("built"));
    QCOMPARE(QDir(dir.filePath("cache/skinstudio/lut")).entryList({"search-*.kdtree"}).size(), 1);
    const auto again =
        runJson({"fit", "--broadband", path("bb.exr"), "--blue-mix", path("mix.exr"), "--lut", lut,
                 "--white-level", "0.7", "-o", path("maps-again.exr")});
    QCOMPARE(again["search_tree"].toObject()["source"].toString(), QString("cache"));
    QCOMPARE(again["residual_delta_e00"].toObject()["median"].toDouble(),
             fit["residual_delta_e00"].toObject()["median"].toDouble());
    const skin::MapBundle maps = skin::readMapBundle(path("maps.exr").toStdString());
    QVERIFY(maps.metadata["inputs_sha256"].contains(path("bb.exr").toStdString()));
    QCOMPARE(maps.metadata["mode"].get<std::string>(), std::string("joint"));
    double err = 0;
    for (std::size_t p = 0; p < truth.pixelCount(); ++p)
      err += std::abs(maps.channel("Cm")[p] - truth.channel("Cm")[p]);
    QVERIFY(err / static_cast<double>(truth.pixelCount()) < 0.002);
    // Isolation, edits, reconstruction and comparison on those files.
    QCOMPARE(runJson({"isolate", "--broadband", path("bb.exr"), "--blue-mix", path("mix.exr"), "-o",
                      path("blue.exr")})["negative_clamped"]
                 .toInt(),
             0);
    QVERIFY(QFile::exists(path("blue.exr")));
    QVERIFY(!runJson({"edit", path("maps.exr"), "--tan", "1", "-o", path("tan.exr")}).isEmpty());
    QVERIFY(
        !runJson({"reconstruct", path("maps.exr"), "--illuminant", "W27", "-o", path("w27.png")})
             .isEmpty());
    QVERIFY(
        !runJson({"reconstruct", path("tan.exr"), "--illuminant", "W27", "-o", path("tan27.png")})
             .isEmpty());
    QVERIFY(
        !runJson({"reconstruct", path("maps.exr"), "--illuminant", "D65", "-o", path("d65.exr")})
             .isEmpty());
    const auto cmp = runJson({"compare", path("w27.png"), path("tan27.png")});
    QVERIFY(cmp["delta_e00"].toObject()["median"].toDouble() > 1.0);  // tanning shows
    QCOMPARE(runJson({"compare", path("w27.png"), path("w27.png")})["delta_e00"]
                 .toObject()["max"]
                 .toDouble(),
             0.0);
    // Broadband-only and an albedo fit of the display reconstruction under D65.
    QVERIFY(!runJson({"fit", "--broadband", path("bb.exr"), "--mode", "broadband", "--lut", lut,
                      "--white-level", "0.7", "-o", path("bbonly.exr")})
                 .isEmpty());
    const QString d65Lut = path("d65.skinlut");
    QVERIFY(!runJson({"lut", "build", "--condition", "D65", "--bins", "32,5,32,3", "-o", d65Lut})
                 .isEmpty());
    const auto albedo = runJson({"fit", "--broadband", path("d65.exr"), "--mode", "broadband",
                                 "--illuminant", "D65", "--input-encoding", "linear", "-o",
                                 path("albedo.exr"), "--saturation", "1.5", "--lut", d65Lut});
    QCOMPARE(albedo["fitted"].toInt(), 24 * 16);

    // Bad inputs: a clear error naming the problem, exit 1, and no output file left behind.
    skin::Image small;
    small.width = small.height = 8;
    small.channels = 3;
    small.pixels.assign(8 * 8 * 3, 0.5f);
    skin::writeImage(path("small.png").toStdString(), small, skin::PixelFormat::UInt8);
    skin::Image black = pair.broadband;
    std::fill(black.pixels.begin(), black.pixels.end(), 0.0f);
    skin::writeImage(path("black.png").toStdString(), black, skin::PixelFormat::UInt8);
    QFile::copy(path("bb.exr"), path("cut.exr"));
    QFile cut(path("cut.exr"));
    QVERIFY(cut.resize(cut.size() / 2));
    QFile junk(path("junk.xyz"));
    QVERIFY(junk.open(QIODevice::WriteOnly));
    junk.write("not an image");
    junk.close();
    struct Bad {
      QStringList args;
      QString needle;
    };
    const QList<Bad> bad = {
        {{"fit", "--broadband", path("bb.exr"), "--blue-mix", path("small.png"), "--lut", lut},
         "8x8"},
        {{"fit", "--broadband", path("missing.exr"), "--blue-mix", path("mix.exr"), "--lut", lut},
         "missing.exr"},
        {{"fit", "--broadband", path("junk.xyz"), "--blue-mix", path("mix.exr"), "--lut", lut},
         "junk.xyz"},
        {{"fit", "--broadband", path("black.png"), "--mode", "broadband", "--input-encoding",
          "srgb", "--lut", lut},
         "no pixel can be fitted"},
        {{"fit", "--broadband", path("cut.exr"), "--blue-mix", path("mix.exr"), "--lut", lut},
         "cut.exr"},
        {{"fit", "--broadband", path("bb.exr"), "--mode", "broadband", "--illuminant", "D65",
          "--lut", lut},
         "D65"},
        {{"isolate", "--broadband", path("bb.exr"), "--blue-mix", path("small.png")}, "8x8"},
        {{"reconstruct", path("bb.exr"), "--illuminant", "D65"}, "not a skinstudio map bundle"},
    };
    for (const Bad& b : bad) {
      QStringList args = b.args;
      args << "-o" << path("out.exr") << "--json";
      const Run r = run(args);
      QVERIFY2(r.exitCode != 0, qPrintable(args.join(' ')));
      QVERIFY2(r.out.isEmpty(), r.out.constData());
      QVERIFY2(r.err.contains(b.needle.toUtf8()), r.err.constData());
      QVERIFY2(!QFile::exists(path("out.exr")), qPrintable(args.join(' ')));
    }
    QCOMPARE(QDir(dir.path()).entryList(QDir::Files | QDir::Hidden).filter(".tmp").size(), 0);
    // NaN pixels are an error naming the first one, or masked and counted on request.
    skin::Image nan = pair.broadband;
    nan.pixels[3 * 30] = NAN;
    skin::writeImage(path("nan.exr").toStdString(), nan);
    const Run nanRun =
        run({"fit", "--broadband", path("nan.exr"), "--blue-mix", path("mix.exr"), "--lut", lut,
             "--white-level", "0.7", "-o", path("nanmaps.exr"), "--json"});
    QCOMPARE(nanRun.exitCode, 1);
    QVERIFY2(nanRun.err.contains("NaN") && nanRun.err.contains("x 6, y 1"), nanRun.err.constData());
    QVERIFY(!QFile::exists(path("nanmaps.exr")));
    const auto withNan =
        runJson({"fit", "--broadband", path("nan.exr"), "--blue-mix", path("mix.exr"), "--lut", lut,
                 "--white-level", "0.7", "--mask-nonfinite", "-o", path("nanmaps.exr")});
    QCOMPARE(withNan["masked"].toObject()["non_finite"].toInt(), 1);
    // The input is never overwritten by an edit.
    const Run same =
        run({"edit", path("maps.exr"), "--tan", "1", "-o", path("maps.exr"), "--json"});
    QCOMPARE(same.exitCode, 1);
    QVERIFY2(same.err.contains("is an input of this command"), same.err.constData());
  }

  void anteraImportOnFiles() {
    QTemporaryDir dir;
    skin::MapBundle truth = skin::MapBundle::create(16, 16);
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      truth.channel("Cm")[p] = 0.01f + 0.001f * static_cast<float>(p % 16);
      truth.channel("betam")[p] = 0.5f;
      truth.channel("Ch")[p] = 0.02f + 0.004f * static_cast<float>(p / 16);
      truth.channel("Che")[p] = 0.2f;
      truth.channel("mask")[p] = 1;
    }
    const skin::SkinModel model;
    const skin::Image albedo =
        skin::encodeForDisplay(skin::reconstructAlbedo(model, truth, skin::loadIlluminant("D65")));
    skin::writeImage(dir.filePath("export_albedo.png").toStdString(), albedo,
                     skin::PixelFormat::UInt16);
    skin::Image pig = albedo, red = albedo;
    for (std::size_t p = 0; p < truth.pixelCount(); ++p)
      for (int c = 0; c < 3; ++c) {
        pig.pixels[p * 3 + static_cast<std::size_t>(c)] = truth.channel("Cm")[p] * 20;
        red.pixels[p * 3 + static_cast<std::size_t>(c)] = truth.channel("Ch")[p] * 10;
      }
    skin::writeImage(dir.filePath("export_pigmentation.png").toStdString(), pig,
                     skin::PixelFormat::UInt16);
    skin::writeImage(dir.filePath("export_redness.png").toStdString(), red,
                     skin::PixelFormat::UInt16);
    const QString lut = dir.filePath("d65.skinlut");
    QVERIFY(!runJson({"lut", "build", "--condition", "D65", "--bins", "48,10,48,4", "-o", lut})
                 .isEmpty());
    const auto r = runJson({"antera", "import", "--dir", dir.path(), "--region", "0,0,8,8", "--lut",
                            lut, "-o", dir.filePath("m.exr")});
    QVERIFY(r.contains("remap"));
    QCOMPARE(r["region"].toObject()["Cm"].toObject()["pixels"].toInt(), 64);
    QVERIFY(std::abs(r["remap"].toObject()["cm"].toObject()["scale"].toDouble() - 0.05) < 0.01);
    const auto only = runJson({"antera", "import", "--dir", dir.path(), "--mode", "albedo-only",
                               "--lut", lut, "-o", dir.filePath("a.exr")});
    QCOMPARE(only["fitted"].toInt(), 256);
    // βm and Che by an antera cascade trained on the same LUT; a sphere model is refused.
    const QString network = dir.filePath("antera.skinnn");
    const auto t = runJson({"nn", "train", "--input", "antera", "--lut", lut, "--samples", "600",
                            "--epochs", "10", "-o", network});
    QCOMPARE(t["targets"].toArray().size(), 2);
    const auto nn = runJson({"antera", "import", "--dir", dir.path(), "--lut", lut, "--model",
                             network, "-o", dir.filePath("n.exr")});
    QCOMPARE(nn["fitted"].toInt(), 256);
    const skin::MapBundle maps = skin::readMapBundle(dir.filePath("n.exr").toStdString());
    QVERIFY(maps.metadata.contains("network"));
    QCOMPARE(maps.metadata["network"]["file_sha256"].get<std::string>().size(), std::size_t(64));
    for (std::size_t p = 0; p < maps.pixelCount(); ++p)
      QVERIFY(maps.channel("betam")[p] >= 0 && maps.channel("betam")[p] <= 1 &&
              maps.channel("Che")[p] >= 0 && maps.channel("Che")[p] <= 0.6f);
    const Run wrongInput = run({"antera", "import", "--dir", dir.path(), "--lut", lut, "--model",
                                dir.filePath("none.skinnn"), "-o", dir.filePath("w.exr")});
    QCOMPARE(wrongInput.exitCode, 1);
    QVERIFY(wrongInput.err.contains("none.skinnn"));
    const Run missing = run(
        {"antera", "import", "--dir", dir.filePath("none"), "-o", dir.filePath("x.exr"), "--json"});
    QCOMPARE(missing.exitCode, 1);
  }

  void simulateThenFit() {
    QTemporaryDir dir;
    const QString out = dir.filePath("sim");
    const QJsonObject m = runJson({"simulate", "capture-pair", "--subject", "face", "--size",
                                   "48x40", "--effects", "noise,clipping", "-o", out});
    QCOMPARE(m["files"].toArray().size(), 4);  // broadband, blue-mix, chart, truth
    QCOMPARE(m["fit"].toObject()["input_encoding"].toString(), QString("linear"));
    const QJsonObject fit =
        runJson({"fit", "--broadband", out + "/broadband.exr", "--blue-mix", out + "/blue-mix.exr",
                 "--white-level", "0.8", "-o", dir.filePath("maps.exr")});
    QVERIFY(fit["fitted"].toInt() > 800);
    // Never into an existing folder; a bad option is a usage error; a bad scene names its key.
    const Run again = run({"simulate", "capture-pair", "-o", out});
    QCOMPARE(again.exitCode, 1);
    QVERIFY(again.err.contains("already exists"));
    const Run bad =
        run({"simulate", "capture-pair", "--effects", "bloom", "-o", dir.filePath("b")});
    QCOMPARE(bad.exitCode, 2);
    QVERIFY(bad.err.contains("'bloom'"));
    QFile scene(dir.filePath("scene.json"));
    QVERIFY(scene.open(QIODevice::WriteOnly));
    scene.write(R"({"subject": {"size": [32, 32]}, "camera": {"bit_depth": 40}})");
    scene.close();
    const Run badScene = run({"simulate", dir.filePath("scene.json"), "-o", dir.filePath("c")});
    QCOMPARE(badScene.exitCode, 1);
    QVERIFY2(badScene.err.contains("'camera.bit_depth' = 40"), badScene.err.constData());
    QVERIFY(!QFileInfo::exists(dir.filePath("c")));
  }

  void calibrationOnSimulatedCharts() {
    QTemporaryDir dir;
    // Response: a chart series with a known response and LED intensities, fitted back.
    const QString series = dir.filePath("series");
    const QJsonObject m = runJson({"simulate", "chart-series", "--intensities", "1,0.5", "--alpha",
                                   "Red=0.6", "--gamma", "0.5,0.5,0.5", "--effects",
                                   "response,noise", "--size", "240x160", "-o", series});
    QCOMPARE(m["shots"].toArray().size(), 12);
    const QString rig = dir.filePath("rig.json");
    const QJsonObject resp = runJson({"calibrate", "response", "--shots", series, "-o", rig});
    for (const auto& g : resp["gamma"].toArray()) QVERIFY(std::abs(num(g) - 0.5) < 0.01);
    QVERIFY(std::abs(num(resp["alpha"].toObject()["Red"]) - 0.6) < 0.015);
    QFile rigFile(rig);
    QVERIFY(rigFile.open(QIODevice::ReadOnly));
    const QJsonObject profile = QJsonDocument::fromJson(rigFile.readAll()).object();
    rigFile.close();
    const QJsonObject record = profile["provenance"].toArray()[0].toObject();
    QCOMPARE(record["kind"].toString(), QString("response"));
    QCOMPARE(record["inputs"].toArray().size(), 13);  // the manifest and 12 shots
    QCOMPARE(record["inputs"].toArray()[0].toObject()["sha256"].toString().size(), 64);

    // Metamer into the same profile: weights, ΔE00 report, subsets, a second provenance record.
    const QJsonObject met =
        runJson({"calibrate", "metamer", "--rig", rig, "--starts", "3", "-o", rig});
    QVERIFY(num(met["delta_e00"].toObject()["mean"]) < 2);
    for (const auto& w : met["weights"].toObject()) QVERIFY(num(w) >= 0);
    QCOMPARE(met["ranking"].toArray().size(), 4);
    QVERIFY(rigFile.open(QIODevice::ReadOnly));
    QCOMPARE(QJsonDocument::fromJson(rigFile.readAll()).object()["provenance"].toArray().size(), 2);
    rigFile.close();

    // Chart detection on the capture simulator's chart shot, then illuminant recovery from it,
    // from the image and from the CSV, scored against the rig's broadband light.
    const QString sim = dir.filePath("sim");
    runJson({"simulate", "capture-pair", "--size", "480x320", "--rig", rig, "-o", sim});
    const QJsonObject chart =
        runJson({"chart", "detect", sim + "/chart.exr", "-o", dir.filePath("patches.csv")});
    QCOMPARE(chart["patches"].toArray().size(), 24);
    QCOMPARE(chart["method"].toString(), QString("mcc"));
    QVERIFY(!chart["patches"].toArray()[18].toObject()["saturated"].toBool());
    for (const QString& source : {sim + "/chart.exr", dir.filePath("patches.csv")}) {
      const QJsonObject ill =
          runJson({"calibrate", "illuminant", "--chart", source, "--rig", rig, "--camera", "rig",
                   "--gamma", "1,1,1", "--truth", "broadband", "-o", dir.filePath("spd.csv"),
                   "--write-rig", dir.filePath("antera.json")});
      QVERIFY2(num(ill["score"].toObject()["xy_error"]) < 0.01, qPrintable(source));
      QVERIFY(QFileInfo::exists(dir.filePath("spd.csv")));
    }
    const QJsonObject spd = runJson({"spectrum", "info", dir.filePath("spd.csv")});
    QVERIFY(!spd.isEmpty());

    // Errors: no chart in the image; bad corners; an unknown method.
    const Run noChart = run({"chart", "detect", sim + "/truth.exr"});
    QCOMPARE(noChart.exitCode, 1);
    QVERIFY2(noChart.err.contains("truth.exr"), noChart.err.constData());
    const Run badCorners = run({"chart", "detect", sim + "/chart.exr", "--corners", "1,2,3"});
    QCOMPARE(badCorners.exitCode, 2);
    QVERIFY(badCorners.err.contains("--corners"));
    const Run badMethod = run({"calibrate", "illuminant", "--chart", dir.filePath("patches.csv"),
                               "--method", "pso", "-o", dir.filePath("x.csv")});
    QCOMPARE(badMethod.exitCode, 2);
    QVERIFY(!QFileInfo::exists(dir.filePath("x.csv")));
  }

  void neuralCascade() {
    QTemporaryDir dir;
    const QString lut = dir.filePath("small.skinlut"), model = dir.filePath("m.skinnn");
    runJson({"lut", "build", "--condition", "led-sphere", "--bins", "16,4,16,3", "-o", lut});
    const QJsonObject t = runJson({"nn", "train", "--lut", lut, "--samples", "400", "--epochs", "5",
                                   "--seed", "3", "-o", model});
    QCOMPARE(t["networks"].toArray().size(), 5);  // four parameters and the albedo network
    QCOMPARE(t["input"].toString(), QString("broadband+blue"));
    QCOMPARE(t["sha256"].toString().size(), 64);
    const QJsonObject info = runJson({"nn", "info", model});
    QCOMPARE(info["targets"].toArray().size(), 4);
    QCOMPARE(info["sha256"], t["sha256"]);
    // Fit with it, through the same pipeline as the LUT search.
    const QString sim = dir.filePath("sim");
    runJson({"simulate", "capture-pair", "--size", "32x24", "-o", sim});
    const QJsonObject fit =
        runJson({"fit", "--broadband", sim + "/broadband.exr", "--blue-mix", sim + "/blue-mix.exr",
                 "--white-level", "0.8", "--lut", lut, "--method", "nn", "--model", model, "-o",
                 dir.filePath("maps.exr")});
    QVERIFY(fit["fitted"].toInt() > 200);  // the face, not the background
    QCOMPARE(fit["method"].toString(), QString("nn"));
    // Usage and file errors.
    const Run noModel = run({"fit", "--broadband", sim + "/broadband.exr", "--blue-mix",
                             sim + "/blue-mix.exr", "--method", "nn", "-o", dir.filePath("x.exr")});
    QCOMPARE(noModel.exitCode, 2);
    QVERIFY(noModel.err.contains("--model"));
    const Run wrongMode =
        run({"fit", "--broadband", sim + "/broadband.exr", "--mode", "broadband", "--lut", lut,
             "--method", "nn", "--model", model, "-o", dir.filePath("y.exr")});
    QCOMPARE(wrongMode.exitCode, 1);
    QVERIFY2(wrongMode.err.contains("broadband+blue"), wrongMode.err.constData());
    QFile f(dir.filePath("bad.skinnn"));
    QVERIFY(f.open(QIODevice::WriteOnly));
    f.write(R"({"format": "skinstudio-nn-model", "version": 1, "input": "broadband"})");
    f.close();
    const Run bad = run({"nn", "info", dir.filePath("bad.skinnn")});
    QCOMPARE(bad.exitCode, 1);
    QVERIFY2(bad.err.contains("bad.skinnn"), bad.err.constData());
    QVERIFY(!QFileInfo::exists(dir.filePath("x.exr")) && !QFileInfo::exists(dir.filePath("y.exr")));
  }

  void benchQuick() {
    const auto o = runJson({"bench", "--quick", "--filter", "color"});
    const QJsonArray cases = o["cases"].toArray();
    QCOMPARE(cases.size(), 10);  // (1, 5, 10 nm linear; 5, 10 nm box) x (one spectrum, batch)
    for (const auto& c : cases) {
      const QJsonObject obj = c.toObject();
      QCOMPARE(obj["name"].toString(), QString("color.spectrum-to-lab"));
      QVERIFY(obj["seconds"].toDouble() > 0);
      QVERIFY(obj["accuracy"].toObject().contains("delta_e00_max"));
      QVERIFY(obj["params"].toObject().contains("step_nm"));
      if (obj["params"].toObject()["step_nm"].toDouble() == 1.0)
        QCOMPARE(obj["accuracy"].toObject()["delta_e00_max"].toDouble(), 0.0);
      else
        QVERIFY(obj["accuracy"].toObject()["delta_e00_max"].toDouble() > 0);
    }
    // The machine the figures were measured on, and its speed on the two reference workloads.
    const QJsonObject machine = o["machine"].toObject();
    QVERIFY(!machine["cpu"].toString().isEmpty());
    QVERIFY(machine["threads"].toInt() >= 1);
    QVERIFY(machine["lab_ns_per_call"].toDouble() > 0);
    QVERIFY(machine["memory_latency_ns"].toDouble() > 0);
    const Run text = run({"bench", "--quick", "--filter", "color.spectrum-to-lab"});
    QCOMPARE(text.exitCode, 0);
    QVERIFY2(text.out.startsWith("machine  cpu="), text.out.constData());
  }

  // The fit family's numbers go through the number parser: a bad one is a usage error (exit 2)
  // naming the option, before any file is read.
  void fitFamilyNumbersAreUsageErrors() {
    QTemporaryDir dir;
    const QString out = dir.filePath("x.exr");
    const QStringList antera = {"antera", "import",    "--albedo", "a.png", "--pigmentation",
                                "p.png",  "--redness", "r.png",    "-o",    out};
    const std::pair<QStringList, const char*> cases[] = {
        {antera + QStringList{"--pigmentation-range", "0,x"}, "--pigmentation-range"},
        {antera + QStringList{"--redness-range", "1"}, "--redness-range"},
        {antera + QStringList{"--region", "1,2,3"}, "--region"},
        {antera + QStringList{"--region", "0,0,1.5,2"}, "--region"},
        {antera + QStringList{"--pitch", "fine"}, "--pitch"},
        {{"fit", "--broadband", "b.exr", "--mode", "broadband", "--white-level", "1x", "-o", out},
         "--white-level"},
        {{"fit", "--broadband", "b.exr", "--mode", "broadband", "--blue-weight", "nan", "-o", out},
         "--blue-weight"},
        {{"edit", "maps.exr", "--tan", "0.5.1", "-o", out}, "--tan"},
    };
    for (const auto& [args, option] : cases) {
      const Run r = run(args);
      QVERIFY2(r.exitCode == 2, qPrintable(args.join(' ') + ": " + r.err));
      QVERIFY2(r.err.contains(option), qPrintable(args.join(' ') + ": " + r.err));
    }
    QVERIFY(!QFileInfo::exists(out));
  }
};

QTEST_GUILESS_MAIN(CliTest)
#include "test_cli.moc"

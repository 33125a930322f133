// Spectra to colour: the D65 white, the ColorChecker against X-Rite, CCT/Duv, the camera model.
#include <QtTest>
#include <cmath>
#include <random>

#include "core/color/camera.h"
#include "core/color/cct.h"
#include "core/color/colorimetry.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"
#include "tests/test_support.h"

using namespace skin;

namespace {

Spectrum constantSpectrum(const WavelengthGrid& g, double v) {
  return {"constant", g, std::vector<double>(g.size(), v)};
}

}  // namespace

class ColorimetryTest : public QObject {
  Q_OBJECT
 private slots:
  void d65WhiteOnTheWorkingGrid() {
    // Variant: CIE 1931 2°, CIE D65 (colord/CIE 015 table), rectangle sum 380-780 nm at 5 nm,
    // scaled to Y = 100; o6 is the same sum computed independently with colour-science's tables.
    const WavelengthGrid g;
    const Colorimeter c(loadObserver("2", g), loadIlluminant("D65", g));
    const Vec3 w = c.white();
    const Vec3 cie(95.04, 100.0, 108.88);
    for (int i = 0; i < 3; ++i)
      QVERIFY2(std::abs(w[i] - cie[i]) / cie[i] < 1e-4, qPrintable(QString::number(w[i], 'f', 6)));
    const Vec3 o6(95.042967, 100.0, 108.880055);
    for (int i = 0; i < 3; ++i) QVERIFY(std::abs(w[i] - o6[i]) < 2e-5);
    // The perfect reflector is the white.
    const std::vector<double> ones(g.size(), 1.0);
    QVERIFY((c.xyz(ones) - w).norm() < 1e-12);
  }

  void tenDegreeObserverWhite() {
    const WavelengthGrid g;
    const Colorimeter c(loadObserver("10", g), loadIlluminant("D65", g));
    QVERIFY(std::abs(c.white()[0] - 94.81) < 0.05);
    QVERIFY(std::abs(c.white()[2] - 107.32) < 0.05);
  }

  void colorCheckerAgainstXrite() {
    const WavelengthGrid g;
    const Colorimeter c(loadObserver("2", g), loadIlluminant("D50", g));
    const auto patches = resampleAll(loadBuiltin("colorchecker-ohta"), g);
    const auto reference = colorCheckerXriteLabD50(false);
    QCOMPARE(patches.size(), reference.size());
    double maxDe = 0, sum = 0;
    QString worst;
    for (std::size_t p = 0; p < patches.size(); ++p) {
      const Vec3 lab = xyzToLab(c.xyz(patches[p].values), c.white());
      const Vec3 ref(reference[p].lab[0], reference[p].lab[1], reference[p].lab[2]);
      const double de = deltaE2000(lab, ref);
      sum += de;
      if (de > maxDe) {
        maxDe = de;
        worst = QString::fromStdString(reference[p].name);
      }
    }
    const double mean = sum / static_cast<double>(patches.size());
    qInfo(
        "ColorChecker (Ohta) under D50 vs X-Rite pre-2014 Lab: mean dE00 %.3f, max dE00 %.3f (%s)",
        mean, maxDe, qPrintable(worst));
    QVERIFY2(mean <= 1.5, qPrintable(QString("mean dE00 %1").arg(mean)));
    QVERIFY2(maxDe <= 4.0, qPrintable(QString("max dE00 %1").arg(maxDe)));
    // Patch 2 (light skin) in daylight: the well-known (66, 14, 18).
    const Colorimeter d65(loadObserver("2", g), loadIlluminant("D65", g));
    const Vec3 lab = xyzToLab(d65.xyz(patches[1].values), d65.white());
    QVERIFY(std::abs(lab[0] - 66) < 1 && std::abs(lab[1] - 14) < 1.5 &&
            std::abs(lab[2] - 18) < 1.5);
  }

  void cctOfCieIlluminants_data() {
    QTest::addColumn<QString>("name");
    QTest::addColumn<double>("cct");
    QTest::addColumn<double>("tolerance");
    // The CCTs CIE 015:2018 tabulates (5 nm sums, Planckian search in CIE 1960 uv).
    QTest::newRow("D65") << "D65" << 6504.0 << 2.0;
    QTest::newRow("A") << "A" << 2856.0 << 2.0;
    QTest::newRow("LED-B1") << "LED-B1" << 2733.0 << 2.0;
    QTest::newRow("LED-B2") << "LED-B2" << 2998.0 << 2.0;
    QTest::newRow("LED-B3") << "LED-B3" << 4103.0 << 2.0;
    QTest::newRow("LED-B4") << "LED-B4" << 5109.0 << 2.0;
    QTest::newRow("LED-B5") << "LED-B5" << 6599.0 << 2.0;
    QTest::newRow("LED-BH1") << "LED-BH1" << 2851.0 << 2.0;
    QTest::newRow("LED-RGB1") << "LED-RGB1" << 2840.0 << 2.0;
    QTest::newRow("LED-V1") << "LED-V1" << 2724.0 << 2.0;
    QTest::newRow("LED-V2") << "LED-V2" << 4070.0 << 2.0;
  }
  void cctOfCieIlluminants() {
    QFETCH(QString, name);
    QFETCH(double, cct);
    QFETCH(double, tolerance);
    const WavelengthGrid g;
    const CctResult r = cctOfEmitter(loadIlluminant(name.toStdString(), g), loadObserver("2", g));
    QVERIFY2(std::abs(r.cctKelvin - cct) <= tolerance, qPrintable(QString::number(r.cctKelvin)));
    if (name == "D65") QVERIFY(std::abs(r.duv - 0.0032) < 2e-4);
    if (name == "LED-RGB1") QVERIFY(std::abs(r.duv - 0.0043) < 3e-4);
  }

  void cctOfPlanckianEmitters() {
    const WavelengthGrid g;
    const Observer obs = loadObserver("2", g);
    for (double t : {1500.0, 2700.0, 5000.0, 10000.0, 25000.0}) {
      Spectrum s{"planck", g, {}};
      for (std::size_t i = 0; i < g.size(); ++i) s.values.push_back(planckRadiance(g.at(i), t));
      const CctResult r = cctOfEmitter(s, obs);
      QVERIFY2(std::abs(r.cctKelvin - t) / t < 1e-4, qPrintable(QString::number(r.cctKelvin)));
      QVERIFY(std::abs(r.duv) < 1e-6);
    }
    QVERIFY(skin::test::throws([&] { cctOfEmitter(constantSpectrum(g, 0.0), obs); }));
  }

  void colorimeterRejectsBadInput() {
    const WavelengthGrid g;
    const Observer obs = loadObserver("2", g);
    QVERIFY(skin::test::throws([&] { Colorimeter(obs, constantSpectrum(g, 0.0)); }));
    QVERIFY(skin::test::throws([&] { Colorimeter(obs, constantSpectrum({380, 780, 10}, 1.0)); }));
    QVERIFY(skin::test::throws([&] { Colorimeter(obs, constantSpectrum(g, 1.0), 0.0); }));
    QVERIFY(skin::test::throws([&] { Colorimeter(obs, constantSpectrum(g, 1.0), NAN); }));
    const Colorimeter c(obs, constantSpectrum(g, 1.0));
    QVERIFY(skin::test::throws([&] { c.xyz(std::vector<double>(10, 0.5)); }));
    // Zero reflectance is black; negative reflectance is allowed (finite, documented).
    QVERIFY(c.xyz(std::vector<double>(g.size(), 0.0)).norm() == 0.0);
    QVERIFY(std::isfinite(c.xyz(std::vector<double>(g.size(), -0.1))[1]));
    QVERIFY(skin::test::throws([] { parseWhite("1,2", loadObserver("2")); }));
    QVERIFY(skin::test::throws([] { parseWhite("1,-2,3", loadObserver("2")); }));
    QVERIFY((parseWhite("95,100,108", loadObserver("2")) - Vec3(95, 100, 108)).norm() == 0);
  }

  void cameraModel() {
    const WavelengthGrid g;
    CameraModel cam = CameraModel::load("canon-eos-200d", g);
    const Spectrum d65 = loadIlluminant("D65", g);
    const std::vector<double> white(g.size(), 1.0), grey(g.size(), 0.18);
    CameraSensor linear(cam, d65);
    QVERIFY(std::abs(linear.linearRgb(white)[1] - 1.0) < 1e-12);  // normalised green
    QVERIFY((linear.linearRgb(grey) - 0.18 * linear.linearRgb(white)).norm() < 1e-12);
    cam.exposure = 0.5;
    cam.gamma = Vec3(1.0, 2.2, 0.5);
    cam.whiteBalance = Vec3(2.0, 1.0, 1.5);
    CameraSensor s(cam, d65);
    const Vec3 lin = s.linearRgb(grey);
    const Vec3 base = linear.linearRgb(grey);
    QVERIFY(std::abs(lin[0] - 0.5 * 2.0 * base[0]) < 1e-12);
    QVERIFY(std::abs(s.rgb(grey)[1] - std::pow(0.5 * base[1], 2.2)) < 1e-12);
    QVERIFY(std::abs(s.rgb(grey)[2] - std::pow(0.5 * 1.5 * base[2], 0.5)) < 1e-12);
    // A sensor records no negative light.
    QCOMPARE(s.rgb(std::vector<double>(g.size(), -1.0)), Vec3(0, 0, 0));
    cam.exposure = 0;
    QVERIFY(skin::test::throws([&] { CameraSensor(cam, d65); }));
    cam.exposure = 1;
    cam.gamma = Vec3(1, NAN, 1);
    QVERIFY(skin::test::throws([&] { CameraSensor(cam, d65); }));
    QVERIFY(skin::test::throws([] { CameraModel::load("D65"); }));  // one column is not a camera
  }

  void cameraMatrixFit() {
    // Exact recovery on noiseless synthetic data.
    Mat3 truth;
    truth << 0.6, 0.3, 0.1, 0.25, 0.7, 0.05, 0.02, 0.1, 0.95;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<Vec3> rgb, xyz;
    for (int i = 0; i < 24; ++i) {
      rgb.emplace_back(u(rng), u(rng), u(rng));
      xyz.push_back(truth * rgb.back());
    }
    QVERIFY((fitRgbToXyzMatrix(rgb, xyz) - truth).norm() < 1e-12);
    // A real camera on the chart: the fit is good to a few ΔE.
    const WavelengthGrid g;
    const Spectrum d65 = loadIlluminant("D65", g);
    const CameraSensor sensor(CameraModel::load("canon-eos-200d", g), d65);
    const Colorimeter c(loadObserver("2", g), d65);
    rgb.clear();
    xyz.clear();
    for (const auto& p : resampleAll(loadBuiltin("colorchecker-ohta"), g)) {
      rgb.push_back(sensor.linearRgb(p.values));
      xyz.push_back(c.xyz(p.values));
    }
    const Mat3 m = fitRgbToXyzMatrix(rgb, xyz);
    double meanDe = 0;
    for (std::size_t i = 0; i < rgb.size(); ++i)
      meanDe += deltaE2000(xyzToLab(m * rgb[i], c.white()), xyzToLab(xyz[i], c.white())) / 24.0;
    qInfo("Canon EOS 200D camera-RGB->XYZ matrix on the chart: mean dE00 %.3f", meanDe);
    QVERIFY(meanDe < 3.0);
    // Degenerate inputs.
    QVERIFY(skin::test::throws(
        [&] { fitRgbToXyzMatrix(std::span(rgb).first(2), std::span(xyz).first(2)); }));
    std::vector<Vec3> flat(5, Vec3(1, 1, 1));
    QVERIFY(skin::test::throws([&] { fitRgbToXyzMatrix(flat, flat); }));
    QVERIFY(skin::test::throws(
        [&] { fitRgbToXyzMatrix(std::span(rgb).first(5), std::span(xyz).first(4)); }));
  }
};

QTEST_APPLESS_MAIN(ColorimetryTest)
#include "test_colorimetry.moc"

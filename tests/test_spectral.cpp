// Spectral tables: resampling, outside-range policy, CSV and CGATS readers, the builtin registry.
#include <QtTest>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/spectral/registry.h"
#include "core/spectral/spectrum.h"
#include "core/spectral/table_io.h"
#include "core/util/error.h"
#include "core/util/sha256.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;

namespace {

SpectralTable table(std::vector<double> wl, std::vector<double> v, OutsideRange o) {
  SpectralTable t;
  t.source = "test";
  t.wavelengths = std::move(wl);
  t.columns = {"v"};
  t.values = {std::move(v)};
  t.outside = o;
  t.validate();
  return t;
}

std::string writeTemp(const QTemporaryDir& dir, const char* name, const std::string& text) {
  const std::string path = dir.filePath(name).toStdString();
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

}  // namespace

class SpectralTest : public QObject {
  Q_OBJECT
 private slots:
  void gridParsingAndValidation() {
    const WavelengthGrid g = WavelengthGrid::parse("380:780:5");
    QCOMPARE(g.size(), std::size_t(81));
    QCOMPARE(g.at(80), 780.0);
    QCOMPARE(WavelengthGrid::parse("400:700:10").size(), std::size_t(31));
    QVERIFY(errorOf([] { WavelengthGrid::parse("380:780"); }).contains("380:780"));
    QVERIFY(errorOf([] { WavelengthGrid::parse("380:780:x"); }).contains("'x'"));
    QVERIFY(!errorOf([] { WavelengthGrid::parse("380:780:0"); }).isEmpty());
    QVERIFY(!errorOf([] { WavelengthGrid::parse("780:380:5"); }).isEmpty());
    QVERIFY(errorOf([] { WavelengthGrid::parse("380:781:5"); }).contains("whole number"));
    QVERIFY(!errorOf([] { WavelengthGrid::parse("nan:780:5"); }).isEmpty());
  }

  void linearInterpolationIsExactForPiecewiseLinear() {
    const auto t = table({400, 500, 600}, {0, 1, 0}, OutsideRange::Error);
    const auto s = resampleColumn(t, 0, {400, 600, 10}, ResampleMethod::Linear);
    for (std::size_t i = 0; i < s.values.size(); ++i) {
      const double x = s.grid.at(i);
      QVERIFY(std::abs(s.values[i] - (x <= 500 ? (x - 400) / 100 : (600 - x) / 100)) < 1e-14);
    }
  }

  void boxAveragingOfFineData() {
    // A 1 nm sine box-averaged to 10 nm equals the exact mean of the linear interpolant.
    std::vector<double> wl, v;
    for (int x = 370; x <= 790; ++x) {
      wl.push_back(x);
      v.push_back(std::sin(x / 17.0));
    }
    const auto t = table(wl, v, OutsideRange::Error);
    const auto box = resampleColumn(t, 0, {380, 780, 10}, ResampleMethod::Box);
    for (std::size_t i = 0; i < box.values.size(); ++i) {
      const double c = box.grid.at(i);
      // Trapezoid mean over [c-5, c+5] of the 1 nm samples.
      double sum = 0;
      for (int k = -5; k < 5; ++k) {
        const double a = c + k, b = c + k + 1;
        sum += 0.5 * (std::sin(a / 17.0) + std::sin(b / 17.0));
      }
      QVERIFY2(std::abs(box.values[i] - sum / 10) < 1e-12, qPrintable(QString::number(c)));
    }
    // Box keeps constants and linear functions (bins fully inside the table).
    const auto lin = table({300, 900}, {1, 7}, OutsideRange::Error);
    const auto lb = resampleColumn(lin, 0, {380, 780, 20}, ResampleMethod::Box);
    for (std::size_t i = 0; i < lb.values.size(); ++i)
      QVERIFY(std::abs(lb.values[i] - (1 + 6 * (lb.grid.at(i) - 300) / 600)) < 1e-12);
  }

  void autoChoosesBoxOnlyForFinerTables() {
    const auto hb = loadBuiltin("hb-oxy");  // 2 nm
    const auto autoS = resampleColumn(hb, 0, {380, 780, 5});
    const auto boxS = resampleColumn(hb, 0, {380, 780, 5}, ResampleMethod::Box);
    QVERIFY(autoS.values == boxS.values);
    const auto d65 = loadBuiltin("D65");  // 5 nm on a 5 nm grid: plain sampling
    const auto s = resampleColumn(d65, 0, {380, 780, 5});
    for (std::size_t i = 0; i < s.values.size(); ++i) QCOMPARE(s.values[i], d65.values[0][i]);
  }

  void irregularTablesResample() {
    const auto eu = loadBuiltin("eumelanin");
    QVERIFY(!eu.isRegular());
    const auto s = resampleColumn(eu, 0, {380, 780, 5});
    for (std::size_t i = 1; i < s.values.size(); ++i)
      QVERIFY(s.values[i] > 0 && std::isfinite(s.values[i]));
    QVERIFY(s.values.front() > s.values.back());  // eumelanin falls with wavelength
  }

  void outsideRangePolicyIsExplicit() {
    const WavelengthGrid wide{360, 830, 5};
    const auto zero = table({400, 700}, {2, 4}, OutsideRange::Zero);
    const auto z = resampleColumn(zero, 0, wide, ResampleMethod::Linear);
    QCOMPARE(z.values.front(), 0.0);
    QCOMPARE(z.values.back(), 0.0);
    const auto clamp = table({400, 700}, {2, 4}, OutsideRange::Clamp);
    const auto c = resampleColumn(clamp, 0, wide, ResampleMethod::Linear);
    QCOMPARE(c.values.front(), 2.0);
    QCOMPARE(c.values.back(), 4.0);
    const auto err = table({400, 700}, {2, 4}, OutsideRange::Error);
    const QString msg = errorOf([&] { resampleColumn(err, 0, wide, ResampleMethod::Linear); });
    QVERIFY2(msg.contains("400-700") && msg.contains("360"), qPrintable(msg));
    QVERIFY(!errorOf([&] { resampleColumn(err, 0, wide, ResampleMethod::Box); }).isEmpty());
    QCOMPARE(parseOutsideRange("clamp"), OutsideRange::Clamp);
    QVERIFY(!errorOf([] { parseOutsideRange("extrapolate"); }).isEmpty());
  }

  void csvReader() {
    const auto t = parseCsvTable("wavelength_nm,a,b\n400,0.1,1\n410,0.2,2\r\n420,0.3,3\n", "x.csv");
    QCOMPARE(t.rows(), std::size_t(3));
    QCOMPARE(t.columns.size(), std::size_t(2));
    QCOMPARE(t.values[1][2], 3.0);
    double step = 0;
    QVERIFY(t.isRegular(&step));
    QCOMPARE(step, 10.0);
  }

  void csvErrorsNameFileAndLine_data() {
    QTest::addColumn<QString>("text");
    QTest::addColumn<QString>("expected");
    QTest::newRow("not a number") << "wavelength_nm,a\n400,0.1\n410,abc\n"
                                  << "bad.csv:3";
    QTest::newRow("field count") << "wavelength_nm,a\n400,0.1,5\n410,1\n"
                                 << "bad.csv:2";
    QTest::newRow("decreasing") << "wavelength_nm,a\n410,0.1\n400,1\n"
                                << "bad.csv:3";
    QTest::newRow("duplicate") << "wavelength_nm,a\n400,0.1\n400,1\n"
                               << "bad.csv:3";
    QTest::newRow("nan") << "wavelength_nm,a\n400,nan\n410,1\n"
                         << "bad.csv:2";
    QTest::newRow("inf") << "wavelength_nm,a\n400,1\n410,inf\n"
                         << "bad.csv:3";
    QTest::newRow("negative wavelength") << "wavelength_nm,a\n-400,1\n410,1\n"
                                         << "bad.csv:2";
    QTest::newRow("no header") << "400,1\n410,1\n"
                               << "bad.csv:1";
    QTest::newRow("empty") << ""
                           << "empty table";
    QTest::newRow("header only") << "wavelength_nm,a\n"
                                 << "at least two rows";
    QTest::newRow("single row") << "wavelength_nm,a\n400,1\n"
                                << "at least two rows";
    QTest::newRow("empty column name") << "wavelength_nm,\n400,1\n410,1\n"
                                       << "bad.csv:1";
  }
  void csvErrorsNameFileAndLine() {
    QFETCH(QString, text);
    QFETCH(QString, expected);
    const QString msg = errorOf([&] { parseCsvTable(text.toStdString(), "bad.csv"); });
    QVERIFY2(msg.contains(expected), qPrintable("message: '" + msg + "'"));
  }

  void fileErrors() {
    QTemporaryDir dir;
    QVERIFY(errorOf([] { readSpectralFile("/nonexistent/x.csv"); }).contains("/nonexistent/x.csv"));
    QVERIFY(errorOf([&] { readSpectralFile(dir.path().toStdString()); }).contains("directory"));
    const std::string bad = writeTemp(dir, "bad.csv", "wavelength_nm,a\n400,1\n410,x\n");
    const QString msg = errorOf([&] { loadSpectral(bad); });
    QVERIFY2(msg.contains(QString::fromStdString(bad) + ":3"), qPrintable(msg));
  }

  void cgatsMatchesShippedTables() {
    // colord's CGATS files (installed by scripts/install-deps.sh) carry the same CIE numbers.
    const std::string cmfPath = "/usr/share/colord/cmf/CIE1931-2deg-XYZ.cmf";
    QVERIFY2(std::filesystem::exists(cmfPath),
             "colord-data is not installed (scripts/install-deps.sh)");
    const auto cmf = readSpectralFile(cmfPath);
    const auto ours = loadBuiltin("cie1931-2");
    QCOMPARE(cmf.columns, ours.columns);
    QVERIFY(cmf.wavelengths == ours.wavelengths);
    for (std::size_t c = 0; c < 3; ++c) QVERIFY(cmf.values[c] == ours.values[c]);

    const auto d65 = readSpectralFile("/usr/share/colord/illuminant/CIE-D65.sp");
    const auto ourD65 = loadBuiltin("D65");
    const auto onGrid = resampleColumn(d65, 0, {380, 780, 5}, ResampleMethod::Linear);
    for (std::size_t i = 0; i < onGrid.values.size(); ++i)
      QVERIFY(std::abs(onGrid.values[i] - ourD65.values[0][i]) < 1e-9);
  }

  void cgatsArgyllStyle() {
    const std::string text =
        "SPECT\n\nDESCRIPTOR \"Argyll spectral\"\nORIGINATOR \"spotread\"\n"
        "KEYWORD \"SPECTRAL_BANDS\"\nSPECTRAL_BANDS \"3\"\nKEYWORD \"SPECTRAL_START_NM\"\n"
        "SPECTRAL_START_NM \"400.0\"\nSPECTRAL_END_NM \"420.0\"\nSPECTRAL_NORM \"100.0\"\n"
        "NUMBER_OF_FIELDS 4\nBEGIN_DATA_FORMAT\nSAMPLE_ID SPEC_400 SPEC_410 SPEC_420\n"
        "END_DATA_FORMAT\n\nNUMBER_OF_SETS 2\nBEGIN_DATA\n\"patch one\" 10 20 30\n"
        "p2 40 50 60\nEND_DATA\n";
    const auto t = parseCgatsTable(text, "a.sp");
    QCOMPARE(t.columns, (std::vector<std::string>{"patch one", "p2"}));
    QVERIFY(t.wavelengths == (std::vector<double>{400, 410, 420}));
    QCOMPARE(t.values[1][2], 0.6);  // SPECTRAL_NORM 100
    QVERIFY(errorOf([&] {
              parseCgatsTable(text.substr(0, text.find("END_DATA\n", text.find("p2"))), "a.sp");
            }).contains("END_DATA"));
    std::string wrongCount = text;
    wrongCount.replace(wrongCount.find("p2 40 50 60"), 11, "p2 40 50");
    QVERIFY(errorOf([&] { parseCgatsTable(wrongCount, "a.sp"); }).contains("a.sp:19"));
    QVERIFY(errorOf([] {
              parseCgatsTable("SPECT\nBEGIN_DATA\n1 2\nEND_DATA\n", "b.sp");
            }).contains("b.sp:2"));
  }

  void registryHasTheNamedTables() {
    const char* names[] = {"cie1931-2",
                           "cie1964-10",
                           "D65",
                           "D50",
                           "A",
                           "F1",
                           "F2",
                           "F3",
                           "F4",
                           "F5",
                           "F6",
                           "F7",
                           "F8",
                           "F9",
                           "F10",
                           "F11",
                           "F12",
                           "LED-B1",
                           "LED-B2",
                           "LED-B3",
                           "LED-B4",
                           "LED-B5",
                           "LED-BH1",
                           "LED-RGB1",
                           "LED-V1",
                           "LED-V2",
                           "colorchecker-ohta",
                           "canon-eos-200d",
                           "canon-eos-200d-ii",
                           "canon-eos-600d",
                           "canon-eos-5d-mark-ii",
                           "hb-oxy",
                           "hb-deoxy",
                           "eumelanin",
                           "pheomelanin",
                           "cie-daylight-basis"};
    for (const char* n : names) {
      const auto t = loadBuiltin(n);
      QVERIFY2(t.rows() >= 2, n);
      QVERIFY2(!findBuiltin(n)->attribution.empty(), n);
    }
    QCOMPARE(loadBuiltin("colorchecker-ohta").columns.size(), std::size_t(24));
    QCOMPARE(loadBuiltin("canon-eos-200d").columns, (std::vector<std::string>{"R", "G", "B"}));
    const auto one = loadSpectral("colorchecker-ohta:light_skin");
    QCOMPARE(one.table.columns.size(), std::size_t(1));
    QCOMPARE(one.table.values[0][40], 0.358);  // 580 nm, Ohta
    QVERIFY(errorOf([] { loadSpectral("colorchecker-ohta:nope"); }).contains("light_skin"));
    QVERIFY(errorOf([] { loadSpectral("D66"); }).contains("D66"));
    QVERIFY(!errorOf([] { loadSpectral(""); }).isEmpty());
  }

  void userFilesAndHashes() {
    QTemporaryDir dir;
    const std::string csv = "wavelength_nm,r\n380,0.5\n780,0.5\n";
    const std::string path = writeTemp(dir, "flat.csv", csv);
    const auto loaded = loadSpectral(path, OutsideRange::Clamp);
    QCOMPARE(loaded.table.outside, OutsideRange::Clamp);
    QCOMPARE(loaded.sha256, sha256Hex(csv));
    QCOMPARE(loadSpectral(path + ":r").table.columns.size(), std::size_t(1));
    QCOMPARE(sha256Hex(""),
             std::string("e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"));
    QCOMPARE(sha256Hex("abc"),
             std::string("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"));
    std::string million(1000000, 'a');
    QCOMPARE(sha256Hex(million),
             std::string("cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"));
  }

  void everyShippedTableIsInNotice() {
    std::ifstream in(std::string(SKIN_SOURCE_DIR) + "/NOTICE");
    QVERIFY(in.good());
    const std::string notice((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
    for (const auto& f :
         std::filesystem::directory_iterator(std::string(SKIN_SOURCE_DIR) + "/resources/spectra")) {
      const std::string name = f.path().filename().string();
      QVERIFY2(notice.find(name) != std::string::npos,
               qPrintable(QString::fromStdString(name) + " has no NOTICE entry"));
    }
  }
};

QTEST_APPLESS_MAIN(SpectralTest)
#include "test_spectral.moc"

// The desktop application, driven as a user would (offscreen): the demo, a fit, the maps in
// Inspect with the probe and region statistics, Compare under another light, cancelling, and
// that no job runs on the UI thread while the event loop keeps turning.
#include <QDir>
#include <QImage>
#include <QJsonDocument>
#include <QJsonObject>
#include <QProcess>
#include <QSet>
#include <QSettings>
#include <QStandardPaths>
#include <QTemporaryDir>
#include <QThread>
#include <QTimer>
#include <QUndoStack>
#include <QtTest>
#include <cmath>

#include "core/io/map_bundle.h"
#include "core/maps/maps_ops.h"
#include "core/sim/subject.h"
#include "tests/gui_support.h"
#include "ui/antera_workspace.h"
#include "ui/calibration_workspace.h"
#include "ui/compare_workspace.h"
#include "ui/fit_workspace.h"
#include "ui/image_view.h"
#include "ui/inspect_workspace.h"
#include "ui/job_queue.h"
#include "ui/main_window.h"
#include "ui/map_render.h"
#include "ui/thumbnail_model.h"

using namespace skin;
using namespace skin::ui;
using skin::test::distinctColours;

namespace {

// Each view's screenshot is kept under the build tree for a look after the run.
void keepShot(const QImage& img, const QString& name) {
  const QString dir = QStringLiteral(QT_TESTCASE_BUILDDIR) + "/screenshots";
  QDir().mkpath(dir);
  QVERIFY(img.save(dir + "/" + name + ".png"));
}

QStringList mapFiles(const QString& folder) {
  return QDir(folder).entryList({"maps-*.exr"}, QDir::Files);
}

}  // namespace

class TestGui : public QObject {
  Q_OBJECT
  QTemporaryDir home_;

 private slots:
  void initTestCase() {
    // Settings, the demo and the LUT cache stay inside the test's folder.
    skin::test::usePrivateFolders(home_);
    QSettings settings;  // under the private XDG_CONFIG_HOME: nothing from an earlier run
    QVERIFY2(settings.fileName().startsWith(home_.path()), qPrintable(settings.fileName()));
    settings.clear();
  }

  void jobsRunOffTheUiThreadAndTheLoopKeepsTurning() {
    JobQueue jobs;
    int ticks = 0;
    QTimer timer;
    connect(&timer, &QTimer::timeout, [&] { ++ticks; });
    timer.start(5);
    const QThread* ui = QThread::currentThread();
    const QThread* worker = nullptr;
    bool continuationOnUi = false;
    std::vector<double> progress;
    connect(&jobs, &JobQueue::changed, [&](int id) { progress.push_back(jobs.info(id).fraction); });
    const int id = jobs.submit("busy", [&](const JobContext& ctx) -> std::function<void()> {
      worker = QThread::currentThread();
      for (int k = 1; k <= 30; ++k) {  // 300 ms of work in steps, reporting as it goes
        QThread::msleep(10);
        ctx.report(k / 30.0);
      }
      return [&] { continuationOnUi = QThread::currentThread() == ui; };
    });
    QVERIFY(jobs.waitForIdle(10000));
    QCOMPARE(jobs.info(id).state, JobQueue::State::Done);
    QVERIFY(worker && worker != ui);
    QVERIFY(continuationOnUi);
    QVERIFY2(ticks > 10, QByteArray::number(ticks));  // the UI thread kept processing events
    QVERIFY(progress.size() >= 3);
    QCOMPARE(jobs.info(id).fraction, 1.0);
    // A failing job reports its message; a cancelled queued job never runs.
    const int bad = jobs.submit("bad", [](const JobContext&) -> std::function<void()> {
      throw std::runtime_error("broken.exr: not an image");
    });
    bool ran = false;
    std::atomic<bool> release{false};
    const int blocker = jobs.submit("blocker", [&](const JobContext& ctx) -> std::function<void()> {
      while (!release && !ctx.cancelled()) QThread::msleep(2);
      return {};
    });
    const int queued = jobs.submit("queued", [&](const JobContext&) -> std::function<void()> {
      ran = true;
      return {};
    });
    jobs.cancel(queued);
    release = true;
    QVERIFY(jobs.waitForIdle(10000));
    QCOMPARE(jobs.info(bad).state, JobQueue::State::Failed);
    QCOMPARE(jobs.info(bad).error, QString("broken.exr: not an image"));
    QCOMPARE(jobs.info(blocker).state, JobQueue::State::Done);
    QCOMPARE(jobs.info(queued).state, JobQueue::State::Cancelled);
    QVERIFY(!ran);
  }

  void scalarRenderingAtItsExtremes() {
    const Colormap& map = findColormap("lagoon");
    const std::vector<float> values = {-5.f, 0.f, 0.5f, 1.f, 7.f, NAN, 0.5f, INFINITY};
    const std::vector<float> mask = {1, 1, 1, 1, 1, 1, 0, 1};
    const QImage img = renderScalar(values, &mask, 8, 1, {0, 1}, map);
    auto rgb = [&](int i) {
      const auto& c = i < 0 ? map.srgb8[0] : map.srgb8[static_cast<std::size_t>(i)];
      return qRgb(c[0], c[1], c[2]);
    };
    QCOMPARE(img.pixel(0, 0), rgb(0));  // below the range: the first colour
    QCOMPARE(img.pixel(1, 0), rgb(0));
    QCOMPARE(img.pixel(3, 0), rgb(255));
    QCOMPARE(img.pixel(4, 0), rgb(255));          // above: the last
    QCOMPARE(img.pixel(5, 0), qRgb(48, 48, 48));  // NaN, masked, infinite: grey
    QCOMPARE(img.pixel(6, 0), qRgb(48, 48, 48));
    QCOMPARE(img.pixel(7, 0), qRgb(48, 48, 48));
    // Ranges ignore masked and non-finite values; a constant map still gets a usable range.
    const ValueRange a = autoRange(values, &mask);
    QCOMPARE(a.lo, -5.0);
    QCOMPARE(a.hi, 7.0);
    const ValueRange flat = autoRange(std::vector<float>(10, 0.25f), nullptr);
    QVERIFY(flat.hi > flat.lo && flat.lo < 0.25 && flat.hi > 0.25);
    std::vector<float> ramp(101);
    for (int i = 0; i <= 100; ++i) ramp[static_cast<std::size_t>(i)] = static_cast<float>(i);
    const ValueRange p = percentileRange(ramp, nullptr, 5);
    QCOMPARE(p.lo, 5.0);
    QCOMPARE(p.hi, 95.0);
    QCOMPARE(autoRange({}, nullptr).hi, 1.0);  // nothing usable: a default range, no crash
  }

  void demoFitInspectCompare() {
    MainWindow w;
    w.resize(1280, 800);
    w.show();
    QVERIFY(QTest::qWaitForWindowExposed(&w));
    w.openDemo();
    QVERIFY(w.jobs().waitForIdle(120000));
    const QString folder = w.session().folder();
    QVERIFY2(QFileInfo::exists(folder + "/broadband.exr"), qPrintable(folder));
    // The session panel shows thumbnails of the shots, made in the background.
    QTRY_VERIFY_WITH_TIMEOUT(w.thumbnails()->hasThumbnail(folder + "/broadband.exr"), 30000);
    const QImage thumb = ThumbnailModel::makeThumbnail(folder + "/truth.exr");
    QVERIFY(thumb.width() == ThumbnailModel::kSize || thumb.height() == ThumbnailModel::kSize);
    QVERIFY(distinctColours(thumb) > 4);
    QVERIFY(!w.session().photographs().blueMix.isEmpty());
    QVERIFY(!w.session().photographs().mask.isEmpty());
    QCOMPARE(w.currentWorkspace(), QString("fit"));

    w.fit()->setPreset("Draft");
    QVERIFY(!w.fit()->presetMeasured("Draft"));
    QVERIFY(w.fit()->startFit() > 0);
    QVERIFY(w.jobs().waitForIdle(300000));
    // The first fit with Draft measured it on this machine; the form shows the figures.
    QVERIFY(w.fit()->presetMeasured("Draft"));
    QVERIFY2(w.fit()->presetSummary("Draft").contains("per megapixel"),
             qPrintable(w.fit()->presetSummary("Draft")));
    for (const auto& j : w.jobs().jobs())
      QVERIFY2(j.state == JobQueue::State::Done, qPrintable(j.title + ": " + j.error));
    QCOMPARE(w.currentWorkspace(), QString("inspect"));
    QVERIFY(w.session().maps());
    const QString mapsPath = w.session().mapsPath();
    QVERIFY(QFileInfo::exists(mapsPath));

    // The probe shows what the bundle holds at that pixel.
    const MapBundle onDisk = readMapBundle(mapsPath.toStdString());
    const QPoint centre(onDisk.width / 2, onDisk.height / 2);
    const std::size_t i =
        static_cast<std::size_t>(centre.y()) * static_cast<std::size_t>(onDisk.width) +
        static_cast<std::size_t>(centre.x());
    QVERIFY(onDisk.channel("mask")[i] > 0.5f);
    const QString probe = w.inspect()->probeText(centre);
    for (const char* c : {"Cm", "betam", "Ch", "Che", "residual_dE"})
      QVERIFY2(probe.contains(QString("<b>%1</b>").arg(onDisk.channel(c)[i], 0, 'g', 5)),
               qPrintable(QString(c) + " in " + probe));
    QVERIFY(w.inspect()->probeText(QPoint(-1, 3)).isEmpty());
    // Region statistics of a rectangle in the face.
    w.inspect()->selectRegion(QRect(centre - QPoint(10, 10), QSize(20, 20)));
    QVERIFY2(w.inspect()->regionText().startsWith(channelTitle("Cm")),
             qPrintable(w.inspect()->regionText()));
    double sum = 0;
    for (int y = centre.y() - 10; y < centre.y() + 10; ++y)
      for (int x = centre.x() - 10; x < centre.x() + 10; ++x)
        sum += onDisk.channel("Cm")[static_cast<std::size_t>(y * onDisk.width + x)];
    const QString meanCm = w.inspect()->regionText().split('\n')[0].split('\t')[1];
    QVERIFY2(std::abs(meanCm.toDouble() - sum / 400) < 1e-3 * sum / 400, qPrintable(meanCm));

    // Every map draws through its legend; a manual range shows in the legend.
    for (const char* c : {"Cm", "betam", "Ch", "Che", "Che_total", "residual_dE"}) {
      w.inspect()->setChannel(c);
      QCOMPARE(w.inspect()->legend()->title(), channelTitle(c));
      // Draft has 4 Che bins: at least those and the grey of the background.
      QVERIFY2(distinctColours(w.inspect()->view()->image()) > 4, c);
    }
    w.inspect()->setManualRange(0.01, 0.2);
    QCOMPARE(w.inspect()->legend()->range().lo, 0.01);
    QCOMPARE(w.inspect()->legend()->range().hi, 0.2);
    const QImage inspectShot = w.grab().toImage();
    QVERIFY(distinctColours(inspectShot) > 100);
    QVERIFY(w.inspect()->legend()->isVisible());
    keepShot(inspectShot, "inspect");

    // Compare: the reconstruction under the photograph's light has a ΔE00 summary; another light
    // is computed in the background and cached.
    QVERIFY(w.showWorkspace("compare"));
    QVERIFY(w.jobs().waitForIdle(120000));
    QVERIFY(w.compare()->hasReconstruction("d65-metamer"));
    QVERIFY2(w.compare()->summary().contains("median"), qPrintable(w.compare()->summary()));
    QVERIFY(w.compare()->setIlluminant("W27") > 0);
    QVERIFY(w.jobs().waitForIdle(120000));
    QVERIFY(w.compare()->hasReconstruction("W27"));
    QCOMPARE(w.compare()->setIlluminant("d65-metamer"), 0);  // cached: no new job
    // The two views keep the same zoom and pan.
    w.compare()->photoView()->zoomBy(2.0);
    QCOMPARE(w.compare()->reconstructionView()->scale(), w.compare()->photoView()->scale());
    QCOMPARE(w.compare()->reconstructionView()->center(), w.compare()->photoView()->center());
    for (auto layout : {CompareWorkspace::Layout::Flip, CompareWorkspace::Layout::Wipe,
                        CompareWorkspace::Layout::DeltaE}) {
      w.compare()->setLayout(layout);
      QVERIFY(distinctColours(w.compare()->reconstructionView()->grab().toImage()) > 20);
      keepShot(w.grab().toImage(), QString("compare-%1").arg(int(layout)));
    }
    QVERIFY(w.compare()->deltaELegendShown());  // the ΔE00 map has its legend
    QVERIFY(distinctColours(w.grab().toImage()) > 100);

    // Edits: a live preview, applied, undone, redone, saved as a new bundle.
    CompareWorkspace& cmp = *w.compare();
    const auto original = w.session().maps();
    const QByteArray originalBytes = [&] {
      QFile f(mapsPath);
      return f.open(QIODevice::ReadOnly) ? f.readAll() : QByteArray();
    }();
    QVERIFY(!cmp.applyEdits());  // nothing previewed yet
    cmp.setEditStrengths({1.0, 0, 0});
    QTRY_VERIFY_WITH_TIMEOUT(cmp.previewReady(), 60000);
    QVERIFY(cmp.applyEdits());
    const auto edited = w.session().maps();
    QVERIFY(edited != original);
    const float cmBefore = original->channel("Cm")[i], cmAfter = edited->channel("Cm")[i];
    const double expected = std::pow(1.1 * std::cbrt(double(cmBefore)) + 0.08, 3.0);
    QVERIFY2(std::abs(cmAfter - expected) < 1e-5, qPrintable(QString::number(cmAfter)));
    QCOMPARE(cmp.editStrengths().tan, 0.0);  // the sliders start again from no edit
    cmp.undoStack()->undo();
    QCOMPARE(w.session().maps(), original);
    QCOMPARE(w.session().mapsPath(), mapsPath);
    cmp.undoStack()->redo();
    QCOMPARE(w.session().maps(), edited);
    QVERIFY(cmp.saveEditedMaps() > 0);
    QVERIFY(w.jobs().waitForIdle(60000));
    const QString saved = w.session().mapsPath();
    QVERIFY2(saved != mapsPath && QFileInfo(saved).fileName().startsWith("maps-edited-"),
             qPrintable(saved));
    const MapBundle back = readMapBundle(saved.toStdString());
    QCOMPARE(back.channel("Cm")[i], cmAfter);
    QVERIFY(back.metadata.dump().find("tan") != std::string::npos);
    QVERIFY(back.metadata["edited_from"].contains(mapsPath.toStdString()));
    QFile again(mapsPath);  // the fitted bundle is untouched
    QVERIFY(again.open(QIODevice::ReadOnly));
    QVERIFY(again.readAll() == originalBytes);
  }

  void cancellingAFitLeavesNoOutput() {
    MainWindow w;
    w.show();
    w.openDemo();
    QVERIFY(w.jobs().waitForIdle(120000));
    const QString folder = w.session().folder();
    // The Best preset's LUT is not cached here: its first use queues the measurement of the preset
    // (which builds that LUT, long enough to cancel) and then the fit.
    w.fit()->setPreset("Best");
    QVERIFY(!w.fit()->presetMeasured("Best"));
    const int id = w.fit()->startFit();
    QVERIFY(id > 0);
    const int measure = id - 1;
    QVERIFY(w.jobs().info(measure).title.contains("Best"));
    QTRY_VERIFY_WITH_TIMEOUT(w.jobs().info(measure).state == JobQueue::State::Running &&
                                 w.jobs().info(measure).fraction > 0,
                             60000);
    w.jobs().cancelAll();
    QVERIFY(w.jobs().waitForIdle(60000));
    QCOMPARE(w.jobs().info(measure).state, JobQueue::State::Cancelled);
    QCOMPARE(w.jobs().info(id).state, JobQueue::State::Cancelled);
    QVERIFY(!w.fit()->presetMeasured("Best"));
    // A running fit (building the Best LUT itself) cancelled: nothing written either.
    w.fit()->setMeasureOnFirstUse(false);
    const int fit = w.fit()->startFit();
    QVERIFY(fit > 0);
    QTRY_VERIFY_WITH_TIMEOUT(
        w.jobs().info(fit).state == JobQueue::State::Running && w.jobs().info(fit).fraction > 0,
        60000);
    w.jobs().cancel(fit);
    QVERIFY(w.jobs().waitForIdle(60000));
    QCOMPARE(w.jobs().info(fit).state, JobQueue::State::Cancelled);
    QVERIFY2(mapFiles(folder).isEmpty(), qPrintable(mapFiles(folder).join(", ")));
    QVERIFY(!w.session().maps());
    // No LUT half-written in the cache either.
    const QDir cache(qEnvironmentVariable("XDG_CACHE_HOME") + "/skinstudio/lut");
    for (const QString& f : cache.entryList(QDir::Files))
      QVERIFY2(!f.contains("256x20x256x8") && !f.contains(".tmp"), qPrintable(f));
  }

  void anteraImportThroughTheWorkspace() {
    // A synthetic export: an albedo rendered from a patch with βm and Che at the 2D slice, and
    // device maps that are linear in the truth (pigmentation = 2·Cm + 0.1, redness = 3·Ch + 0.05).
    QTemporaryDir dir;
    const SkinModel model;
    SubjectSpec spec;
    spec.kind = "patch";
    spec.width = spec.height = 48;
    MapBundle truth = makeSubject(spec);
    // Ramps wide enough for a Draft LUT's bins: Cm 0.02-0.15 across, Ch 0.01-0.15 down.
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      const double x = double(p % 48) / 47, y = double(p / 48) / 47;
      truth.channel("Cm")[p] = static_cast<float>(0.02 + 0.13 * x);
      truth.channel("Ch")[p] = static_cast<float>(0.01 + 0.14 * y);
      truth.channel("betam")[p] = 0.5f;
      truth.channel("Che")[p] = 0.25f;
      truth.channel("mask")[p] = 1;
    }
    writeImage(
        dir.filePath("export_albedo.png").toStdString(),
        encodeForDisplay(reconstructAlbedo(model, truth, loadIlluminant("D65", model.grid()))),
        PixelFormat::UInt16);
    Image pig, red;
    for (Image* img : {&pig, &red}) {
      img->width = img->height = 48;
      img->channels = 1;
      img->pixels.resize(48 * 48);
    }
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      pig.pixels[p] = 2 * truth.channel("Cm")[p] + 0.1f;
      red.pixels[p] = 3 * truth.channel("Ch")[p] + 0.05f;
    }
    writeImage(dir.filePath("export_pigmentation.tif").toStdString(), pig, PixelFormat::Float32);
    writeImage(dir.filePath("export_redness.tif").toStdString(), red, PixelFormat::Float32);

    MainWindow w;
    w.show();
    QVERIFY(w.showWorkspace("antera"));
    AnteraWorkspace& a = *w.antera();
    QCOMPARE(a.startImport(), 0);  // nothing assigned yet
    QVERIFY(!a.findFiles(dir.path() + "/missing").isEmpty());
    QCOMPARE(a.findFiles(dir.path()), QString());
    QVERIFY(QString::fromStdString(a.inputs().albedo).endsWith("export_albedo.png"));
    a.setPreset("Draft");
    QVERIFY(a.startImport() > 0);
    QVERIFY(w.jobs().waitForIdle(300000));
    for (const auto& j : w.jobs().jobs())
      QVERIFY2(j.state == JobQueue::State::Done, qPrintable(j.title + ": " + j.error));
    QCOMPARE(w.currentWorkspace(), QString("inspect"));
    QVERIFY(QFileInfo(w.session().mapsPath()).fileName().startsWith("antera-"));
    // The remap found the linear relation: Cm = 0.5 × map − 0.05.
    const QString remap = a.remapText();
    const QRegularExpression scale("Cm = ([0-9.]+) ×");
    const auto m = scale.match(remap);
    QVERIFY2(m.hasMatch(), qPrintable(remap));
    QVERIFY2(std::abs(m.captured(1).toDouble() - 0.5) < 0.05, qPrintable(remap));
    const MapBundle back = readMapBundle(w.session().mapsPath().toStdString());
    QVERIFY(back.metadata.contains("inputs_sha256"));
  }

  void calibrationOnTheDemoChart() {
    MainWindow w;
    w.show();
    w.openDemo();
    QVERIFY(w.jobs().waitForIdle(120000));
    CalibrationWorkspace& c = *w.calibration();
    QVERIFY(c.chart());  // the demo's chart shot was found and sampled
    QCOMPARE(c.chart()->patches.size(), std::size_t(24));
    QVERIFY(distinctColours(c.view()->image()) > 24);
    QVERIFY(c.fitMetamer() > 0);
    QVERIFY(c.recoverIlluminant() > 0);
    QVERIFY(w.jobs().waitForIdle(120000));
    for (const auto& j : w.jobs().jobs())
      QVERIFY2(j.state == JobQueue::State::Done, qPrintable(j.title + ": " + j.error));
    QVERIFY(c.metamer() && c.metamer()->deltaE00.size() == 24);
    QVERIFY(c.metamer()->meanDeltaE00 > 0 && c.metamer()->meanDeltaE00 < 5);
    QVERIFY(c.illuminant() && !c.illuminant()->spectrum.values.empty());
    // The demo's chart is lit by the rig's broadband light: the recovered light is close to it.
    const IlluminantScore score =
        scoreIlluminant(c.illuminant()->spectrum, w.session().rig()->broadbandSpectrum());
    QVERIFY2(score.meanDeltaE00 < 2, qPrintable(QString::number(score.meanDeltaE00)));
    QVERIFY(w.showWorkspace("calibration"));
    QVERIFY(distinctColours(w.grab().toImage()) > 100);
    keepShot(w.grab().toImage(), "calibration");
  }

  void headlessScreenshotFromTheCommandLine() {
    QTemporaryDir dir;
    QProcess p;
    p.start(SKINSTUDIO_BIN, {"gui", "--demo", "--fit", "Draft", "--view", "inspect", "--size",
                             "900x640", "--screenshot", dir.filePath("inspect.png"), "--json"});
    QVERIFY(p.waitForFinished(600000));
    QVERIFY2(p.exitCode() == 0, p.readAllStandardError().constData());
    const QJsonObject out = QJsonDocument::fromJson(p.readAllStandardOutput()).object();
    QCOMPARE(out["view"].toString(), QString("inspect"));
    QVERIFY(out["maps"].toString().endsWith(".exr"));
    const QImage shot(dir.filePath("inspect.png"));
    QVERIFY(!shot.isNull());
    QVERIFY(distinctColours(shot) > 100);
    QVERIFY(!QFileInfo::exists(dir.filePath("inspect.png.part.png")));
    // An unknown view is a usage error; no display at all is a clear error.
    p.start(SKINSTUDIO_BIN, {"gui", "--view", "nowhere", "--screenshot", dir.filePath("x.png")});
    QVERIFY(p.waitForFinished(60000));
    QCOMPARE(p.exitCode(), 2);
    QVERIFY(p.readAllStandardError().contains("nowhere"));
    QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
    for (const char* v : {"DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"}) env.remove(v);
    p.setProcessEnvironment(env);
    p.start(SKINSTUDIO_BIN, QStringList{});
    QVERIFY(p.waitForFinished(60000));
    QCOMPARE(p.exitCode(), 1);
    QVERIFY(p.readAllStandardError().contains("no display"));
  }

  void openingBadFilesSaysWhy() {
    MainWindow w;
    QVERIFY(w.openPath("/nonexistent/shot.exr").contains("/nonexistent/shot.exr"));
    QTemporaryDir dir;
    QFile junk(dir.filePath("junk.png"));
    QVERIFY(junk.open(QIODevice::WriteOnly));
    junk.write("not a png");
    junk.close();
    QVERIFY(w.openPath(junk.fileName()).contains("junk.png"));
    QVERIFY(!w.session().maps());
  }
};

QTEST_MAIN(TestGui)
#include "test_gui.moc"

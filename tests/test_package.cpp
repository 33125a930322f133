// The Debian package, end to end: CPack builds the .deb from this build tree, the test unpacks it
// into a temporary root, validates the desktop integration files with the desktop's own tools,
// and runs the installed binary (a capture with the emulated rig, a fit, a reconstruction, a GUI
// opening a file as the desktop entry does). Release builds only (tests/CMakeLists.txt).
#include <QDir>
#include <QDirIterator>
#include <QFile>
#include <QFileInfo>
#include <QImage>
#include <QJsonDocument>
#include <QJsonObject>
#include <QMimeDatabase>
#include <QProcess>
#include <QRegularExpression>
#include <QTemporaryDir>
#include <QtTest>

#include "hardware/led/led_controller.h"
#include "hardware/led/usb_transport.h"

namespace {

const QString kAppId = "org.skinstudio.skinstudio";

struct Run {
  int exitCode = -1;
  QByteArray out, err;
};

Run runProgram(const QString& program, const QStringList& args,
               const QProcessEnvironment& env = QProcessEnvironment::systemEnvironment(),
               int timeoutMs = 240000) {
  QProcess p;
  p.setProcessEnvironment(env);
  p.start(program, args);
  if (!p.waitForFinished(timeoutMs)) {
    p.kill();
    p.waitForFinished();
    return {-1, {}, "timed out: " + program.toUtf8()};
  }
  Run r{p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1, p.readAllStandardOutput(),
        p.readAllStandardError()};
  if (r.exitCode != 0)
    qWarning("%s %s: exit %d\n%s", qPrintable(program), qPrintable(args.join(' ')), r.exitCode,
             r.err.constData());
  return r;
}

QJsonObject jsonOf(const Run& r) {
  const QJsonDocument doc = QJsonDocument::fromJson(r.out);
  return r.exitCode == 0 && doc.isObject() ? doc.object() : QJsonObject{};
}

QByteArray readAll(const QString& path) {
  QFile f(path);
  return f.open(QIODevice::ReadOnly) ? f.readAll() : QByteArray{};
}

}  // namespace

class PackageTest : public QObject {
  Q_OBJECT

  QTemporaryDir work_;
  QString deb_, root_;
  QProcessEnvironment env_;  // private HOME and XDG folders for the installed binary

  QString installed(const QString& path) const { return root_ + "/usr/" + path; }
  QString workPath(const QString& name) const { return work_.filePath(name); }
  Run skinstudio(const QStringList& args) const {
    return runProgram(installed("bin/skinstudio"), args, env_);
  }

 private slots:
  void initTestCase() {
    QVERIFY(work_.isValid());
    // cpack runs the project's install rules into its own staging folder, then dpkg-shlibdeps
    // and dpkg-deb, exactly as scripts/package.sh does.
    const Run cpack =
        runProgram(QStringLiteral(SKIN_CPACK),
                   {"--config", QStringLiteral(SKIN_BINARY_DIR) + "/CPackConfig.cmake", "-B",
                    workPath("package")});
    QCOMPARE(cpack.exitCode, 0);
    const QStringList debs = QDir(workPath("package")).entryList({"*.deb"}, QDir::Files);
    QCOMPARE(debs.size(), 1);
    deb_ = workPath("package/" + debs[0]);
    QCOMPARE(debs[0], QString("skinstudio_%1_amd64.deb").arg(SKIN_VERSION));
    root_ = workPath("root");
    QCOMPARE(runProgram("dpkg-deb", {"-x", deb_, root_}).exitCode, 0);

    env_ = QProcessEnvironment::systemEnvironment();
    for (const char* dir : {"home", "cache", "config", "data", "runtime"})
      QVERIFY(QDir().mkpath(workPath(dir)));
    env_.insert("HOME", workPath("home"));
    env_.insert("XDG_CACHE_HOME", workPath("cache"));
    env_.insert("XDG_CONFIG_HOME", workPath("config"));
    env_.insert("XDG_DATA_HOME", workPath("data"));
    env_.insert("XDG_RUNTIME_DIR", workPath("runtime"));
    QFile::setPermissions(workPath("runtime"),
                          QFile::ReadOwner | QFile::WriteOwner | QFile::ExeOwner);
    env_.insert("QT_QPA_PLATFORM", "offscreen");
    env_.remove("SKINSTUDIO_CAMERA_PORTS");
  }

  void controlFieldsAndDependencies() {
    const auto field = [&](const char* name) {
      return QString::fromUtf8(runProgram("dpkg-deb", {"-f", deb_, name}).out).trimmed();
    };
    QCOMPARE(field("Package"), QString("skinstudio"));
    QCOMPARE(field("Version"), QString(SKIN_VERSION));
    QCOMPARE(field("Architecture"), QString("amd64"));
    QVERIFY(!field("Maintainer").isEmpty());
    QVERIFY(field("Description").contains("melanin"));
    // dpkg-shlibdeps found the libraries the binary links, with versions.
    const QString depends = field("Depends");
    for (const char* lib :
         {"libqt6widgets6", "libqt6serialport6", "libopenimageio2.4", "libopencv-core406",
          "libgphoto2-6", "libgphoto2-port12", "libusb-1.0-0", "libstdc++6"})
      QVERIFY2(depends.contains(QRegularExpression(
                   QString("(^|, )%1 \\(>= ").arg(QRegularExpression::escape(lib)))),
               qPrintable(QString("%1 not in Depends: %2").arg(lib, depends)));
    // Each dependency is a package of this Debian 12 machine, at a version that satisfies it.
    for (const QString& dep : depends.split(", ")) {
      static const QRegularExpression form("^(\\S+) \\(>= (\\S+)\\)$");
      const auto m = form.match(dep);
      QVERIFY2(m.hasMatch(), qPrintable(dep));
      const Run have = runProgram("dpkg-query", {"-W", "-f=${Version}", m.captured(1)});
      QVERIFY2(have.exitCode == 0, qPrintable(dep + ": not installed here"));
      QVERIFY2(runProgram("dpkg",
                          {"--compare-versions", QString::fromUtf8(have.out), "ge", m.captured(2)})
                       .exitCode == 0,
               qPrintable(dep + ": installed " + have.out));
    }
    // Debian's own package checker finds no error or warning. A package built without an e-mail
    // for its maintainer (the default: the project has no contact address) draws exactly the
    // two findings about that, in the control file and the changelog's trailer.
    QStringList lintian = {"--fail-on", "error,warning", "--tag-display-limit", "0"};
    if (!field("Maintainer").contains('<'))
      lintian << "--suppress-tags"
              << "malformed-contact,syntax-error-in-debian-changelog";
    const Run check = runProgram("lintian", lintian << deb_);
    QVERIFY2(check.exitCode == 0, (check.out + check.err).constData());
    // Maintainer scripts: valid sh, and harmless where udev does not run (a chroot, this test).
    const QString control = workPath("control");
    QCOMPARE(runProgram("dpkg-deb", {"-e", deb_, control}).exitCode, 0);
    for (const char* script : {"postinst", "postrm"}) {
      const QString path = control + "/" + script;
      QVERIFY(QFileInfo(path).isExecutable());
      QCOMPARE(runProgram("sh", {"-n", path}).exitCode, 0);
    }
  }

  void installLayout() {
    const QFileInfo bin(installed("bin/skinstudio"));
    QVERIFY(bin.isExecutable());
    for (const QString& path : QStringList{
             "share/applications/" + kAppId + ".desktop",
             "share/metainfo/" + kAppId + ".metainfo.xml", "share/mime/packages/" + kAppId + ".xml",
             QString("share/man/man1/skinstudio.1.gz"),
             "share/icons/hicolor/scalable/apps/" + kAppId + ".svg",
             QString("lib/udev/rules.d/70-skinstudio-led.rules"),
             QString("share/doc/skinstudio/copyright"), QString("share/doc/skinstudio/NOTICE"),
             QString("share/doc/skinstudio/LICENSES/Apache-2.0.txt"),
             QString("share/doc/skinstudio/examples/78-skinstudio-rig-cameras.rules"),
             QString("share/doc/skinstudio/docs/user-guide.md"),
             QString("share/doc/skinstudio/docs/images/fit.png")})
      QVERIFY2(QFileInfo(installed(path)).isFile(), qPrintable(path));
    // Debian's copyright file carries the project's licence and every data attribution.
    const QByteArray copyright = readAll(installed("share/doc/skinstudio/copyright"));
    QVERIFY(copyright.contains("MIT License"));
    QVERIFY(copyright.contains(readAll(QStringLiteral(SKIN_SOURCE_DIR) + "/NOTICE").trimmed()));
    // The PNG icons are rendered from the SVG at their nominal sizes, and are not blank.
    int sizes = 0;
    for (QDirIterator it(installed("share/icons/hicolor"), {kAppId + ".png"}, QDir::Files,
                         QDirIterator::Subdirectories);
         it.hasNext();) {
      const QString path = it.next();
      const QString dir = QFileInfo(path).dir().dirName() == "apps"
                              ? QFileInfo(QFileInfo(path).path()).dir().dirName()
                              : QString();
      const QImage icon(path);
      QVERIFY2(!icon.isNull(), qPrintable(path));
      QCOMPARE(QString("%1x%2").arg(icon.width()).arg(icon.height()), dir);
      QVERIFY(icon.pixelColor(icon.width() / 2, icon.height() / 2).alpha() == 255);
      QVERIFY(icon.pixelColor(0, 0).alpha() < 32);  // the rounded corner is transparent
      ++sizes;
    }
    QVERIFY2(sizes >= 8, QByteArray::number(sizes).constData());
  }

  void manPageIsTheInstalledBinarys() {
    // The shipped page is exactly what the installed binary generates (`--man`; test_cli
    // checks that this covers every command and option).
    const Run page = runProgram("gzip", {"-dc", installed("share/man/man1/skinstudio.1.gz")});
    QCOMPARE(page.exitCode, 0);
    const Run generated = skinstudio({"--man"});
    QCOMPARE(generated.exitCode, 0);
    QVERIFY(page.out.startsWith(".TH SKINSTUDIO 1"));
    QCOMPARE(page.out, generated.out);
  }

  void desktopEntryValidates() {
    const QString entry = installed("share/applications/" + kAppId + ".desktop");
    const Run validate = runProgram("desktop-file-validate", {entry});
    QVERIFY2(validate.exitCode == 0 && validate.out.isEmpty(), validate.out.constData());
    // (QSettings would take the ';' of a desktop entry's lists for comments.)
    QMap<QString, QString> desktop;
    for (const QByteArray& line : readAll(entry).split('\n')) {
      const qsizetype eq = line.indexOf('=');
      if (eq > 0)
        desktop.insert(QString::fromUtf8(line.left(eq)), QString::fromUtf8(line.mid(eq + 1)));
    }
    // Opening a file from the desktop runs `skinstudio gui FILE`.
    QCOMPARE(desktop.value("Exec"), QString("skinstudio gui %f"));
    QCOMPARE(desktop.value("Icon"), kAppId);
    // Every MIME type it claims is one the package defines.
    const QByteArray mime = readAll(installed("share/mime/packages/" + kAppId + ".xml"));
    const QStringList types = desktop.value("MimeType").split(';', Qt::SkipEmptyParts);
    QCOMPARE(types.size(), 2);
    for (const QString& type : types)
      QVERIFY2(mime.contains(("<mime-type type=\"" + type + "\">").toUtf8()), qPrintable(type));
  }

  void appStreamValidates() {
    const QString metainfo = installed("share/metainfo/" + kAppId + ".metainfo.xml");
    const Run validate =
        runProgram("appstreamcli", {"validate", "--no-net", "--pedantic", "--explain", metainfo});
    QVERIFY2(validate.exitCode == 0, validate.out.constData());
    QVERIFY2(!validate.out.contains("W:") && !validate.out.contains("E:"),
             validate.out.constData());
    QVERIFY(
        readAll(metainfo).contains(QString("<release version=\"%1\"").arg(SKIN_VERSION).toUtf8()));
    // The whole installed tree: the metainfo, its desktop entry and icon together.
    const Run tree = runProgram("appstreamcli", {"validate-tree", "--no-net", root_});
    QVERIFY2(tree.exitCode == 0, tree.out.constData());

    // With a screenshot host (a release build sets SKIN_SCREENSHOT_BASE_URL), the user guide's
    // pictures become the screenshots, with their real sizes.
    const QString withShots = workPath("with-screenshots.metainfo.xml");
    const QString source = QStringLiteral(SKIN_SOURCE_DIR);
    const Run make =
        runProgram(QStringLiteral(SKIN_CMAKE),
                   {"-DINPUT=" + source + "/packaging/" + kAppId + ".metainfo.xml.in",
                    "-DOUTPUT=" + withShots, "-DVERSION=" SKIN_VERSION, "-DRELEASE_DATE=2026-12-17",
                    "-DHOMEPAGE_URL=https://skinstudio.test/",
                    "-DSCREENSHOT_BASE_URL=https://skinstudio.test/docs/images/",
                    "-DIMAGE_DIR=" + source + "/docs/images", "-P",
                    source + "/packaging/make_metainfo.cmake"});
    QCOMPARE(make.exitCode, 0);
    const QByteArray xml = readAll(withShots);
    QCOMPARE(xml.count("<screenshot"), 5);  // <screenshots> and four <screenshot>
    QVERIFY(
        xml.contains("width=\"1280\" height=\"800\">https://skinstudio.test/docs/images/"
                     "fit.png</image>"));
    const Run shots = runProgram("appstreamcli", {"validate", "--no-net", "--pedantic", withShots});
    QVERIFY2(shots.exitCode == 0, shots.out.constData());
    // A screenshot address that is not a web address is refused when the metainfo is made.
    const Run bad =
        runProgram(QStringLiteral(SKIN_CMAKE),
                   {"-DINPUT=" + source + "/packaging/" + kAppId + ".metainfo.xml.in",
                    "-DOUTPUT=" + workPath("bad.xml"), "-DVERSION=1", "-DRELEASE_DATE=2026-12-17",
                    "-DSCREENSHOT_BASE_URL=/srv/shots", "-DIMAGE_DIR=" + source + "/docs/images",
                    "-P", source + "/packaging/make_metainfo.cmake"});
    QVERIFY(bad.exitCode != 0);
    QVERIFY(bad.err.contains("SCREENSHOT_BASE_URL '/srv/shots'"));
    QVERIFY(bad.err.contains("http(s)"));
    QVERIFY(!QFile::exists(workPath("bad.xml")));
  }

  void udevRulesMatchTheControllersIds() {
    const QByteArray rules = readAll(installed("lib/udev/rules.d/70-skinstudio-led.rules"));
    const auto id = [](unsigned v) { return QByteArray::number(v, 16).rightJustified(4, '0'); };
    // Both transports, by the ids the code opens (docs/led-protocol.md section 2).
    const QByteArray cdc = "ATTRS{idVendor}==\"" + id(skin::led::kUsbVendorId) +
                           "\", ATTRS{idProduct}==\"" + id(skin::led::kUsbProductId) + "\"";
    const QByteArray vendor = "ATTR{idVendor}==\"" + id(skin::led::kUsbVendorClassVendorId) +
                              "\", ATTR{idProduct}==\"" + id(skin::led::kUsbVendorClassProductId) +
                              "\"";
    QVERIFY2(rules.contains("SUBSYSTEM==\"tty\", " + cdc), cdc.constData());
    QVERIFY2(rules.contains(vendor), vendor.constData());
    QCOMPARE(rules.count("TAG+=\"uaccess\""), 2);
    // Every rule line is a comma-separated list of KEY[{attr}] OP "value" pairs.
    static const QRegularExpression pair(
        "^\\s*[A-Z_]+(\\{[A-Za-z0-9_]+\\})?(==|!=|=|\\+=|:=)\"[^\"]*\"\\s*$");
    const QByteArray examples =
        readAll(installed("share/doc/skinstudio/examples/78-skinstudio-rig-cameras.rules"));
    QVERIFY(examples.contains("ENV{ID_GPHOTO2}=\"\""));
    int checked = 0;
    for (const QByteArray& file : {rules, examples}) {
      const QString joined = QString::fromUtf8(file).replace("\\\n", " ");
      for (const QString& line : joined.split('\n')) {
        if (line.trimmed().isEmpty() || line.trimmed().startsWith('#')) continue;
        for (const QString& part : line.split(", ")) {
          QVERIFY2(pair.match(part).hasMatch(), qPrintable(part + "  in: " + line));
          ++checked;
        }
      }
    }
    QVERIFY(checked > 20);
  }

  void installedBinaryCapturesFitsAndReconstructs() {
    QCOMPARE(jsonOf(skinstudio({"--version", "--json"}))["version"].toString(),
             QString(SKIN_VERSION));
    // A session with the built-in emulated rig: libgphoto2's PTP/IP driver and the LED
    // emulator, as an operator's first run without hardware.
    const QString session = workPath("session");
    const QJsonObject capture =
        jsonOf(skinstudio({"capture", "session", "-o", session, "--emulate-count", "2",
                           "--emulate-size", "96x64", "--subject", "package-test", "--json"}));
    QCOMPARE(capture["state"].toString(), QString("complete"));
    QVERIFY(QFile::exists(session + "/session.json"));
    // A headless fit of the rig's two shots of a simulated patch against a small LUT.
    const QString shots = workPath("shots");
    QCOMPARE(skinstudio(
                 {"simulate", "capture-pair", "--subject", "patch", "--size", "48x32", "-o", shots})
                 .exitCode,
             0);
    const QString lut = workPath("led.skinlut");
    QCOMPARE(
        skinstudio({"lut", "build", "--condition", "led-sphere", "--bins", "32,4,32,2", "-o", lut})
            .exitCode,
        0);
    const QString maps = workPath("maps.exr");
    const QJsonObject fit = jsonOf(skinstudio({"fit", "--broadband", shots + "/broadband.exr",
                                               "--blue-mix", shots + "/blue-mix.exr", "--lut", lut,
                                               "--white-level", "0.8", "-o", maps, "--json"}));
    QCOMPARE(fit["fitted"].toInt(), 48 * 32);
    QVERIFY(fit["residual_delta_e00"].toObject()["median"].toDouble() < 1.0);
    const QString png = workPath("d65.png");
    QCOMPARE(skinstudio({"reconstruct", maps, "--illuminant", "D65", "-o", png}).exitCode, 0);
    QCOMPARE(QImage(png).size(), QSize(48, 32));
    // The GUI as the desktop entry starts it for a file (Exec=skinstudio gui %f), offscreen.
    const QString screenshot = workPath("gui.png");
    const QJsonObject gui = jsonOf(
        skinstudio({"gui", maps, "--screenshot", screenshot, "--size", "1280x960", "--json"}));
    QCOMPARE(QImage(screenshot).size(), QSize(1280, 960));
    QVERIFY(gui["maps"].toString().endsWith("maps.exr"));
    // A capture session, opened by its session.json, shows in the Capture workspace.
    const QJsonObject sessionGui =
        jsonOf(skinstudio({"gui", session + "/session.json", "--screenshot",
                           workPath("session.png"), "--size", "1280x960", "--json"}));
    QCOMPARE(sessionGui["view"].toString(), QString("capture"));
    QVERIFY(QFile::exists(workPath("session.png")));

    // The package's MIME types recognise these files by content, as the desktop does once dpkg's
    // trigger has merged them into the system's database: the same database is built here from
    // shared-mime-info's definitions and the package's, and asked through Qt and through GIO.
    const QString share = workPath("mime-db");
    QVERIFY(QDir().mkpath(share + "/mime/packages"));
    QVERIFY(QFile::copy("/usr/share/mime/packages/freedesktop.org.xml",
                        share + "/mime/packages/freedesktop.org.xml"));
    QVERIFY(QFile::copy(installed("share/mime/packages/" + kAppId + ".xml"),
                        share + "/mime/packages/" + kAppId + ".xml"));
    QCOMPARE(runProgram("update-mime-database", {share + "/mime"}).exitCode, 0);
    QProcessEnvironment mimeEnv = env_;
    mimeEnv.insert("XDG_DATA_DIRS", share);
    qputenv("XDG_DATA_DIRS", share.toUtf8());
    qputenv("XDG_DATA_HOME", workPath("data").toUtf8());
    QMimeDatabase db;
    const QList<std::pair<QString, QString>> expected = {
        {maps, "application/x-skinstudio-maps"},
        {session + "/session.json", "application/x-skinstudio-session"},
        {shots + "/broadband.exr", "image/x-exr"},
        {shots + "/manifest.json", "application/json"}};
    for (const auto& [file, type] : expected) {
      QCOMPARE(db.mimeTypeForFile(file).name(), type);
      const Run gio = runProgram("gio", {"info", "-a", "standard::content-type", file}, mimeEnv);
      QVERIFY2(gio.out.contains("standard::content-type: " + type.toUtf8() + "\n"),
               gio.out.constData());
    }
  }
};

QTEST_GUILESS_MAIN(PackageTest)
#include "test_package.moc"

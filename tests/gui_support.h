#pragma once
// Helpers shared by the GUI tests.
#include <QCoreApplication>
#include <QImage>
#include <QSet>
#include <QTemporaryDir>

namespace skin::test {

// Settings, data and caches inside `home` (the test's temporary folder), under a test
// application name: nothing from the user's or an earlier run leaks in.
inline void usePrivateFolders(const QTemporaryDir& home) {
  for (const char* v : {"XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME"})
    qputenv(v, home.filePath(v).toUtf8());
  QCoreApplication::setOrganizationName("skinstudio-test");
  QCoreApplication::setApplicationName("skinstudio-test");
}

// Distinct colours in a grab (every second pixel): a blank or single-colour view has very few.
inline int distinctColours(const QImage& img) {
  QSet<QRgb> seen;
  for (int y = 0; y < img.height(); y += 2)
    for (int x = 0; x < img.width(); x += 2) seen.insert(img.pixel(x, y));
  return static_cast<int>(seen.size());
}

}  // namespace skin::test

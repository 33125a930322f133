#pragma once
// Helpers shared by the GUI tests.
#include <QImage>
#include <QSet>

namespace skin::test {

// Distinct colours in a grab (every second pixel): a blank or single-colour view has very few.
inline int distinctColours(const QImage& img) {
  QSet<QRgb> seen;
  for (int y = 0; y < img.height(); y += 2)
    for (int x = 0; x < img.width(); x += 2) seen.insert(img.pixel(x, y));
  return static_cast<int>(seen.size());
}

}  // namespace skin::test

#pragma once
// Turning maps and linear images into what the views draw: a scalar channel through a colormap
// over a chosen range, a linear sRGB image through exposure and gamma; the range helpers; the
// legend and histogram widgets that go with a map.
#include <QImage>
#include <QWidget>
#include <vector>

#include "core/color/colormap.h"
#include "core/io/image_io.h"

namespace skin::ui {

struct ValueRange {
  double lo = 0, hi = 1;
};

// Over finite values where mask > 0.5 (no mask: all): min..max, or the [p, 100 − p] percentiles.
ValueRange autoRange(const std::vector<float>& values, const std::vector<float>* mask);
ValueRange percentileRange(const std::vector<float>& values, const std::vector<float>* mask,
                           double percent);

// Masked-out and non-finite pixels are drawn dark grey.
QImage renderScalar(const std::vector<float>& values, const std::vector<float>* mask, int width,
                    int height, ValueRange range, const Colormap& map);
// Linear sRGB (D65) → display sRGB, after scaling by 2^exposureStops; gamma 1 keeps the sRGB
// curve, other values are applied on top of it.
QImage renderLinearSrgb(const Image& linear, double exposureStops = 0, double gamma = 1);

// A colour bar with the range, the quantity's name and unit.
class ColorLegend : public QWidget {
  Q_OBJECT
 public:
  explicit ColorLegend(QWidget* parent = nullptr);
  void set(const Colormap& map, ValueRange range, const QString& title, const QString& unit);
  QString title() const { return title_; }
  ValueRange range() const { return range_; }

 protected:
  void paintEvent(QPaintEvent*) override;
  QSize sizeHint() const override { return {120, 260}; }

 private:
  const Colormap* map_ = nullptr;
  ValueRange range_;
  QString title_, unit_;
};

// Counts of the values in the range, with the colormap under the bars.
class Histogram : public QWidget {
  Q_OBJECT
 public:
  explicit Histogram(QWidget* parent = nullptr);
  void set(const std::vector<float>& values, const std::vector<float>* mask, ValueRange range,
           const Colormap& map, int bins = 64);
  const std::vector<std::size_t>& counts() const { return counts_; }

 protected:
  void paintEvent(QPaintEvent*) override;
  QSize sizeHint() const override { return {260, 110}; }

 private:
  std::vector<std::size_t> counts_;
  const Colormap* map_ = nullptr;
  ValueRange range_;
};

}  // namespace skin::ui

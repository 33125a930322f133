#include "ui/map_render.h"

#include <QPainter>
#include <algorithm>
#include <cmath>

#include "core/color/conversions.h"
#include "core/jobs/job.h"

namespace skin::ui {

namespace {

// The finite, masked-in values, every `stride`-th pixel.
std::vector<float> usable(const std::vector<float>& values, const std::vector<float>* mask,
                          std::size_t stride = 1) {
  std::vector<float> v;
  v.reserve(values.size() / stride + 1);
  for (std::size_t i = 0; i < values.size(); i += stride)
    if (std::isfinite(values[i]) && (!mask || (*mask)[i] > 0.5f)) v.push_back(values[i]);
  return v;
}

ValueRange widen(ValueRange r) {
  if (!(r.hi > r.lo)) {  // one value: a small range around it, so the map still shows it
    const double pad = std::max(1e-6, std::abs(r.lo) * 0.01);
    r.lo -= pad;
    r.hi += pad;
  }
  return r;
}

}  // namespace

ValueRange autoRange(const std::vector<float>& values, const std::vector<float>* mask) {
  const std::vector<float> v = usable(values, mask);
  if (v.empty()) return {0, 1};
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return widen({*lo, *hi});
}

ValueRange percentileRange(const std::vector<float>& values, const std::vector<float>* mask,
                           double percent) {
  // A display range: on large maps an evenly strided sample of about 2^18 pixels is as good and
  // keeps the UI thread responsive (copying and selecting among 4 M values is not free).
  constexpr std::size_t kSample = std::size_t(1) << 18;
  std::vector<float> v =
      usable(values, mask, values.size() > 2 * kSample ? values.size() / kSample : 1);
  if (v.empty()) return {0, 1};
  percent = std::clamp(percent, 0.0, 50.0);
  auto at = [&](double q) {
    const std::size_t k = static_cast<std::size_t>(std::lround(q * double(v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return double(v[k]);
  };
  const double lo = at(percent / 100), hi = at(1 - percent / 100);
  return widen({lo, hi});
}

QImage renderScalar(const std::vector<float>& values, const std::vector<float>* mask, int width,
                    int height, ValueRange range, const Colormap& map) {
  QImage img(width, height, QImage::Format_RGB32);
  const double span = range.hi - range.lo;
  parallelFor(static_cast<std::size_t>(height), [&](std::size_t y0, std::size_t y1) {
    for (std::size_t y = y0; y < y1; ++y) {
      auto* line = reinterpret_cast<QRgb*>(img.scanLine(static_cast<int>(y)));
      for (int x = 0; x < width; ++x) {
        const std::size_t i = y * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
        const float v = values[i];
        if (!std::isfinite(v) || (mask && (*mask)[i] <= 0.5f)) {
          line[x] = qRgb(48, 48, 48);
          continue;
        }
        const auto& c = map.at((v - range.lo) / span);
        line[x] = qRgb(c[0], c[1], c[2]);
      }
    }
  });
  return img;
}

QImage renderLinearSrgb(const Image& linear, double exposureStops, double gamma) {
  QImage img(linear.width, linear.height, QImage::Format_RGB32);
  const double gain = std::exp2(exposureStops);
  // A table for the sRGB curve: 4096 steps over [0, 1] are finer than 8-bit output.
  std::vector<std::uint8_t> table(4097);
  for (std::size_t k = 0; k < table.size(); ++k) {
    double e = srgbEncode(double(k) / 4096.0);
    if (gamma != 1) e = std::pow(e, 1.0 / gamma);
    table[k] = static_cast<std::uint8_t>(std::lround(std::clamp(e, 0.0, 1.0) * 255));
  }
  const int channels = linear.channels;
  parallelFor(static_cast<std::size_t>(linear.height), [&](std::size_t y0, std::size_t y1) {
    for (std::size_t y = y0; y < y1; ++y) {
      auto* line = reinterpret_cast<QRgb*>(img.scanLine(static_cast<int>(y)));
      for (int x = 0; x < linear.width; ++x) {
        const std::size_t p =
            y * static_cast<std::size_t>(linear.width) + static_cast<std::size_t>(x);
        int c[3];
        for (int k = 0; k < 3; ++k) {
          const float v = linear.at(p, std::min(k, channels - 1));
          const double s = std::isfinite(v) ? std::clamp(v * gain, 0.0, 1.0) : 0.0;
          c[k] = table[static_cast<std::size_t>(s * 4096.0)];
        }
        line[x] = qRgb(c[0], c[1], c[2]);
      }
    }
  });
  return img;
}

ColorLegend::ColorLegend(QWidget* parent) : QWidget(parent) {
  setMinimumWidth(120);
}

void ColorLegend::set(const Colormap& map, ValueRange range, const QString& title,
                      const QString& unit) {
  map_ = &map;
  range_ = range;
  title_ = title;
  unit_ = unit;
  update();
}

void ColorLegend::paintEvent(QPaintEvent*) {
  QPainter p(this);
  if (!map_) return;
  const QFontMetrics fm(font());
  const int top = fm.height() * 2 + 6, bottom = height() - fm.height() - 4, barW = 18;
  p.setPen(palette().color(QPalette::WindowText));
  p.drawText(QRect(0, 0, width(), fm.height()), Qt::AlignLeft,
             fm.elidedText(title_, Qt::ElideRight, width()));
  p.drawText(QRect(0, fm.height(), width(), fm.height()), Qt::AlignLeft,
             fm.elidedText(unit_, Qt::ElideRight, width()));
  const int barH = std::max(1, bottom - top);
  for (int y = 0; y < barH; ++y) {
    const auto& c = map_->at(1.0 - double(y) / std::max(1, barH - 1));
    p.setPen(QColor(c[0], c[1], c[2]));
    p.drawLine(4, top + y, 4 + barW, top + y);
  }
  p.setPen(palette().color(QPalette::WindowText));
  p.drawRect(4, top, barW, barH);
  // Five ticks with values.
  for (int k = 0; k <= 4; ++k) {
    const double f = k / 4.0;
    const int y = top + static_cast<int>(std::lround((1 - f) * (barH - 1)));
    p.drawLine(4 + barW, y, 8 + barW, y);
    p.drawText(QPoint(12 + barW, y + fm.ascent() / 2),
               QString::number(range_.lo + f * (range_.hi - range_.lo), 'g', 4));
  }
}

Histogram::Histogram(QWidget* parent) : QWidget(parent) {
  setMinimumHeight(80);
}

void Histogram::set(const std::vector<float>& values, const std::vector<float>* mask,
                    ValueRange range, const Colormap& map, int bins) {
  map_ = &map;
  range_ = range;
  counts_.assign(static_cast<std::size_t>(std::max(1, bins)), 0);
  const double span = range.hi - range.lo;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const float v = values[i];
    if (!std::isfinite(v) || (mask && (*mask)[i] <= 0.5f) || v < range.lo || v > range.hi) continue;
    const auto b = std::min(counts_.size() - 1, static_cast<std::size_t>((v - range.lo) / span *
                                                                         double(counts_.size())));
    ++counts_[b];
  }
  update();
}

void Histogram::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), palette().color(QPalette::Base));
  if (counts_.empty() || !map_) return;
  const std::size_t most = *std::max_element(counts_.begin(), counts_.end());
  if (most == 0) return;
  const double w = double(width()) / double(counts_.size());
  const int h = height() - 8;
  for (std::size_t b = 0; b < counts_.size(); ++b) {
    const auto& c = map_->at((double(b) + 0.5) / double(counts_.size()));
    const double bar = double(h) * double(counts_[b]) / double(most);
    p.fillRect(QRectF(double(b) * w, height() - bar - 4, std::max(1.0, w - 1), bar),
               QColor(c[0], c[1], c[2]));
  }
}

}  // namespace skin::ui

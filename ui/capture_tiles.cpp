#include <QFont>
#include <QHBoxLayout>
#include <QLabel>
#include <QPixmap>
#include <QProgressBar>
#include <QVBoxLayout>
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

#include "core/color/conversions.h"
#include "hardware/capture/exposure.h"
#include "ui/capture_display.h"
#include "ui/capture_workspace.h"

Q_LOGGING_CATEGORY(lcCapture, "skinstudio.capture")

namespace skin::ui {

namespace {

QImage toDisplay(int width, int height, const std::function<void(int, int, float*)>& pixel,
                 bool linear, bool normalise, int maxSide) {
  if (width <= 0 || height <= 0) return {};
  const int step = std::max(1, (std::max(width, height) + maxSide - 1) / maxSide);
  const int w = width / step, h = height / step;
  std::vector<float> rgb(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  std::array<std::vector<float>, 4> samples;  // R, G, B, and the brightest channel
  for (auto& s : samples) s.reserve(rgb.size() / 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float* p = &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                       static_cast<std::size_t>(x)) *
                      3];
      pixel(x * step, y * step, p);
      for (int c = 0; c < 3; ++c) samples[static_cast<std::size_t>(c)].push_back(p[c]);
      samples[3].push_back(std::max({p[0], p[1], p[2]}));
    }
  std::array<float, 3> gain{1, 1, 1};
  if (normalise && !samples[3].empty())
    for (int c = 0; c < 3; ++c) {
      const float top =
          capture::percentile(samples[linear ? static_cast<std::size_t>(c) : 3], 0.99);
      if (top > 1e-4f) gain[static_cast<std::size_t>(c)] = 0.95f / top;
    }
  QImage out(w, h, QImage::Format_RGB888);
  for (int y = 0; y < h; ++y) {
    uchar* line = out.scanLine(y);
    for (int x = 0; x < w * 3; ++x) {
      const float v = rgb[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) * 3 +
                          static_cast<std::size_t>(x)] *
                      gain[static_cast<std::size_t>(x % 3)];
      line[x] = static_cast<uchar>(
          std::lround(255 * (linear ? srgbEncode(std::clamp(static_cast<double>(v), 0.0, 1.0))
                                    : std::clamp(v, 0.0f, 1.0f))));
    }
  }
  return out;
}

}  // namespace

QImage displayOf(const QImage& decoded, bool linear, bool normalise, int maxSide) {
  const QImage rgb = decoded.convertToFormat(QImage::Format_RGB888);
  return toDisplay(
      rgb.width(), rgb.height(),
      [&](int x, int y, float* p) {
        const uchar* s = rgb.constScanLine(y) + 3 * x;
        for (int c = 0; c < 3; ++c) p[c] = s[c] / 255.0f;
      },
      linear, normalise, maxSide);
}

QImage displayOf(const Image& image, bool linear, bool normalise, int maxSide) {
  return toDisplay(
      image.width, image.height,
      [&](int x, int y, float* p) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                              static_cast<std::size_t>(x);
        for (int c = 0; c < 3; ++c) p[c] = image.at(i, std::min(c, image.channels - 1));
      },
      linear, normalise, maxSide);
}

// ---- CameraTile -----------------------------------------------------------------------------

CameraTile::CameraTile(QWidget* parent) : QFrame(parent) {
  setFrameShape(QFrame::StyledPanel);
  name_ = new QLabel(tr("—"), this);
  QFont bold = name_->font();
  bold.setBold(true);
  name_->setFont(bold);
  state_ = new QLabel(this);
  battery_ = new QLabel(this);
  image_ = new QLabel(this);
  image_->setMinimumSize(kTileFrame / 2, kTileFrame / 3);
  image_->setAlignment(Qt::AlignCenter);
  image_->setText(tr("no frame"));
  image_->setStyleSheet("background: #202020; color: #a0a0a0;");
  warningLabel_ = new QLabel(this);
  warningLabel_->setWordWrap(true);
  progress_ = new QProgressBar(this);
  progress_->setMaximumHeight(10);
  progress_->setTextVisible(false);
  progress_->setValue(0);
  auto* top = new QHBoxLayout;
  top->addWidget(name_);
  top->addStretch();
  top->addWidget(battery_);
  top->addWidget(state_);
  auto* v = new QVBoxLayout(this);
  v->setContentsMargins(4, 4, 4, 4);
  v->addLayout(top);
  v->addWidget(image_, 1);
  v->addWidget(progress_);
  v->addWidget(warningLabel_);
}

void CameraTile::setCamera(const QString& name, const QString& detail) {
  name_->setText(name);
  setToolTip(detail);
}

void CameraTile::setState(const QString& state, bool ok) {
  state_->setText(state);
  state_->setStyleSheet(ok ? "color: #2e7d32;" : "color: #c62828; font-weight: bold;");
}

void CameraTile::setBattery(const QString& battery) {
  battery_->setText(battery.isEmpty() ? QString() : tr("battery %1").arg(battery));
}

void CameraTile::setFrame(const QImage& frame) {
  if (frame.isNull()) return;
  image_->setPixmap(QPixmap::fromImage(frame));
  hasFrame_ = true;
}

void CameraTile::setWarning(const QString& warning) {
  warning_ = warning;
  warningLabel_->setText(warning);
  flash(false);
}

void CameraTile::flash(bool on) {
  warningLabel_->setStyleSheet(warning_.isEmpty() ? QString()
                               : on               ? "background: #c62828; color: white;"
                                                  : "color: #c62828;");
}

void CameraTile::setProgress(int done, int total) {
  progress_->setRange(0, std::max(1, total));
  progress_->setValue(std::min(done, std::max(1, total)));
}

}  // namespace skin::ui

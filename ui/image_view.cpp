#include "ui/image_view.h"

#include <QKeyEvent>
#include <QMouseEvent>
#include <QPainter>
#include <QWheelEvent>
#include <algorithm>
#include <cmath>

#include "core/jobs/job.h"

namespace skin::ui {

ImageView::ImageView(QWidget* parent) : QWidget(parent) {
  setMouseTracking(true);
  setFocusPolicy(Qt::StrongFocus);
  setMinimumSize(160, 120);
  setAttribute(Qt::WA_OpaquePaintEvent);
}

void ImageView::setImage(const QImage& a) {
  const bool sameSize = a.size() == a_.size();
  a_ = a;
  if (!sameSize) {
    region_ = {};
    fitted_ = true;
    fitToWindow();
  }
  update();
}

void ImageView::setImageB(const QImage& b) {
  b_ = b;
  update();
}

void ImageView::setMode(Mode m) {
  mode_ = m;
  update();
}

void ImageView::setWipePosition(double f) {
  wipe_ = std::clamp(f, 0.0, 1.0);
  update();
}

void ImageView::setRegion(const QRect& r) {
  region_ = r.intersected(a_.rect());
  update();
}

QPointF ImageView::toWidget(const QPointF& p) const {
  return (p - center_) * scale_ + QPointF(width() / 2.0, height() / 2.0);
}

QPoint ImageView::pixelAt(const QPointF& w) const {
  const QPointF p = (w - QPointF(width() / 2.0, height() / 2.0)) / scale_ + center_;
  return {static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y()))};
}

void ImageView::changed() {
  update();
  emit viewChanged(scale_, center_);
}

void ImageView::setView(double scale, QPointF center) {
  if (scale == scale_ && center == center_) return;
  scale_ = std::clamp(scale, 1.0 / 64, 64.0);
  center_ = center;
  fitted_ = false;
  update();
}

void ImageView::fitToWindow() {
  fitted_ = true;
  if (a_.isNull() || width() <= 0 || height() <= 0) return;
  scale_ = std::min(width() / double(a_.width()), height() / double(a_.height()));
  center_ = QPointF(a_.width() / 2.0, a_.height() / 2.0);
  changed();
}

void ImageView::actualSize() {
  fitted_ = false;
  scale_ = 1;
  changed();
}

void ImageView::zoomBy(double factor) {
  fitted_ = false;
  scale_ = std::clamp(scale_ * factor, 1.0 / 64, 64.0);
  changed();
}

const QImage& ImageView::shrunk(const QImage& source, Shrunk& cache) const {
  if (scale_ >= 1) return source;
  if (cache.key != source.cacheKey() || cache.scale != scale_) {
    cache.key = source.cacheKey();
    cache.scale = scale_;
    // A box filter by the whole factor first, on all cores, then a smooth scale of the small copy.
    const int factor = static_cast<int>(std::floor(1.0 / scale_));
    QImage step = source;
    if (factor >= 2 && source.format() == QImage::Format_RGB32) {
      step = QImage(source.width() / factor, source.height() / factor, QImage::Format_RGB32);
      parallelFor(static_cast<std::size_t>(step.height()), [&](std::size_t y0, std::size_t y1) {
        for (int y = static_cast<int>(y0); y < static_cast<int>(y1); ++y) {
          auto* out = reinterpret_cast<QRgb*>(step.scanLine(y));
          for (int x = 0; x < step.width(); ++x) {
            int r = 0, g = 0, b = 0;
            for (int dy = 0; dy < factor; ++dy) {
              const auto* in = reinterpret_cast<const QRgb*>(source.constScanLine(y * factor + dy));
              for (int dx = 0; dx < factor; ++dx) {
                const QRgb c = in[x * factor + dx];
                r += qRed(c);
                g += qGreen(c);
                b += qBlue(c);
              }
            }
            const int n = factor * factor;
            out[x] = qRgb(r / n, g / n, b / n);
          }
        }
      });
    }
    cache.image = step.scaled(std::max(1, static_cast<int>(std::lround(source.width() * scale_))),
                              std::max(1, static_cast<int>(std::lround(source.height() * scale_))),
                              Qt::IgnoreAspectRatio, Qt::SmoothTransformation);
  }
  return cache.image;
}

void ImageView::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), QColor(40, 40, 40));
  if (a_.isNull()) {
    p.setPen(QColor(160, 160, 160));
    p.drawText(rect(), Qt::AlignCenter, tr("Nothing to show"));
    return;
  }
  // Pixels stay sharp when magnified (they are what users inspect); minified views are smooth.
  const QRectF target(toWidget(QPointF(0, 0)), toWidget(QPointF(a_.width(), a_.height())));
  const bool haveB = !b_.isNull() && b_.size() == a_.size();
  const QImage& a = shrunk(a_, shrunkA_);
  const double k = double(a.width()) / a_.width();  // source pixels per image pixel
  if (mode_ == Mode::B && haveB) {
    p.drawImage(target, shrunk(b_, shrunkB_));
  } else if (mode_ == Mode::Wipe && haveB) {
    const QImage& b = shrunk(b_, shrunkB_);
    const double split = a_.width() * wipe_;
    p.drawImage(QRectF(target.topLeft(), QSizeF(split * scale_, target.height())), a,
                QRectF(0, 0, split * k, a.height()));
    p.drawImage(QRectF(QPointF(target.left() + split * scale_, target.top()),
                       QSizeF((a_.width() - split) * scale_, target.height())),
                b, QRectF(split * k, 0, (a_.width() - split) * k, b.height()));
    const double x = target.left() + split * scale_;
    p.setPen(QPen(QColor(255, 255, 255, 200), 2));
    p.drawLine(QPointF(x, target.top()), QPointF(x, target.bottom()));
  } else {
    p.drawImage(target, a);
  }
  if (!region_.isEmpty()) {
    p.setPen(QPen(QColor(255, 220, 0), 1.5, Qt::DashLine));
    p.setBrush(Qt::NoBrush);
    p.drawRect(QRectF(toWidget(region_.topLeft()),
                      toWidget(QPointF(region_.right() + 1, region_.bottom() + 1))));
  }
}

void ImageView::wheelEvent(QWheelEvent* e) {
  if (a_.isNull()) return;
  // Zoom about the cursor: the image point under it stays put.
  const QPointF at = e->position();
  const QPointF before = (at - QPointF(width() / 2.0, height() / 2.0)) / scale_ + center_;
  const double factor = std::pow(1.0015, e->angleDelta().y());
  scale_ = std::clamp(scale_ * factor, 1.0 / 64, 64.0);
  center_ = before - (at - QPointF(width() / 2.0, height() / 2.0)) / scale_;
  fitted_ = false;
  changed();
}

void ImageView::mousePressEvent(QMouseEvent* e) {
  if (e->button() != Qt::LeftButton || a_.isNull()) return;
  if (e->modifiers() & Qt::ShiftModifier) {
    selecting_ = true;
    selectFrom_ = pixelAt(e->position());
    region_ = {};
  } else if (mode_ == Mode::Wipe &&
             std::abs(e->position().x() - toWidget(QPointF(a_.width() * wipe_, 0)).x()) < 6) {
    wiping_ = true;
  } else {
    panning_ = true;
    dragFrom_ = e->position();
    dragCenter_ = center_;
    setCursor(Qt::ClosedHandCursor);
  }
}

void ImageView::mouseMoveEvent(QMouseEvent* e) {
  const QPoint px = pixelAt(e->position());
  emit hovered(px, a_.rect().contains(px));
  if (panning_) {
    center_ = dragCenter_ - (e->position() - dragFrom_) / scale_;
    fitted_ = false;
    changed();
  } else if (selecting_) {
    region_ = QRect(selectFrom_, px).normalized().intersected(a_.rect());
    update();
  } else if (wiping_) {
    const double x = (e->position().x() - width() / 2.0) / scale_ + center_.x();
    setWipePosition(x / a_.width());
  }
}

void ImageView::mouseReleaseEvent(QMouseEvent*) {
  if (selecting_ && !region_.isEmpty()) emit regionSelected(region_);
  panning_ = selecting_ = wiping_ = false;
  unsetCursor();
}

void ImageView::resizeEvent(QResizeEvent*) {
  if (fitted_) fitToWindow();
}

void ImageView::keyPressEvent(QKeyEvent* e) {
  switch (e->key()) {
    case Qt::Key_F:
      fitToWindow();
      break;
    case Qt::Key_1:
      actualSize();
      break;
    case Qt::Key_Plus:
    case Qt::Key_Equal:
      zoomBy(1.25);
      break;
    case Qt::Key_Minus:
      zoomBy(0.8);
      break;
    default:
      QWidget::keyPressEvent(e);
  }
}

}  // namespace skin::ui

#pragma once
// A zoomable, pannable view of one image, or of two (A/B flip and a wipe), for maps and
// photographs. Wheel zooms about the cursor, dragging pans, Shift+drag draws a region; F fits
// the window, 1 shows pixels 1:1. Two views stay in step through viewChanged/setView.
#include <QImage>
#include <QPointF>
#include <QRect>
#include <QWidget>

namespace skin::ui {

class ImageView : public QWidget {
  Q_OBJECT
 public:
  enum class Mode { A, B, Wipe };  // A or B alone, or A left of the wipe line and B right
  explicit ImageView(QWidget* parent = nullptr);

  void setImage(const QImage& a);   // keeps the view when the size is unchanged
  void setImageB(const QImage& b);  // same size as A, or it is not shown
  void setMode(Mode m);
  Mode mode() const { return mode_; }
  void setWipePosition(double fraction);  // of the image width
  double wipePosition() const { return wipe_; }
  const QImage& image() const { return a_; }
  double scale() const { return scale_; }
  QPointF center() const { return center_; }
  QRect region() const { return region_; }  // image pixels; empty when none is drawn
  void setRegion(const QRect& r);
  // Image pixel under a widget position (may be outside the image).
  QPoint pixelAt(const QPointF& widgetPos) const;

 public slots:
  void setView(double scale, QPointF center);
  void fitToWindow();
  void actualSize();
  void zoomBy(double factor);

 signals:
  void viewChanged(double scale, QPointF center);
  void hovered(QPoint pixel, bool inside);
  void regionSelected(QRect pixels);

 protected:
  void paintEvent(QPaintEvent*) override;
  void wheelEvent(QWheelEvent*) override;
  void mousePressEvent(QMouseEvent*) override;
  void mouseMoveEvent(QMouseEvent*) override;
  void mouseReleaseEvent(QMouseEvent*) override;
  void resizeEvent(QResizeEvent*) override;
  void keyPressEvent(QKeyEvent*) override;
  QSize sizeHint() const override { return {480, 360}; }

 private:
  QPointF toWidget(const QPointF& imagePos) const;
  void changed();
  // Minified views draw a copy shrunk once per zoom level: smooth-scaling a 4 M-pixel image on
  // every paint would cost the UI thread tens of milliseconds.
  struct Shrunk {
    qint64 key = 0;
    double scale = 0;
    QImage image;
  };
  const QImage& shrunk(const QImage& source, Shrunk& cache) const;

  QImage a_, b_;
  Mode mode_ = Mode::A;
  double wipe_ = 0.5;
  double scale_ = 1;
  QPointF center_;      // image coordinates at the widget's centre
  bool fitted_ = true;  // follows the window size until the user zooms or pans
  QPointF dragFrom_;
  QPointF dragCenter_;
  bool panning_ = false, selecting_ = false, wiping_ = false;
  QPoint selectFrom_;
  QRect region_;
  mutable Shrunk shrunkA_, shrunkB_;
};

}  // namespace skin::ui

#pragma once
// Inspect: one parameter map at a time through a perceptual colormap with its legend and range
// (auto, percentile, manual), a probe of every parameter and the residual under the cursor, the
// histogram, and Antera-style statistics of a drawn rectangle.
#include <QWidget>

#include "ui/map_render.h"
#include "ui/session.h"

class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QTableWidget;

namespace skin::ui {

class ImageView;

// Display name and unit of a bundle channel ("Cm" → "melanin Cm", "volume fraction").
QString channelTitle(const std::string& channel);
QString channelUnit(const std::string& channel);

class InspectWorkspace : public QWidget {
  Q_OBJECT
 public:
  InspectWorkspace(Session& session, QWidget* parent = nullptr);

  void setChannel(const QString& channel);
  void setColormap(const QString& name);
  void setRangeMode(const QString& mode);  // "auto" | "percentile" | "manual"
  void setManualRange(double lo, double hi);
  // The probe text for an image pixel (what the probe label shows when the cursor is there).
  QString probeText(QPoint pixel) const;
  void selectRegion(const QRect& pixels);
  QString regionText() const;
  ImageView* view() const { return view_; }
  ColorLegend* legend() const { return legend_; }
  ValueRange range() const { return range_; }

 private:
  void reload();  // the session's maps changed
  void redraw();  // channel, colormap or range changed

  Session& session_;
  ImageView* view_;
  ColorLegend* legend_;
  Histogram* histogram_;
  QComboBox *channel_, *colormap_, *rangeMode_;
  QDoubleSpinBox *lo_, *hi_, *percent_;
  QLabel *probe_, *title_;
  QTableWidget* stats_;
  ValueRange range_;
  QRect region_;
};

}  // namespace skin::ui

#pragma once
// Calibration: a chart photograph with the detected ColorChecker's patches drawn over it; the
// D65 metamer of the rig's LEDs (paper Appendix A) and the light recovered from the chart photo
// (Appendix C), each computed as a job and shown as weights, spectra and per-patch ΔE00.
#include <QWidget>
#include <memory>
#include <optional>

#include "core/calib/chart.h"
#include "core/calib/illuminant.h"
#include "core/calib/metamer.h"
#include "ui/job_queue.h"
#include "ui/session.h"

class QComboBox;
class QLabel;
class QLineEdit;
class QTableWidget;

namespace skin::ui {

class ImageView;

// Spectra as curves over wavelength, each scaled to its own peak.
class SpectrumPlot : public QWidget {
  Q_OBJECT
 public:
  explicit SpectrumPlot(QWidget* parent = nullptr);
  void clear();
  void addCurve(const Spectrum& s, const QColor& colour, const QString& label);
  int curveCount() const { return static_cast<int>(curves_.size()); }

 protected:
  void paintEvent(QPaintEvent*) override;
  QSize sizeHint() const override { return {420, 220}; }

 private:
  struct Curve {
    Spectrum spectrum;
    QColor colour;
    QString label;
  };
  std::vector<Curve> curves_;
};

// The 24 chart patches in their 6 × 4 layout, each with a number under it (ΔE00).
class PatchSwatches : public QWidget {
  Q_OBJECT
 public:
  explicit PatchSwatches(QWidget* parent = nullptr);
  void set(const std::vector<QColor>& colours, const std::vector<double>& values,
           const QString& caption);
  const std::vector<double>& values() const { return values_; }

 protected:
  void paintEvent(QPaintEvent*) override;
  QSize sizeHint() const override { return {420, 200}; }

 private:
  std::vector<QColor> colours_;
  std::vector<double> values_;
  QString caption_;
};

class CalibrationWorkspace : public QWidget {
  Q_OBJECT
 public:
  CalibrationWorkspace(Session& session, JobQueue& jobs, QWidget* parent = nullptr);

  void setChartPhoto(const QString& path);  // queues the detection
  int detectChart();
  int fitMetamer();
  int recoverIlluminant();
  const std::optional<ChartSample>& chart() const { return chart_; }
  const std::optional<MetamerResult>& metamer() const { return metamer_; }
  const std::optional<IlluminantResult>& illuminant() const { return illuminant_; }
  ImageView* view() const { return view_; }

 private:
  void showChart();

  Session& session_;
  JobQueue& jobs_;
  QLineEdit* photo_;
  QComboBox* method_;
  ImageView* view_;
  QLabel *chartInfo_, *metamerInfo_, *illuminantInfo_;
  QTableWidget* weights_;
  SpectrumPlot* spectra_;
  PatchSwatches* swatches_;
  std::shared_ptr<const Image> image_;
  std::optional<ChartSample> chart_;
  std::optional<MetamerResult> metamer_;
  std::optional<IlluminantResult> illuminant_;
};

}  // namespace skin::ui

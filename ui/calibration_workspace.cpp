#include "ui/calibration_workspace.h"

#include <QComboBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QLineEdit>
#include <QPainter>
#include <QPainterPath>
#include <QPushButton>
#include <QTableWidget>
#include <QVBoxLayout>
#include <algorithm>

#include "core/calib/calibration.h"
#include "core/color/colorimetry.h"
#include "core/color/conversions.h"
#include "core/workflows/calibrate_workflow.h"
#include "ui/image_view.h"
#include "ui/map_render.h"

namespace skin::ui {

namespace {

// What a calibration could identify only weakly, under its figures (never a silent result).
QString warningsHtml(const std::vector<std::string>& warnings) {
  QString html;
  for (const auto& w : warnings)
    html += QStringLiteral("<br><b>Warning:</b> ") + QString::fromStdString(w).toHtmlEscaped();
  return html;
}

}  // namespace

SpectrumPlot::SpectrumPlot(QWidget* parent) : QWidget(parent) {
  setMinimumHeight(160);
}

void SpectrumPlot::clear() {
  curves_.clear();
  update();
}

void SpectrumPlot::addCurve(const Spectrum& s, const QColor& colour, const QString& label) {
  curves_.push_back({s, colour, label});
  update();
}

void SpectrumPlot::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), palette().color(QPalette::Base));
  const QFontMetrics fm(font());
  const QRectF plot(40, 8, width() - 50, height() - 16 - fm.height() * 2);
  const double lo = 380, hi = 780;
  p.setPen(palette().color(QPalette::Mid));
  p.drawRect(plot);
  p.setPen(palette().color(QPalette::Text));
  for (int nm = 400; nm <= 760; nm += 60) {
    const double x = plot.left() + (nm - lo) / (hi - lo) * plot.width();
    p.drawLine(QPointF(x, plot.bottom()), QPointF(x, plot.bottom() + 3));
    p.drawText(QPointF(x - fm.horizontalAdvance("000") / 2.0, plot.bottom() + fm.height()),
               QString::number(nm));
  }
  p.drawText(QPointF(4, plot.top() + fm.ascent()), "1");
  p.drawText(QPointF(4, plot.bottom()), "0");
  p.setRenderHint(QPainter::Antialiasing);
  double legendX = plot.left();
  for (const Curve& c : curves_) {
    const auto& v = c.spectrum.values;
    if (v.empty()) continue;
    const double peak = *std::max_element(v.begin(), v.end());
    if (!(peak > 0)) continue;
    QPainterPath path;
    for (std::size_t i = 0; i < v.size(); ++i) {
      const double nm = c.spectrum.grid.at(i);
      const QPointF pt(plot.left() + (nm - lo) / (hi - lo) * plot.width(),
                       plot.bottom() - v[i] / peak * plot.height());
      if (i == 0)
        path.moveTo(pt);
      else
        path.lineTo(pt);
    }
    p.setPen(QPen(c.colour, 1.6));
    p.drawPath(path);
    const double y = height() - 4.0;
    p.drawLine(QPointF(legendX, y - fm.ascent() / 2.0),
               QPointF(legendX + 16, y - fm.ascent() / 2.0));
    p.drawText(QPointF(legendX + 20, y), c.label);
    legendX += 30 + fm.horizontalAdvance(c.label);
  }
}

PatchSwatches::PatchSwatches(QWidget* parent) : QWidget(parent) {
  setMinimumHeight(150);
}

void PatchSwatches::set(const std::vector<QColor>& colours, const std::vector<double>& values,
                        const QString& caption) {
  colours_ = colours;
  values_ = values;
  caption_ = caption;
  update();
}

void PatchSwatches::paintEvent(QPaintEvent*) {
  QPainter p(this);
  if (colours_.size() != 24) return;
  const QFontMetrics fm(font());
  const double cell = std::min((width() - 8) / 6.0, (height() - fm.height() - 8) / 4.0);
  p.drawText(QPointF(4, fm.ascent()), caption_);
  for (int i = 0; i < 24; ++i) {
    const QRectF r(4 + (i % 6) * cell, fm.height() + 4 + (i / 6) * cell, cell - 4, cell - 4);
    p.fillRect(r, colours_[static_cast<std::size_t>(i)]);
    if (static_cast<std::size_t>(i) < values_.size()) {
      const QColor c = colours_[static_cast<std::size_t>(i)];
      p.setPen(c.lightness() > 128 ? Qt::black : Qt::white);
      p.drawText(r, Qt::AlignCenter, QString::number(values_[static_cast<std::size_t>(i)], 'f', 2));
    }
  }
}

namespace {

// The colour of each patch under D65 for display (CIE 1931 2°, display sRGB).
std::vector<QColor> patchColours(const WavelengthGrid& grid) {
  const Colorimeter d65(loadObserver("2", grid), loadIlluminant("D65", grid));
  const Eigen::MatrixXd reflectances = chartReflectances(grid);
  std::vector<QColor> out;
  for (Eigen::Index i = 0; i < reflectances.rows(); ++i) {
    const Eigen::VectorXd row = reflectances.row(i).transpose();
    const Vec3 xyz =
        d65.xyz(std::span<const double>(row.data(), static_cast<std::size_t>(row.size()))) /
        d65.white().y();
    const auto b = toSrgb8(srgbEncode(xyzToLinearSrgb(xyz).cwiseMax(0.0).cwiseMin(1.0)));
    out.emplace_back(b[0], b[1], b[2]);
  }
  return out;
}

// Patch centres from the four outer centres (1, 6, 24, 19), bilinearly.
QPointF patchCentre(const std::array<double, 8>& c, int index) {
  const int row = (index - 1) / 6, col = (index - 1) % 6;
  const double u = col / 5.0, v = row / 3.0;
  const QPointF p1(c[0], c[1]), p6(c[2], c[3]), p24(c[4], c[5]), p19(c[6], c[7]);
  const QPointF top = p1 + u * (p6 - p1), bottom = p19 + u * (p24 - p19);
  return top + v * (bottom - top);
}

}  // namespace

CalibrationWorkspace::CalibrationWorkspace(Session& session, JobQueue& jobs, QWidget* parent)
    : QWidget(parent), session_(session), jobs_(jobs) {
  photo_ = new QLineEdit(this);
  photo_->setPlaceholderText(tr("a photograph of an X-Rite ColorChecker Classic"));
  auto* browse = new QPushButton(tr("Browse…"), this);
  auto* detect = new QPushButton(tr("Detect chart"), this);
  method_ = new QComboBox(this);
  method_->addItem(tr("smooth basis (fast)"), "basis");
  method_->addItem(tr("genetic algorithm (the paper's)"), "ga");
  method_->setCurrentIndex(method_->findData(QString::fromStdString(IlluminantOptions{}.method)));
  auto* metamer = new QPushButton(tr("Fit the D65 metamer"), this);
  metamer->setToolTip(tr("LED weights whose mix looks like D65 to the camera and to the eye"));
  auto* recover = new QPushButton(tr("Recover the chart's light"), this);
  view_ = new ImageView(this);
  chartInfo_ = new QLabel(this);
  chartInfo_->setWordWrap(true);
  metamerInfo_ = new QLabel(this);
  metamerInfo_->setWordWrap(true);
  illuminantInfo_ = new QLabel(this);
  illuminantInfo_->setWordWrap(true);
  weights_ = new QTableWidget(0, 2, this);
  weights_->setHorizontalHeaderLabels({tr("LED"), tr("weight")});
  weights_->horizontalHeader()->setSectionResizeMode(QHeaderView::Stretch);
  weights_->verticalHeader()->hide();
  weights_->setMaximumHeight(190);
  spectra_ = new SpectrumPlot(this);
  swatches_ = new PatchSwatches(this);

  auto* photoRow = new QHBoxLayout;
  photoRow->addWidget(new QLabel(tr("Chart photo"), this));
  photoRow->addWidget(photo_, 1);
  photoRow->addWidget(browse);
  photoRow->addWidget(detect);
  auto* left = new QVBoxLayout;
  left->addLayout(photoRow);
  left->addWidget(view_, 1);
  left->addWidget(chartInfo_);
  auto* actions = new QFormLayout;
  actions->addRow(metamer);
  actions->addRow(tr("Light recovery"), method_);
  actions->addRow(recover);
  auto* right = new QVBoxLayout;
  right->addLayout(actions);
  right->addWidget(metamerInfo_);
  right->addWidget(weights_);
  right->addWidget(illuminantInfo_);
  right->addWidget(spectra_, 1);
  right->addWidget(swatches_, 1);
  auto* h = new QHBoxLayout(this);
  h->addLayout(left, 3);
  h->addLayout(right, 2);

  connect(browse, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getOpenFileName(
        this, tr("Chart photo"), session_.folder(),
        tr("Images (*.exr *.tif *.tiff *.png *.jpg *.jpeg *.cr2);;All files (*)"));
    if (!f.isEmpty()) setChartPhoto(f);
  });
  connect(detect, &QPushButton::clicked, this, [this] { detectChart(); });
  connect(metamer, &QPushButton::clicked, this, [this] { fitMetamer(); });
  connect(recover, &QPushButton::clicked, this, [this] { recoverIlluminant(); });
  connect(&session_, &Session::rigChanged, this, [this] {
    metamer_.reset();
    metamerInfo_->clear();
  });
}

void CalibrationWorkspace::setChartPhoto(const QString& path) {
  photo_->setText(path);
  detectChart();
}

int CalibrationWorkspace::detectChart() {
  const QString path = photo_->text().trimmed();
  if (path.isEmpty()) {
    chartInfo_->setText(tr("Choose a chart photo first."));
    return 0;
  }
  chartInfo_->setText(tr("Looking for the chart…"));
  return jobs_.submit(tr("Detect the chart in %1").arg(QFileInfo(path).fileName()),
                      [this, path](const JobContext&) -> std::function<void()> {
                        Image photo;
                        ChartSample sample = workflows::sampleChartPhoto(path.toStdString(),
                                                                         std::nullopt, {}, &photo);
                        auto image = std::make_shared<const Image>(std::move(photo));
                        return [this, image, sample] {
                          image_ = image;
                          chart_ = sample;
                          showChart();
                        };
                      });
}

void CalibrationWorkspace::showChart() {
  if (!image_ || !chart_) return;
  // Balanced on the white patch (19), so that any chart photo shows neutral and bright enough
  // (the photo is camera RGB; this is for display only).
  const Vec3 white = chart_->patches[18].rgb;
  Image balanced = *image_;
  const int channels = balanced.channels;
  for (std::size_t i = 0; i < balanced.pixels.size(); ++i) {
    const int c = std::min(2, static_cast<int>(i % static_cast<std::size_t>(channels)));
    balanced.pixels[i] *= static_cast<float>(0.9 / std::max(1e-6, white[c]));
  }
  QImage shown = renderLinearSrgb(balanced);
  QPainter p(&shown);
  p.setRenderHint(QPainter::Antialiasing);
  const QPointF p1 = patchCentre(chart_->corners, 1), p2 = patchCentre(chart_->corners, 2);
  const double pitch = std::hypot(p2.x() - p1.x(), p2.y() - p1.y());
  for (const ChartPatch& patch : chart_->patches) {
    const QPointF c = patchCentre(chart_->corners, patch.index);
    p.setPen(QPen(patch.saturated ? QColor(255, 40, 40) : QColor(255, 230, 0), 2));
    p.drawRect(QRectF(c - QPointF(pitch / 4, pitch / 4), QSizeF(pitch / 2, pitch / 2)));
    p.drawText(c + QPointF(-pitch / 4, -pitch / 4 - 2), QString::number(patch.index));
  }
  p.end();
  view_->setImage(shown);
  chartInfo_->setText(tr("Chart found (%1): 24 patches sampled, %2 saturated. Boxes show the "
                         "sampled inner areas.")
                          .arg(QString::fromStdString(chart_->method))
                          .arg(chart_->saturatedCount()));
}

int CalibrationWorkspace::fitMetamer() {
  const auto rig = session_.rig();
  metamerInfo_->setText(tr("Fitting the metamer…"));
  return jobs_.submit(
      tr("Fit the D65 metamer"), [this, rig](const JobContext& ctx) -> std::function<void()> {
        workflows::CalibrateMetamerOptions o;
        o.rankSubsets = false;  // the workspace shows the one fit
        MetamerResult r = workflows::calibrateMetamer(*rig, o, ctx).metamer;
        return [this, r] {
          metamer_ = r;
          weights_->setRowCount(static_cast<int>(r.weights.size()));
          int row = 0;
          for (const auto& [led, w] : r.weights) {
            weights_->setItem(row, 0, new QTableWidgetItem(QString::fromStdString(led)));
            weights_->setItem(row++, 1, new QTableWidgetItem(QString::number(w, 'f', 4)));
          }
          metamerInfo_->setText(tr("<b>D65 metamer</b>: chart ΔE00 mean %1, max %2; camera RMS %3; "
                                   "CCT %4 K; %5 of %6 restarts agree.")
                                    .arg(r.meanDeltaE00, 0, 'f', 2)
                                    .arg(r.maxDeltaE00, 0, 'f', 2)
                                    .arg(r.cameraRms, 0, 'g', 3)
                                    .arg(r.cctKelvin, 0, 'f', 0)
                                    .arg(r.startsAgreeing)
                                    .arg(r.starts) +
                                warningsHtml(r.warnings));
          const WavelengthGrid grid = r.spectrum.grid;
          spectra_->clear();
          spectra_->addCurve(loadIlluminant("D65", grid), QColor(90, 90, 90), "D65");
          spectra_->addCurve(r.spectrum, QColor(200, 60, 30), tr("metamer"));
          if (illuminant_)
            spectra_->addCurve(illuminant_->spectrum, QColor(30, 110, 200), tr("recovered"));
          swatches_->set(patchColours(grid), r.deltaE00,
                         tr("ΔE00 per patch, D65 against the metamer"));
        };
      });
}

int CalibrationWorkspace::recoverIlluminant() {
  if (!chart_) {
    illuminantInfo_->setText(tr("Detect the chart first."));
    return 0;
  }
  workflows::CalibrateIlluminantOptions o;
  o.chart = photo_->text().trimmed().toStdString();
  o.sample = chart_;
  o.illuminant.method = method_->currentData().toString().toStdString();
  const auto rig = session_.rig();
  illuminantInfo_->setText(tr("Recovering the light…"));
  return jobs_.submit(
      tr("Recover the chart's light (%1)").arg(QString::fromStdString(o.illuminant.method)),
      [this, rig, o](const JobContext& ctx) -> std::function<void()> {
        IlluminantResult r = workflows::calibrateIlluminant(*rig, o, ctx).result;
        return [this, r] {
          illuminant_ = r;
          illuminantInfo_->setText(
              tr("<b>Recovered light</b> (%1, camera %2): RMS residual %3; %4 "
                 "spectral components determinable at 1 %.")
                  .arg(QString::fromStdString(r.method), QString::fromStdString(r.camera))
                  .arg(r.rmsResidual, 0, 'g', 3)
                  .arg(r.determinableAt1Percent) +
              warningsHtml(r.warnings));
          spectra_->clear();
          spectra_->addCurve(loadIlluminant("D65", r.spectrum.grid), QColor(90, 90, 90), "D65");
          if (metamer_) spectra_->addCurve(metamer_->spectrum, QColor(200, 60, 30), tr("metamer"));
          spectra_->addCurve(r.spectrum, QColor(30, 110, 200), tr("recovered"));
        };
      });
}

}  // namespace skin::ui

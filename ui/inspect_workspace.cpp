#include "ui/inspect_workspace.h"

#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileInfo>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QPushButton>
#include <QSignalBlocker>
#include <QTableWidget>
#include <QVBoxLayout>
#include <cmath>

#include "core/fit/antera.h"
#include "ui/image_view.h"

namespace skin::ui {

QString channelTitle(const std::string& c) {
  if (c == "Cm") return QObject::tr("melanin Cm");
  if (c == "betam") return QObject::tr("melanin blend βm");
  if (c == "Ch") return QObject::tr("haemoglobin Ch");
  if (c == "Che") return QObject::tr("epidermal haemoglobin Che");
  if (c == "Che_total") return QObject::tr("epidermal haemoglobin Che·Ch");
  if (c == "residual_dE") return QObject::tr("fit residual");
  return QString::fromStdString(c);
}

QString channelUnit(const std::string& c) {
  if (c == "Cm" || c == "Ch" || c == "Che_total") return QObject::tr("volume fraction");
  if (c == "betam") return QObject::tr("eumelanin fraction");
  if (c == "Che") return QObject::tr("fraction of Ch");
  if (c == "residual_dE") return QObject::tr("ΔE00");
  return {};
}

InspectWorkspace::InspectWorkspace(Session& session, QWidget* parent)
    : QWidget(parent), session_(session) {
  view_ = new ImageView(this);
  legend_ = new ColorLegend(this);
  histogram_ = new Histogram(this);
  channel_ = new QComboBox(this);
  colormap_ = new QComboBox(this);
  for (const Colormap& m : builtinColormaps())
    colormap_->addItem(QString::fromStdString(m.name), QString::fromStdString(m.name));
  colormap_->setToolTip(tr("lagoon, ember and dusk are sequential; balance is diverging"));
  rangeMode_ = new QComboBox(this);
  rangeMode_->addItem(tr("auto (min–max)"), "auto");
  rangeMode_->addItem(tr("percentile"), "percentile");
  rangeMode_->addItem(tr("manual"), "manual");
  rangeMode_->setCurrentIndex(1);
  percent_ = new QDoubleSpinBox(this);
  percent_->setRange(0, 25);
  percent_->setValue(1);
  percent_->setSuffix(" %");
  lo_ = new QDoubleSpinBox(this);
  hi_ = new QDoubleSpinBox(this);
  for (QDoubleSpinBox* s : {lo_, hi_}) {
    s->setRange(-1e6, 1e6);
    s->setDecimals(5);
    s->setSingleStep(0.01);
  }
  probe_ = new QLabel(this);
  probe_->setTextFormat(Qt::RichText);
  probe_->setMinimumWidth(220);
  title_ = new QLabel(this);
  title_->setWordWrap(true);
  stats_ = new QTableWidget(0, 6, this);
  stats_->setHorizontalHeaderLabels({tr("map"), tr("mean"), tr("std (variation)"),
                                     tr("relative variation"), tr("min"), tr("max")});
  stats_->horizontalHeader()->setSectionResizeMode(QHeaderView::Stretch);
  stats_->setToolTip(
      tr("Antera-style statistics: variation is the standard deviation, relative "
         "variation the standard deviation over the mean"));
  stats_->verticalHeader()->hide();
  stats_->setMaximumHeight(170);
  auto* fit = new QPushButton(tr("Fit (F)"), this);
  auto* oneToOne = new QPushButton(tr("1:1"), this);

  auto* controls = new QFormLayout;
  controls->addRow(tr("Map"), channel_);
  controls->addRow(tr("Colormap"), colormap_);
  controls->addRow(tr("Range"), rangeMode_);
  controls->addRow(tr("Clip"), percent_);
  controls->addRow(tr("Low"), lo_);
  controls->addRow(tr("High"), hi_);
  auto* zoom = new QHBoxLayout;
  zoom->addWidget(fit);
  zoom->addWidget(oneToOne);
  auto* side = new QVBoxLayout;
  side->addLayout(controls);
  side->addLayout(zoom);
  side->addWidget(new QLabel(tr("<b>Under the cursor</b>"), this));
  side->addWidget(probe_);
  side->addWidget(new QLabel(tr("<b>Histogram</b> (of the displayed range)"), this));
  side->addWidget(histogram_);
  side->addStretch();
  auto* centre = new QVBoxLayout;
  centre->addWidget(title_);
  auto* viewRow = new QHBoxLayout;
  viewRow->addWidget(view_, 1);
  viewRow->addWidget(legend_);
  centre->addLayout(viewRow, 1);
  centre->addWidget(new QLabel(tr("<b>Region</b> (Shift+drag on the map)"), this));
  centre->addWidget(stats_);
  auto* h = new QHBoxLayout(this);
  h->addLayout(centre, 1);
  h->addLayout(side);

  connect(channel_, &QComboBox::currentIndexChanged, this, [this] { redraw(); });
  connect(colormap_, &QComboBox::currentIndexChanged, this, [this] { redraw(); });
  connect(rangeMode_, &QComboBox::currentIndexChanged, this, [this] { redraw(); });
  connect(percent_, &QDoubleSpinBox::valueChanged, this, [this] { redraw(); });
  for (QDoubleSpinBox* s : {lo_, hi_})
    connect(s, &QDoubleSpinBox::valueChanged, this, [this] {
      if (rangeMode_->currentData().toString() == "manual") redraw();
    });
  connect(fit, &QPushButton::clicked, view_, &ImageView::fitToWindow);
  connect(oneToOne, &QPushButton::clicked, view_, &ImageView::actualSize);
  connect(view_, &ImageView::hovered, this,
          [this](QPoint p, bool inside) { probe_->setText(inside ? probeText(p) : QString()); });
  connect(view_, &ImageView::regionSelected, this, [this](QRect r) { selectRegion(r); });
  connect(&session_, &Session::mapsChanged, this, [this] { reload(); });
  reload();
}

void InspectWorkspace::reload() {
  const auto maps = session_.maps();
  const QString current = channel_->currentData().toString();
  {
    const QSignalBlocker block(channel_);
    channel_->clear();
    if (maps)
      for (const auto& [name, values] : maps->channels)
        if (name != "mask") channel_->addItem(channelTitle(name), QString::fromStdString(name));
    const int keep = channel_->findData(current.isEmpty() ? QString("Cm") : current);
    channel_->setCurrentIndex(keep >= 0 ? keep : 0);
  }
  region_ = {};
  stats_->setRowCount(0);
  title_->setText(
      maps ? QString("<b>%1</b> — %2×%3, %4 fitted pixels")
                 .arg(QFileInfo(session_.mapsPath()).fileName())
                 .arg(maps->width)
                 .arg(maps->height)
                 .arg(std::count_if(maps->channel("mask").begin(), maps->channel("mask").end(),
                                    [](float m) { return m > 0.5f; }))
           : tr("No maps open: fit a capture, open a map bundle (.exr), or open the "
                "demo."));
  redraw();
}

void InspectWorkspace::redraw() {
  const auto maps = session_.maps();
  if (!maps || channel_->count() == 0) {
    view_->setImage({});
    return;
  }
  const std::string ch = channel_->currentData().toString().toStdString();
  const auto& values = maps->channel(ch);
  const auto* mask = &maps->channel("mask");
  const QString mode = rangeMode_->currentData().toString();
  percent_->setEnabled(mode == "percentile");
  lo_->setEnabled(mode == "manual");
  hi_->setEnabled(mode == "manual");
  if (mode == "auto") range_ = autoRange(values, mask);
  if (mode == "percentile") range_ = percentileRange(values, mask, percent_->value());
  if (mode == "manual") range_ = {lo_->value(), hi_->value()};
  if (mode != "manual") {
    const QSignalBlocker a(lo_), b(hi_);
    lo_->setValue(range_.lo);
    hi_->setValue(range_.hi);
  }
  if (!(range_.hi > range_.lo)) range_.hi = range_.lo + 1e-6;
  const Colormap& map = findColormap(colormap_->currentData().toString().toStdString());
  view_->setImage(renderScalar(values, mask, maps->width, maps->height, range_, map));
  legend_->set(map, range_, channelTitle(ch), channelUnit(ch));
  histogram_->set(values, mask, range_, map);
}

QString InspectWorkspace::probeText(QPoint p) const {
  const auto maps = session_.maps();
  if (!maps || p.x() < 0 || p.y() < 0 || p.x() >= maps->width || p.y() >= maps->height) return {};
  const std::size_t i = static_cast<std::size_t>(p.y()) * static_cast<std::size_t>(maps->width) +
                        static_cast<std::size_t>(p.x());
  QString text = QString("x %1, y %2").arg(p.x()).arg(p.y());
  if (maps->channel("mask")[i] <= 0.5f) return text + tr("<br>not fitted (masked)");
  for (const char* c : {"Cm", "betam", "Ch", "Che", "Che_total", "residual_dE"})
    text += QString("<br>%1: <b>%2</b>").arg(channelTitle(c)).arg(maps->channel(c)[i], 0, 'g', 5);
  return text;
}

void InspectWorkspace::selectRegion(const QRect& r) {
  const auto maps = session_.maps();
  if (!maps) return;
  region_ = r;
  view_->setRegion(r);
  const std::vector<std::string> rows = {"Cm", "betam", "Ch", "Che", "Che_total", "residual_dE"};
  stats_->setRowCount(static_cast<int>(rows.size()));
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const RegionStats s = regionStats(*maps, rows[k], r.x(), r.y(), r.width(), r.height());
    const int row = static_cast<int>(k);
    stats_->setItem(row, 0, new QTableWidgetItem(channelTitle(rows[k])));
    const double cells[] = {s.mean, s.stddev, s.relativeVariation, s.min, s.max};
    for (int c = 0; c < 5; ++c)
      stats_->setItem(row, c + 1,
                      new QTableWidgetItem(s.pixels ? QString::number(cells[c], 'g', 4) : "—"));
  }
}

QString InspectWorkspace::regionText() const {
  QStringList lines;
  for (int r = 0; r < stats_->rowCount(); ++r) {
    QStringList cells;
    for (int c = 0; c < stats_->columnCount(); ++c)
      cells << (stats_->item(r, c) ? stats_->item(r, c)->text() : QString());
    lines << cells.join('\t');
  }
  return lines.join('\n');
}

void InspectWorkspace::setChannel(const QString& c) {
  channel_->setCurrentIndex(std::max(0, channel_->findData(c)));
}
void InspectWorkspace::setColormap(const QString& n) {
  colormap_->setCurrentIndex(std::max(0, colormap_->findData(n)));
}
void InspectWorkspace::setRangeMode(const QString& m) {
  rangeMode_->setCurrentIndex(std::max(0, rangeMode_->findData(m)));
}
void InspectWorkspace::setManualRange(double lo, double hi) {
  setRangeMode("manual");
  lo_->setValue(lo);
  hi_->setValue(hi);
  redraw();
}

}  // namespace skin::ui

#include "ui/antera_workspace.h"

#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QVBoxLayout>

#include "core/workflows/antera_workflow.h"
#include "ui/file_field.h"
#include "ui/fit_workspace.h"

namespace skin::ui {

AnteraWorkspace::ScalarRow AnteraWorkspace::scalarRow(const QString& role) {
  ScalarRow r;
  r.file = new QLineEdit(this);
  r.file->setPlaceholderText(tr("the %1 map image").arg(role));
  r.storage = new QComboBox(this);
  r.storage->addItem(tr("grayscale"), "gray");
  r.storage->addItem(tr("false colour: jet"), "jet");
  r.storage->addItem(tr("false colour: colormap file (CSV)"), "file");
  r.colormapFile = new QLineEdit(this);
  r.colormapFile->setPlaceholderText(tr("index,r,g,b rows, first = the colour of the minimum"));
  r.colormapFile->setEnabled(false);
  r.min = new QDoubleSpinBox(this);
  r.max = new QDoubleSpinBox(this);
  for (QDoubleSpinBox* s : {r.min, r.max}) {
    s->setRange(-1e6, 1e6);
    s->setDecimals(4);
  }
  r.min->setValue(ScalarMapSpec{}.min);
  r.max->setValue(ScalarMapSpec{}.max);
  QComboBox* storage = r.storage;
  QLineEdit* file = r.colormapFile;
  connect(storage, &QComboBox::currentIndexChanged, this,
          [storage, file] { file->setEnabled(storage->currentData().toString() == "file"); });
  return r;
}

AnteraWorkspace::AnteraWorkspace(Session& session, JobQueue& jobs, QWidget* parent)
    : QWidget(parent), session_(session), jobs_(jobs) {
  albedo_ = new QLineEdit(this);
  albedo_->setPlaceholderText(tr("the albedo (colour) image"));
  height_ = new QLineEdit(this);
  height_->setPlaceholderText(tr("optional: a height-map image or an OBJ mesh"));
  pigmentation_ = scalarRow(tr("pigmentation"));
  redness_ = scalarRow(tr("redness"));
  albedoEncoding_ = new QComboBox(this);
  albedoEncoding_->addItem(tr("sRGB-encoded (as exported)"), "srgb");
  albedoEncoding_->addItem(tr("linear"), "linear");
  // The form starts at the options' defaults.
  const workflows::AnteraImportOptions defaults;
  albedoEncoding_->setCurrentIndex(albedoEncoding_->findData(
      QString::fromUtf8(inputEncodingName(defaults.inputs.albedoEncoding).data())));
  pitch_ = new QDoubleSpinBox(this);
  pitch_->setRange(0.001, 10);
  pitch_->setDecimals(3);
  pitch_->setValue(defaults.inputs.pitchMm);
  pitch_->setSuffix(" mm");
  heightScale_ = new QDoubleSpinBox(this);
  heightScale_->setRange(1e-6, 1e6);
  heightScale_->setDecimals(4);
  heightScale_->setValue(defaults.inputs.heightScale);
  mode_ = new QComboBox(this);
  mode_->addItem(tr("augmented: Cm, Ch from the device maps, βm, Che searched (paper §5.1)"),
                 "augmented");
  mode_->addItem(tr("albedo only: all four fitted on the albedo (for comparison)"), "albedo-only");
  mode_->setCurrentIndex(mode_->findData(QString::fromUtf8(anteraModeName(defaults.mode).data())));
  preset_ = new QComboBox(this);
  for (const FitPreset& p : fitPresets()) preset_->addItem(p.name, p.name);
  preset_->setCurrentIndex(1);
  status_ = new QLabel(this);
  status_->setWordWrap(true);
  remap_ = new QLabel(this);
  remap_->setWordWrap(true);
  remap_->setTextInteractionFlags(Qt::TextSelectableByMouse);

  auto* find = new QPushButton(tr("Find files in a folder…"), this);
  auto* files = new QGroupBox(tr("1. Files and their roles"), this);
  auto* filesForm = new QFormLayout(files);
  filesForm->addRow(find);
  filesForm->addRow(tr("Albedo"), fileField(albedo_, files));
  filesForm->addRow(tr("Albedo encoding"), albedoEncoding_);
  filesForm->addRow(tr("Pigmentation (melanin)"), fileField(pigmentation_.file, files));
  filesForm->addRow(tr("Redness (haemoglobin)"), fileField(redness_.file, files));
  filesForm->addRow(tr("3D (optional)"), fileField(height_, files));
  auto* storage = new QGroupBox(tr("2. How the scalar maps are stored"), this);
  auto* storageForm = new QFormLayout(storage);
  for (auto [name, row] :
       {std::pair{tr("Pigmentation"), &pigmentation_}, std::pair{tr("Redness"), &redness_}}) {
    auto* line = new QWidget(storage);
    auto* h = new QHBoxLayout(line);
    h->setContentsMargins(0, 0, 0, 0);
    h->addWidget(row->storage);
    h->addWidget(row->colormapFile, 1);
    h->addWidget(new QLabel(tr("from"), line));
    h->addWidget(row->min);
    h->addWidget(new QLabel(tr("to"), line));
    h->addWidget(row->max);
    storageForm->addRow(name, line);
  }
  storageForm->addRow(tr("Pixel pitch"), pitch_);
  storageForm->addRow(tr("Height scale (to mm)"), heightScale_);
  auto* run = new QGroupBox(tr("3. Import"), this);
  auto* runForm = new QFormLayout(run);
  runForm->addRow(tr("Mode"), mode_);
  runForm->addRow(tr("LUT quality"), preset_);
  auto* importButton = new QPushButton(tr("Import"), run);
  runForm->addRow(importButton);
  runForm->addRow(status_);
  runForm->addRow(remap_);
  auto* v = new QVBoxLayout(this);
  auto* title = new QLabel(tr("<h2>Antera</h2>Bring a Miravex Antera 3D export into the model: "
                              "its pigmentation and redness maps are rescaled to the mean and "
                              "spread of a fit of its albedo (paper §5.1)."),
                           this);
  title->setWordWrap(true);
  v->addWidget(title);
  v->addWidget(files);
  v->addWidget(storage);
  v->addWidget(run);
  v->addStretch();

  connect(find, &QPushButton::clicked, this, [this] {
    const QString d =
        QFileDialog::getExistingDirectory(this, tr("Antera export"), session_.folder());
    if (!d.isEmpty()) status_->setText(findFiles(d));
  });
  connect(importButton, &QPushButton::clicked, this, [this] { startImport(); });
  connect(&jobs_, &JobQueue::finished, this, [this](int id, bool ok, const QString& error) {
    if (id == lastImport_ && !ok)
      status_->setText(error.isEmpty() ? tr("Import cancelled; nothing was written.")
                                       : tr("The import failed: %1").arg(error));
  });
}

QString AnteraWorkspace::findFiles(const QString& folder) {
  try {
    setInputs(findAnteraFiles(folder.toStdString()));
    if (session_.folder().isEmpty()) session_.setFolder(folder);
    return {};
  } catch (const std::exception& e) {
    return QString::fromUtf8(e.what());
  }
}

void AnteraWorkspace::setSpec(ScalarRow& r, const ScalarMapSpec& s) {
  r.file->setText(QString::fromStdString(s.path));
  const QString map = QString::fromStdString(s.colormap);
  const int known = r.storage->findData(map);
  r.storage->setCurrentIndex(known >= 0 ? known : 2);
  r.colormapFile->setText(known >= 0 ? QString() : map);
  r.min->setValue(s.min);
  r.max->setValue(s.max);
}

ScalarMapSpec AnteraWorkspace::spec(const ScalarRow& r) const {
  ScalarMapSpec s;
  s.path = r.file->text().trimmed().toStdString();
  const QString storage = r.storage->currentData().toString();
  s.colormap = (storage == "file" ? r.colormapFile->text().trimmed() : storage).toStdString();
  s.min = r.min->value();
  s.max = r.max->value();
  return s;
}

void AnteraWorkspace::setInputs(const AnteraInputs& in) {
  albedo_->setText(QString::fromStdString(in.albedo));
  setSpec(pigmentation_, in.pigmentation);
  setSpec(redness_, in.redness);
  height_->setText(in.height ? QString::fromStdString(*in.height) : QString());
  heightScale_->setValue(in.heightScale);
  pitch_->setValue(in.pitchMm);
  albedoEncoding_->setCurrentIndex(std::max(0, albedoEncoding_->findData(QString::fromUtf8(
                                                   inputEncodingName(in.albedoEncoding).data()))));
}

AnteraInputs AnteraWorkspace::inputs() const {
  AnteraInputs in;
  in.albedo = albedo_->text().trimmed().toStdString();
  in.pigmentation = spec(pigmentation_);
  in.redness = spec(redness_);
  if (!height_->text().trimmed().isEmpty()) in.height = height_->text().trimmed().toStdString();
  in.heightScale = heightScale_->value();
  in.pitchMm = pitch_->value();
  in.albedoEncoding = parseInputEncoding(albedoEncoding_->currentData().toString().toStdString());
  return in;
}

void AnteraWorkspace::setMode(const QString& m) {
  mode_->setCurrentIndex(std::max(0, mode_->findData(m)));
}
void AnteraWorkspace::setPreset(const QString& p) {
  preset_->setCurrentIndex(std::max(0, preset_->findData(p)));
}

QString AnteraWorkspace::remapText() const {
  return remap_->text();
}

int AnteraWorkspace::startImport() {
  const AnteraInputs in = inputs();
  if (in.albedo.empty() || in.pigmentation.path.empty() || in.redness.path.empty()) {
    status_->setText(tr("Assign the albedo, pigmentation and redness files first."));
    return 0;
  }
  for (const ScalarMapSpec* s : {&in.pigmentation, &in.redness})
    if (!(s->max > s->min)) {
      status_->setText(tr("%1: the value range must have its maximum above its minimum.")
                           .arg(QString::fromStdString(s->path)));
      return 0;
    }
  if (session_.folder().isEmpty())
    session_.setFolder(QFileInfo(QString::fromStdString(in.albedo)).absolutePath());
  const AnteraMode mode = parseAnteraMode(mode_->currentData().toString().toStdString());
  std::array<int, 4> bins{};
  const std::string presetName = preset_->currentData().toString().toStdString();
  for (const FitPreset& p : fitPresets())
    if (p.name == preset_->currentData().toString()) bins = p.bins;
  const QString out = session_.newFileName("antera", "exr");
  Session* session = &session_;
  const auto rig = session_.rig();
  status_->setText(tr("Queued: %1").arg(out));
  remap_->clear();
  lastImport_ = jobs_.submit(
      tr("Import Antera %1").arg(QFileInfo(QString::fromStdString(in.albedo)).fileName()),
      [=, this](const JobContext& ctx) -> std::function<void()> {
        workflows::AnteraImportOptions w;
        w.inputs = in;
        w.mode = mode;
        w.output = out.toStdString();  // a new name: never replaces a file
        w.model = &session->model();
        w.rig = rig.get();
        w.lutProvider = [session, bins, presetName](const std::string& condition,
                                                    const JobContext& c) {
          return workflows::LutWithSource{session->lut(condition, bins, c),
                                          {{"cached", true}, {"preset", presetName}}};
        };
        AnteraResult r = workflows::importAnteraExport(w, ctx).result;
        auto maps = std::make_shared<const MapBundle>(std::move(r.maps));
        const LinearRemap cm = r.cm, ch = r.ch;
        const FitStats stats = r.stats;
        return [=, this] {
          session->setMaps(maps, out);
          status_->setText(tr("Imported %1 pixels in %2; saved %3.")
                               .arg(stats.counts.fitted)
                               .arg(formatSeconds(stats.seconds))
                               .arg(out));
          auto line = [](const QString& name, const LinearRemap& m) {
            return tr("%1 = %2 × map %3 %4 (fitted mean %5, std %6; map mean %7, std %8)")
                .arg(name)
                .arg(m.scale, 0, 'g', 4)
                .arg(m.offset < 0 ? "−" : "+")
                .arg(std::abs(m.offset), 0, 'g', 4)
                .arg(m.fittedMean, 0, 'g', 4)
                .arg(m.fittedStd, 0, 'g', 4)
                .arg(m.mapMean, 0, 'g', 4)
                .arg(m.mapStd, 0, 'g', 4);
          };
          remap_->setText(mode == AnteraMode::Augmented
                              ? tr("<b>Remap</b><br>%1<br>%2").arg(line("Cm", cm), line("Ch", ch))
                              : tr("Albedo only: no remap."));
          emit mapsReady(out);
        };
      });
  return lastImport_;
}

}  // namespace skin::ui

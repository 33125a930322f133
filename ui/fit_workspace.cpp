#include "ui/fit_workspace.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QSettings>
#include <QVBoxLayout>

#include "core/fit/accuracy.h"
#include "core/fit/fit.h"
#include "core/nn/cascade.h"
#include "core/sim/capture.h"
#include "core/util/error.h"
#include "core/workflows/fit_workflow.h"
#include "core/workflows/shot_metadata.h"
#include "ui/file_field.h"

namespace skin::ui {

const std::vector<FitPreset>& fitPresets() {
  static const std::vector<FitPreset> presets = {
      {"Draft", {64, 10, 64, 4}}, {"Standard", kDefaultLutBins}, {"Best", {256, 20, 256, 8}}};
  return presets;
}

namespace {

const FitPreset& presetNamed(const QString& name) {
  for (const FitPreset& p : fitPresets())
    if (p.name == name) return p;
  return fitPresets()[1];
}

// Where a preset's measured figures are kept: per model configuration and rig, since both
// change the LUT.
QString settingsKey(const QString& preset, const Session& s) {
  return QString("fit-presets/%1/%2-%3")
      .arg(preset, QString::fromStdString(s.model().config().hash().substr(0, 12)),
           QString::fromStdString(s.rig()->hash().substr(0, 12)));
}

}  // namespace

FitWorkspace::FitWorkspace(Session& session, JobQueue& jobs, QWidget* parent)
    : QWidget(parent), session_(session), jobs_(jobs) {
  const QString images = tr("Images (*.exr *.tif *.tiff *.png *.jpg *.jpeg *.cr2);;All files (*)");
  broadband_ = new QLineEdit(this);
  blueMix_ = new QLineEdit(this);
  mask_ = new QLineEdit(this);
  rig_ = new QLineEdit(this);
  mask_->setPlaceholderText(tr("optional: an image whose dark pixels (< 0.5) are not fitted"));
  broadband_->setPlaceholderText(tr("the shot under the broadband light (D65 metamer)"));
  blueMix_->setPlaceholderText(tr("the shot under broadband + blue (joint mode)"));
  rig_->setPlaceholderText(tr("shipped default profile"));
  encoding_ = new QComboBox(this);
  encoding_->addItem(tr("linear camera RGB"), "linear");
  encoding_->addItem(tr("sRGB-encoded"), "srgb");
  encoding_->addItem(tr("camera RGB with the rig's γ"), "camera");
  // The form starts at the options' defaults.
  const FitOptions defaults;
  encoding_->setCurrentIndex(
      encoding_->findData(QString::fromUtf8(inputEncodingName(defaults.pixels.encoding).data())));
  whiteLevel_ = new QDoubleSpinBox(this);
  whiteLevel_->setRange(0.01, 100);
  whiteLevel_->setDecimals(3);
  whiteLevel_->setValue(defaults.pixels.whiteLevel);
  whiteLevel_->setToolTip(tr("the value a perfect white reflector has in the shot"));
  mode_ = new QComboBox(this);
  mode_->addItem(tr("joint (broadband + isolated blue, paper §4.3)"), "joint");
  mode_->addItem(tr("broadband only"), "broadband");
  mode_->setCurrentIndex(mode_->findData(QString::fromUtf8(fitModeName(defaults.mode).data())));
  method_ = new QComboBox(this);
  method_->addItem(tr("LUT search (exact nearest entry)"), "lut");
  method_->addItem(tr("LUT + refinement (slow; removes LUT quantisation)"), "lut-refine");
  method_->addItem(tr("neural cascade (fast; a model trained by skinstudio nn train)"), "nn");
  method_->addItem(tr("interpolated refinement (near-exact at about a search's time; from the "
                      "neural model when one is given)"),
                   "interp");
  method_->setCurrentIndex(
      method_->findData(QString::fromUtf8(fitMethodName(defaults.method).data())));
  network_ = new QLineEdit(this);
  network_->setPlaceholderText(tr("the trained model (.skinnn) for the neural cascade"));
  network_->setEnabled(false);
  spatial_ = new QCheckBox(tr("Smooth camera noise first (edge-aware, by the noise model)"), this);
  spatial_->setToolTip(
      tr("for noisy shots: averages differences at the noise level, keeps "
         "detail that stands above it"));
  preset_ = new QComboBox(this);
  for (const FitPreset& p : fitPresets())
    preset_->addItem(QString("%1 (%2×%3×%4×%5)")
                         .arg(p.name)
                         .arg(p.bins[0])
                         .arg(p.bins[1])
                         .arg(p.bins[2])
                         .arg(p.bins[3]),
                     p.name);
  preset_->setCurrentIndex(1);
  presetInfo_ = new QLabel(this);
  presetInfo_->setWordWrap(true);
  measure_ = new QPushButton(tr("Measure presets"), this);
  measure_->setToolTip(tr("fit a small synthetic capture with every preset on this machine"));
  run_ = new QPushButton(tr("Fit"), this);
  run_->setShortcut(QKeySequence("Ctrl+R"));
  run_->setToolTip(tr("Queue the fit (Ctrl+R)"));
  demo_ = new QPushButton(tr("Open demo"), this);
  demo_->setToolTip(tr("simulate a face captured in the sphere, ready to fit (Ctrl+D)"));
  shotSettings_ = new QLabel(this);
  shotSettings_->setWordWrap(true);
  shotSettings_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  status_ = new QLabel(this);
  status_->setWordWrap(true);
  status_->setTextInteractionFlags(Qt::TextSelectableByMouse);

  auto* form = new QFormLayout;
  form->addRow(tr("Broadband shot"), fileField(broadband_, this, images));
  form->addRow(tr("Broadband + blue shot"), fileField(blueMix_, this, images));
  form->addRow(tr("Mask"), fileField(mask_, this, images));
  form->addRow(tr("Encoding"), encoding_);
  form->addRow(tr("White level"), whiteLevel_);
  form->addRow(QString(), shotSettings_);
  form->addRow(tr("Rig profile"), fileField(rig_, this, tr("Rig profiles (*.json)")));
  form->addRow(tr("Mode"), mode_);
  form->addRow(tr("Method"), method_);
  form->addRow(tr("Neural model"), fileField(network_, this, tr("Neural cascades (*.skinnn)")));
  form->addRow(QString(), spatial_);
  form->addRow(tr("Quality"), preset_);
  form->addRow(QString(), presetInfo_);
  auto* buttons = new QHBoxLayout;
  buttons->addWidget(measure_);
  buttons->addStretch();
  buttons->addWidget(run_);
  auto* v = new QVBoxLayout(this);
  auto* title = new QLabel(tr("<h2>Fit</h2>Estimate the four parameter maps from the rig's two "
                              "shots (or one photograph in broadband mode)."),
                           this);
  title->setWordWrap(true);
  v->addWidget(title);
  auto* welcome = new QHBoxLayout;
  welcome->addWidget(new QLabel(tr("New here? The demo simulates a capture pair of a face; then "
                                   "press Fit."),
                                this));
  welcome->addWidget(demo_);
  welcome->addStretch();
  v->addLayout(welcome);
  v->addLayout(form);
  v->addLayout(buttons);
  v->addWidget(status_);
  v->addStretch();

  connect(preset_, &QComboBox::currentIndexChanged, this, [this] { refreshPresetLabel(); });
  connect(broadband_, &QLineEdit::editingFinished, this, [this] { followShotMetadata(); });
  connect(encoding_, &QComboBox::currentIndexChanged, this, [this] {
    if (!followingMetadata_) encodingChosen_ = true;
  });
  connect(whiteLevel_, &QDoubleSpinBox::valueChanged, this, [this] {
    if (!followingMetadata_) whiteLevelChosen_ = true;
  });
  connect(method_, &QComboBox::currentIndexChanged, this, [this] {
    network_->setEnabled(
        methodTakesNetwork(parseFitMethod(method_->currentData().toString().toStdString())));
  });
  connect(run_, &QPushButton::clicked, this, [this] { startFit(); });
  connect(measure_, &QPushButton::clicked, this, [this] { measurePresets(); });
  connect(demo_, &QPushButton::clicked, this, &FitWorkspace::demoRequested);
  connect(&session_, &Session::photographsChanged, this, [this] { syncFromSession(); });
  connect(&session_, &Session::rigChanged, this, [this] { refreshPresetLabel(); });
  connect(&jobs_, &JobQueue::finished, this, [this](int id, bool ok, const QString& error) {
    refreshPresetLabel();
    if (id == lastFit_ && !ok)
      status_->setText(error.isEmpty() ? tr("The fit was cancelled; nothing was written.")
                                       : tr("The fit failed: %1").arg(error));
  });
  refreshPresetLabel();
}

void FitWorkspace::syncFromSession() {
  const Photographs& p = session_.photographs();
  broadband_->setText(p.broadband);
  blueMix_->setText(p.blueMix);
  mask_->setText(p.mask);
  followingMetadata_ = true;
  encoding_->setCurrentIndex(
      encoding_->findData(QString::fromUtf8(inputEncodingName(p.encoding).data())));
  whiteLevel_->setValue(p.whiteLevel);
  followingMetadata_ = false;
  mode_->setCurrentIndex(p.blueMix.isEmpty() ? 1 : 0);
  followShotMetadata();
}

void FitWorkspace::followShotMetadata() {
  const QString bb = broadband_->text().trimmed();
  workflows::ShotMetadata m;
  try {
    if (!bb.isEmpty()) m = workflows::readShotMetadata(bb.toStdString());
  } catch (const std::exception& e) {
    shotSettings_->setText(tr("The shot's metadata does not read: %1").arg(e.what()));
    return;
  }
  followingMetadata_ = true;
  const PixelOptions defaults;
  if (!encodingChosen_) {
    const InputEncoding e = m.encoding ? m.encoding->value : defaults.encoding;
    encoding_->setCurrentIndex(encoding_->findData(QString::fromUtf8(inputEncodingName(e).data())));
  }
  if (!whiteLevelChosen_)
    whiteLevel_->setValue(m.whiteLevel ? m.whiteLevel->value : defaults.whiteLevel);
  followingMetadata_ = false;
  QStringList said;
  if (m.whiteLevel) said << tr("white level %1").arg(m.whiteLevel->value);
  if (m.encoding)
    said << tr("encoding %1").arg(QString::fromUtf8(inputEncodingName(m.encoding->value).data()));
  if (m.rig) said << tr("rig profile '%1'").arg(QString::fromStdString(m.rig->value.name));
  const std::string source = m.whiteLevel ? m.whiteLevel->source
                             : m.rig      ? m.rig->source
                                          : std::string();
  shotSettings_->setText(said.isEmpty()
                             ? QString()
                             : tr("From the shot's metadata (%1): %2.")
                                   .arg(QString::fromStdString(source), said.join(", ")));
  for (const auto& note : m.notes)
    shotSettings_->setText(shotSettings_->text() + " " + QString::fromStdString(note));
}

QString FitWorkspace::shotSettingsText() const {
  return shotSettings_->text();
}

QString FitWorkspace::statusText() const {
  return status_->text();
}

void FitWorkspace::setBroadband(const QString& path) {
  broadband_->setText(path);
  followShotMetadata();
}
void FitWorkspace::setBlueMix(const QString& path) {
  blueMix_->setText(path);
}
void FitWorkspace::setPreset(const QString& name) {
  preset_->setCurrentIndex(std::max(0, preset_->findData(name)));
}
void FitWorkspace::setNetworkFile(const QString& path) {
  network_->setText(path);
}
void FitWorkspace::setMethod(const QString& name) {
  method_->setCurrentIndex(std::max(0, method_->findData(name)));
}

QString FitWorkspace::presetSummary(const QString& name) const {
  const QSettings settings;
  const QString key = settingsKey(name, session_);
  if (!settings.contains(key + "/cm_mae"))
    return tr("%1: not measured on this machine yet (Measure presets).").arg(name);
  return tr("%1, measured here: Cm error %2, βm %3, Ch %4; reconstruction ΔE00 median %5; "
            "%6 s per megapixel%7.")
      .arg(name)
      .arg(settings.value(key + "/cm_mae").toDouble(), 0, 'g', 2)
      .arg(settings.value(key + "/betam_mae").toDouble(), 0, 'g', 2)
      .arg(settings.value(key + "/ch_mae").toDouble(), 0, 'g', 2)
      .arg(settings.value(key + "/delta_e_median").toDouble(), 0, 'g', 2)
      .arg(settings.value(key + "/seconds_per_megapixel").toDouble(), 0, 'g', 2)
      .arg(settings.value(key + "/lut_seconds").toDouble() > 1
               ? tr(" (+ %1 to build the LUT the first time)")
                     .arg(formatSeconds(settings.value(key + "/lut_seconds").toDouble()))
               : QString());
}

void FitWorkspace::refreshPresetLabel() {
  presetInfo_->setText(presetSummary(preset_->currentData().toString()));
}

int FitWorkspace::measurePresets() {
  int last = 0;
  for (const FitPreset& preset : fitPresets()) last = measurePreset(preset.name);
  return last;
}

bool FitWorkspace::presetMeasured(const QString& name) const {
  return QSettings().contains(settingsKey(name, session_) + "/cm_mae");
}

int FitWorkspace::measurePreset(const QString& name) {
  const std::shared_ptr<const RigProfile> rig = session_.rig();
  const FitPreset preset = presetNamed(name);
  const QString key = settingsKey(preset.name, session_);
  Session* session = &session_;
  return jobs_.submit(
      tr("Measure the %1 preset").arg(preset.name),
      [session, rig, preset, key](const JobContext& ctx) -> std::function<void()> {
        const auto t0 = std::chrono::steady_clock::now();
        const auto lut = session->lut("led-sphere", preset.bins, ctx);
        const double lutSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        // A small synthetic capture over the whole parameter box (the bench's subject).
        const int w = 128;
        const MapBundle truth = syntheticFitSubject(w);
        const CapturePair pair = renderCapturePair(session->model(), *rig, truth, 0.7);
        FitOptions o;
        o.pixels.whiteLevel = 0.7;
        const FitResult r =
            fitImages(session->model(), *rig, *lut, pair.broadband, &pair.blueMix, nullptr, o, ctx);
        const nlohmann::json err = parameterErrors(r.maps, truth);
        const nlohmann::json de = reconstructionError(
            session->model(), r.maps, truth, rig->ledSpectrum("W27", session->model().grid()));
        const double perMp = r.stats.seconds / (w * w / 1e6);
        return [=] {
          QSettings s;
          s.setValue(key + "/cm_mae", err["Cm_mae"].get<double>());
          s.setValue(key + "/betam_mae", err["betam_mae"].get<double>());
          s.setValue(key + "/ch_mae", err["Ch_mae"].get<double>());
          s.setValue(key + "/delta_e_median", de["median"].get<double>());
          s.setValue(key + "/seconds_per_megapixel", perMp);
          s.setValue(key + "/lut_seconds", lutSeconds);
        };
      });
}

void FitWorkspace::setEncoding(const QString& name) {
  encoding_->setCurrentIndex(std::max(0, encoding_->findData(name)));
  encodingChosen_ = true;
}
void FitWorkspace::setWhiteLevel(double level) {
  whiteLevel_->setValue(level);
  whiteLevelChosen_ = true;
}

int FitWorkspace::startFit(const QString& outputBase) {
  const QString bb = broadband_->text().trimmed(), mix = blueMix_->text().trimmed(),
                maskFile = mask_->text().trimmed();
  const QString mode = mode_->currentData().toString();
  if (bb.isEmpty()) {
    status_->setText(tr("Choose the broadband shot first."));
    return 0;
  }
  if (mode == "joint" && mix.isEmpty()) {
    status_->setText(tr("Joint mode needs the broadband + blue shot (or choose broadband only)."));
    return 0;
  }
  const QString networkFile = network_->text().trimmed();
  if (method_->currentData().toString() == "nn" && networkFile.isEmpty()) {
    status_->setText(tr("The neural cascade needs its model file (skinstudio nn train)."));
    return 0;
  }
  try {
    if (rig_->text().trimmed() != session_.rigFile()) session_.setRigFile(rig_->text().trimmed());
  } catch (const std::exception& e) {
    status_->setText(QString::fromUtf8(e.what()));
    return 0;
  }
  if (session_.folder().isEmpty()) session_.setFolder(QFileInfo(bb).absolutePath());
  FitOptions o;
  o.mode = parseFitMode(mode.toStdString());
  o.method = parseFitMethod(method_->currentData().toString().toStdString());
  o.pixels.encoding = parseInputEncoding(encoding_->currentData().toString().toStdString());
  o.pixels.whiteLevel = whiteLevel_->value();
  o.spatial.enabled = spatial_->isChecked();
  const FitPreset preset = presetNamed(preset_->currentData().toString());
  // The first fit with a preset also measures what it costs here (shown in the form afterwards);
  // the measurement builds the LUT, which the fit then finds in memory.
  if (measureOnFirstUse_ && !presetMeasured(preset.name)) measurePreset(preset.name);
  const QString out = session_.newFileName(outputBase, "exr");
  Photographs photos{bb, o.mode == FitMode::Joint ? mix : QString(), maskFile, o.pixels.encoding,
                     o.pixels.whiteLevel};
  const workflows::FitPhotographsOptions::Chosen chosen{whiteLevelChosen_, encodingChosen_,
                                                        !rig_->text().trimmed().isEmpty()};
  Session* session = &session_;
  const std::shared_ptr<const RigProfile> rig = session_.rig();
  status_->setText(tr("Queued: %1").arg(out));
  return lastFit_ = jobs_.submit(
             tr("Fit %1 (%2, %3)").arg(QFileInfo(bb).fileName(), preset.name, mode),
             [=, this](const JobContext& ctx) -> std::function<void()> {
               workflows::FitPhotographsOptions w;
               w.broadband = bb.toStdString();
               if (!mix.isEmpty()) w.blueMix = mix.toStdString();
               if (!maskFile.isEmpty()) w.mask = maskFile.toStdString();
               if (!networkFile.isEmpty()) w.network = networkFile.toStdString();
               if (!methodTakesNetwork(o.method)) w.network.reset();
               w.fit = o;
               w.output = out.toStdString();  // a new name: never replaces a file
               w.model = &session->model();
               w.rig = rig.get();
               w.preset = preset.name.toStdString();
               w.chosen = chosen;
               w.chosenSource = "Fit workspace";
               // interp has its own LUT shape (finer in βm and Che); the presets size the search's.
               const std::array<int, 4> bins =
                   o.method == FitMethod::Interp ? kInterpLutBins : preset.bins;
               w.lutProvider = [session, preset, bins](const std::string& condition,
                                                       const JobContext& c) {
                 return workflows::LutWithSource{
                     session->lut(condition, bins, c),
                     {{"cached", true}, {"preset", preset.name.toStdString()}}};
               };
               w.searchProvider = [session](const std::shared_ptr<const Lut>& lut,
                                            const FitOptions& fo, const JobContext& c) {
                 return session->lutSearch(lut, fo, c);
               };
               workflows::FitPhotographsResult r = workflows::fitPhotographs(w, ctx);
               auto maps = std::make_shared<const MapBundle>(std::move(r.maps));
               const FitStats stats = r.stats;
               QString warnings;
               for (const auto& m : r.warnings) warnings += " " + QString::fromStdString(m) + ".";
               Photographs used = photos;  // as the fit decoded them
               used.whiteLevel = r.settings["white_level"]["value"].get<double>();
               used.encoding =
                   parseInputEncoding(r.settings["input_encoding"]["value"].get<std::string>());
               return [=, this] {
                 session->setPhotographs(used);
                 session->setMaps(maps, out);
                 status_->setText(
                     tr("Fitted %1 of %2 pixels in %3; residual ΔE00 median %4, p95 %5. "
                        "Saved %6.")
                         .arg(stats.counts.fitted)
                         .arg(maps->pixelCount())
                         .arg(formatSeconds(stats.seconds))
                         .arg(stats.residualMedian, 0, 'f', 2)
                         .arg(stats.residualP95, 0, 'f', 2)
                         .arg(out) +
                     warnings);
                 emit mapsReady(out);
               };
             });
}

}  // namespace skin::ui

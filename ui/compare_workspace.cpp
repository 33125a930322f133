#include "ui/compare_workspace.h"

#include <QButtonGroup>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QShortcut>
#include <QSignalBlocker>
#include <QSlider>
#include <QTimer>
#include <QUndoStack>
#include <QVBoxLayout>

#include <utility>

#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/workflows/maps_workflow.h"
#include "ui/image_view.h"

namespace skin::ui {

namespace {

// Only the broadband condition has a photograph to compare with.
const QString kPhotoLight = "d65-metamer";

bool sameStrengths(const EditStrengths& a, const EditStrengths& b) {
  return a.tan == b.tan && a.drain == b.drain && a.flush == b.flush;
}

QString describe(const EditStrengths& s) {
  QStringList parts;
  if (s.tan != 0) parts << QObject::tr("tan %1").arg(s.tan, 0, 'f', 2);
  if (s.drain != 0) parts << QObject::tr("drain %1").arg(s.drain, 0, 'f', 2);
  if (s.flush != 0) parts << QObject::tr("flush %1").arg(s.flush, 0, 'f', 2);
  return parts.isEmpty() ? QObject::tr("no edit") : parts.join(", ");
}

// One applied edit: the maps before and after, swapped in the session by undo and redo.
class EditCommand : public QUndoCommand {
 public:
  EditCommand(Session& session, std::shared_ptr<const MapBundle> before, QString beforePath,
              std::shared_ptr<const MapBundle> after, const QString& text, bool& ownChange)
      : QUndoCommand(text),
        session_(session),
        before_(std::move(before)),
        after_(std::move(after)),
        beforePath_(std::move(beforePath)),
        ownChange_(ownChange) {}
  void redo() override { set(after_, beforePath_ + QObject::tr(" (edited, unsaved)")); }
  const QString& beforePath() const { return beforePath_; }
  void undo() override { set(before_, beforePath_); }

 private:
  void set(const std::shared_ptr<const MapBundle>& maps, const QString& path) {
    ownChange_ = true;
    session_.setMaps(maps, path);
    ownChange_ = false;
  }
  Session& session_;
  std::shared_ptr<const MapBundle> before_, after_;
  QString beforePath_;
  bool& ownChange_;
};

}  // namespace

CompareWorkspace::CompareWorkspace(Session& session, JobQueue& jobs, QWidget* parent)
    : QWidget(parent), session_(session), jobs_(jobs) {
  photo_ = new ImageView(this);
  recon_view_ = new ImageView(this);
  legend_ = new ColorLegend(this);
  light_ = new QComboBox(this);
  for (const char* l : {"d65-metamer", "D65"}) light_->addItem(QString(l), QString(l));
  for (const char* l : kLedNames) light_->addItem(QString(l), QString(l));
  light_->addItem(tr("Spectrum file…"), QString());
  light_->setToolTip(
      tr("the light the reconstruction is rendered under (the six LEDs, the rig's "
         "D65 metamer, CIE D65, or a spectrum file)"));
  exposure_ = new QDoubleSpinBox(this);
  exposure_->setRange(-8, 8);
  exposure_->setSingleStep(0.25);
  exposure_->setSuffix(tr(" EV"));
  gamma_ = new QDoubleSpinBox(this);
  gamma_->setRange(0.2, 5);
  gamma_->setSingleStep(0.1);
  gamma_->setValue(1);
  gamma_->setToolTip(tr("display gamma on top of the sRGB curve (1: plain sRGB)"));
  layout_ = new QButtonGroup(this);
  auto* bar = new QHBoxLayout;
  bar->addWidget(new QLabel(tr("Light"), this));
  bar->addWidget(light_);
  bar->addWidget(new QLabel(tr("Exposure"), this));
  bar->addWidget(exposure_);
  bar->addWidget(new QLabel(tr("Gamma"), this));
  bar->addWidget(gamma_);
  bar->addStretch();
  const std::pair<const char*, Layout> modes[] = {{"Side by side", Layout::SideBySide},
                                                  {"Flip (Space)", Layout::Flip},
                                                  {"Wipe", Layout::Wipe},
                                                  {"ΔE00 map", Layout::DeltaE}};
  for (const auto& [name, m] : modes) {
    auto* b = new QPushButton(tr(name), this);
    b->setCheckable(true);
    b->setChecked(m == Layout::SideBySide);
    layout_->addButton(b, static_cast<int>(m));
    bar->addWidget(b);
  }
  photoTitle_ = new QLabel(this);
  reconTitle_ = new QLabel(this);
  summary_ = new QLabel(this);
  summary_->setWordWrap(true);
  auto* left = new QVBoxLayout;
  left->addWidget(photoTitle_);
  left->addWidget(photo_, 1);
  auto* right = new QVBoxLayout;
  right->addWidget(reconTitle_);
  auto* rightRow = new QHBoxLayout;
  rightRow->addWidget(recon_view_, 1);
  rightRow->addWidget(legend_);
  right->addLayout(rightRow, 1);
  auto* views = new QHBoxLayout;
  views->addLayout(left, 1);
  views->addLayout(right, 1);
  QGroupBox* edits = createEdits();

  auto* v = new QVBoxLayout(this);
  v->addLayout(bar);
  v->addLayout(views, 1);
  v->addWidget(summary_);
  v->addWidget(edits);

  // Zoom and pan stay in step.
  connect(photo_, &ImageView::viewChanged, recon_view_, &ImageView::setView);
  connect(recon_view_, &ImageView::viewChanged, photo_, &ImageView::setView);
  connect(layout_, &QButtonGroup::idClicked, this, [this](int id) { setLayout(Layout(id)); });
  connect(exposure_, &QDoubleSpinBox::valueChanged, this, [this] { show(); });
  connect(gamma_, &QDoubleSpinBox::valueChanged, this, [this] { show(); });
  connect(light_, &QComboBox::activated, this, [this](int index) {
    QString l = light_->itemData(index).toString();
    if (l.isEmpty()) {
      l = QFileDialog::getOpenFileName(this, tr("Illuminant spectrum"), session_.folder(),
                                       tr("Spectra (*.csv *.json *.txt);;All files (*)"));
      if (l.isEmpty()) return;
      light_->insertItem(light_->count() - 1, QFileInfo(l).fileName(), l);
      light_->setCurrentIndex(light_->count() - 2);
    }
    setIlluminant(l);
  });
  auto* flip = new QShortcut(QKeySequence(Qt::Key_Space), this);
  connect(flip, &QShortcut::activated, this, [this] {
    if (mode_ != Layout::Flip) return setLayout(Layout::Flip);
    recon_view_->setMode(recon_view_->mode() == ImageView::Mode::A ? ImageView::Mode::B
                                                                   : ImageView::Mode::A);
  });
  connect(&session_, &Session::mapsChanged, this, [this] { mapsChanged(); });
  connect(&session_, &Session::photographsChanged, this, [this] { mapsChanged(); });
  connect(&jobs_, &JobQueue::finished, this, [this](int id, bool ok, const QString& error) {
    for (auto it = pending_.begin(); it != pending_.end(); ++it)
      if (it->second == id) {
        if (!ok) summary_->setText(error.isEmpty() ? tr("Reconstruction cancelled.") : error);
        pending_.erase(it);
        break;
      }
  });
  mapsChanged();
}

// The edits bar (paper §7): strength 0 = none, 1 = the paper's edit, up to 2; preview, apply,
// undo, redo and save.
QGroupBox* CompareWorkspace::createEdits() {
  auto* edits = new QGroupBox(tr("Edits (paper §7): 0 none, 1 the paper's edit"), this);
  auto* editRow = new QHBoxLayout(edits);
  auto slider = [&](const QString& name, const QString& tip) {
    auto* sl = new QSlider(Qt::Horizontal, edits);
    sl->setRange(0, 200);
    sl->setToolTip(tip);
    editRow->addWidget(new QLabel(name, edits));
    editRow->addWidget(sl, 1);
    return sl;
  };
  tan_ = slider(tr("Tan"), tr("melanin: ∛Cm × 1.1 + 0.08 at strength 1"));
  drain_ = slider(tr("Drain"), tr("blood: ∛Ch ÷ 1.5 at strength 1"));
  flush_ = slider(tr("Flush"), tr("blood: Ch × 1.1 at strength 1"));
  setEditStrengths(EditStrengths{});  // the defaults: no edit
  editInfo_ = new QLabel(tr("no edit"), edits);
  editInfo_->setMinimumWidth(150);
  applyEdit_ = new QPushButton(tr("Apply"), edits);
  saveEdit_ = new QPushButton(tr("Save as new bundle"), edits);
  undo_ = new QUndoStack(this);
  auto* undoButton = new QPushButton(tr("Undo"), edits);
  auto* redoButton = new QPushButton(tr("Redo"), edits);
  undoButton->setShortcut(QKeySequence::Undo);
  redoButton->setShortcut(QKeySequence::Redo);
  editRow->addWidget(editInfo_);
  editRow->addWidget(applyEdit_);
  editRow->addWidget(undoButton);
  editRow->addWidget(redoButton);
  editRow->addWidget(saveEdit_);
  connect(undoButton, &QPushButton::clicked, undo_, &QUndoStack::undo);
  connect(redoButton, &QPushButton::clicked, undo_, &QUndoStack::redo);
  connect(undo_, &QUndoStack::canUndoChanged, undoButton, &QWidget::setEnabled);
  connect(undo_, &QUndoStack::canRedoChanged, redoButton, &QWidget::setEnabled);
  undoButton->setEnabled(false);
  redoButton->setEnabled(false);
  previewTimer_ = new QTimer(this);
  previewTimer_->setSingleShot(true);
  previewTimer_->setInterval(150);  // coalesce slider moves into one preview job
  connect(previewTimer_, &QTimer::timeout, this, [this] { previewEdits(); });
  for (QSlider* sl : {tan_, drain_, flush_})
    connect(sl, &QSlider::valueChanged, this, [this] {
      editInfo_->setText(describe(editStrengths()));
      previewTimer_->start();
      show();
    });
  connect(applyEdit_, &QPushButton::clicked, this, [this] { applyEdits(); });
  connect(saveEdit_, &QPushButton::clicked, this, [this] { saveEditedMaps(); });
  return edits;
}

QString CompareWorkspace::illuminant() const {
  return light_->currentData().toString();
}

std::shared_ptr<const Image> CompareWorkspace::loadPhotograph(const Photographs& p,
                                                              const RigProfile& rig,
                                                              const SkinModel& model) {
  PixelOptions o;
  o.encoding = p.encoding;
  o.whiteLevel = p.whiteLevel;
  return std::make_shared<const Image>(
      photographToLinearSrgb(readImage(p.broadband.toStdString()), o, rig, model.grid()));
}

void CompareWorkspace::mapsChanged() {
  // Cancelling a queued job reports it at once, and that handler edits pending_: take it first.
  const std::map<QString, int> pending = std::exchange(pending_, {});
  for (const auto& [light, id] : pending) jobs_.cancel(id);
  recon_.clear();
  preview_.reset();
  if (!ownChange_) undo_->clear();  // other maps: the edits of the previous ones do not apply
  photoLinear_.reset();             // loaded again by the next reconstruction job
  photoError_.clear();
  if (session_.maps()) setIlluminant(illuminant());
  show();
}

int CompareWorkspace::setIlluminant(const QString& light) {
  const int index = light_->findData(light);
  if (index >= 0) light_->setCurrentIndex(index);
  auto maps = session_.maps();
  if (!maps || recon_.count(light) || pending_.count(light)) {
    show();
    return 0;
  }
  const auto rig = session_.rig();
  const SkinModel* model = &session_.model();
  const auto loaded = photoLinear_;
  const Photographs photos = session_.photographs();
  const int id = jobs_.submit(
      tr("Reconstruct under %1").arg(QFileInfo(light).fileName()),
      [=, this](const JobContext& ctx) -> std::function<void()> {
        auto r = std::make_shared<Reconstruction>();
        workflows::ReconstructOptions request;
        request.light = light.toStdString();
        request.maps = maps.get();
        request.rig = rig.get();
        request.model = model;
        r->linear = workflows::reconstruct(request, ctx.sub(0, 1, "reconstructing")).linear;
        // The photograph is read here too, off the UI thread, the first time it is needed.
        r->photo = loaded;
        if (!r->photo && !photos.broadband.isEmpty()) try {
            r->photo = loadPhotograph(photos, *rig, *model);
          } catch (const std::exception& e) {
            r->photoError = QString::fromUtf8(e.what());
          }
        const auto& photo = r->photo;
        if (light == kPhotoLight && photo && photo->width == maps->width &&
            photo->height == maps->height) {
          const Image mask = channelImage(*maps, "mask");
          r->stats = compareImages(*photo, InputEncoding::Linear, r->linear, InputEncoding::Linear,
                                   &mask, &r->deltaE);
        }
        return [this, r, light, maps] {
          if (maps != session_.maps()) return;  // the maps changed meanwhile
          recon_[light] = r;
          if (!photoLinear_) {
            photoLinear_ = r->photo;
            photoError_ = r->photoError;
          }
          show();
        };
      });
  pending_[light] = id;
  show();
  return id;
}

void CompareWorkspace::setLayout(Layout l) {
  mode_ = l;
  if (auto* b = layout_->button(static_cast<int>(l))) b->setChecked(true);
  show();
}

bool CompareWorkspace::deltaELegendShown() const {
  return mode_ == Layout::DeltaE && legend_->isVisible() && !legend_->title().isEmpty();
}

QString CompareWorkspace::summary() const {
  return summary_->text();
}

void CompareWorkspace::show() {
  const QString light = illuminant();
  const auto it = recon_.find(light);
  const Reconstruction* r = it == recon_.end() ? nullptr : it->second.get();
  const double ev = exposure_->value(), gamma = gamma_->value();
  const QImage photo = photoLinear_ ? renderLinearSrgb(*photoLinear_, ev, gamma) : QImage();
  const bool previewing = previewReady() && preview_->light == light;
  const QImage recon = previewing ? renderLinearSrgb(preview_->linear, ev, gamma)
                       : r        ? renderLinearSrgb(r->linear, ev, gamma)
                                  : QImage();
  const bool anyEdit = !sameStrengths(editStrengths(), {});
  applyEdit_->setEnabled(previewing && anyEdit);
  saveEdit_->setEnabled(session_.maps() && undo_->canUndo());
  const bool delta = mode_ == Layout::DeltaE && r && !r->deltaE.empty();
  photoTitle_->setText(
      photoLinear_ ? tr("<b>Photograph</b> (broadband shot, white-balanced to D65)")
                   : tr("<b>Photograph</b>: %1")
                         .arg(photoError_.isEmpty() ? tr("none (fit a capture in this session)")
                                                    : photoError_));
  reconTitle_->setText(previewing
                           ? tr("<b>Reconstruction</b> under %1, previewing %2")
                                 .arg(QFileInfo(light).fileName(), describe(preview_->strengths))
                       : r ? tr("<b>Reconstruction</b> under %1").arg(QFileInfo(light).fileName())
                           : tr("<b>Reconstruction</b>: computing…"));
  photo_->setImage(photo);
  legend_->setVisible(delta);
  photo_->setVisible(mode_ == Layout::SideBySide || mode_ == Layout::DeltaE);
  photoTitle_->setVisible(photo_->isVisible());
  if (delta) {
    const auto maps = session_.maps();
    const ValueRange range{0, std::max(1.0, r->stats.p95 * 1.5)};
    const Colormap& map = findColormap("ember");
    recon_view_->setImage(
        renderScalar(r->deltaE, &maps->channel("mask"), maps->width, maps->height, range, map));
    recon_view_->setMode(ImageView::Mode::A);
    legend_->set(map, range, tr("ΔE00"), tr("photo vs reconstruction"));
    reconTitle_->setText(tr("<b>ΔE00</b>, photograph against the reconstruction"));
  } else if (mode_ == Layout::Flip || mode_ == Layout::Wipe) {
    recon_view_->setImage(photo.isNull() ? recon : photo);
    recon_view_->setImageB(recon);
    if (mode_ == Layout::Wipe) recon_view_->setMode(ImageView::Mode::Wipe);
    if (mode_ == Layout::Flip && recon_view_->mode() == ImageView::Mode::Wipe)
      recon_view_->setMode(ImageView::Mode::B);
    reconTitle_->setText(
        mode_ == Layout::Wipe
            ? tr("<b>Wipe</b>: photograph left, reconstruction right (drag the line)")
            : tr("<b>Flip</b> (Space): %1")
                  .arg(recon_view_->mode() == ImageView::Mode::A ? tr("photograph")
                                                                 : tr("reconstruction")));
  } else {
    recon_view_->setImage(recon);
    recon_view_->setMode(ImageView::Mode::A);
  }
  if (r && !r->deltaE.empty())
    summary_->setText(tr("ΔE00 photograph vs reconstruction over %1 fitted pixels: median %2, "
                         "p95 %3, max %4.")
                          .arg(r->stats.pixels)
                          .arg(r->stats.median, 0, 'f', 2)
                          .arg(r->stats.p95, 0, 'f', 2)
                          .arg(r->stats.max, 0, 'f', 2));
  else if (r)
    summary_->setText(light == kPhotoLight
                          ? tr("No photograph of this size to compare with.")
                          : tr("The photograph was taken under the rig's D65 metamer: ΔE00 is "
                               "shown for the d65-metamer reconstruction."));
}

EditStrengths CompareWorkspace::editStrengths() const {
  return {tan_->value() / 100.0, drain_->value() / 100.0, flush_->value() / 100.0};
}

void CompareWorkspace::setEditStrengths(const EditStrengths& s) {
  tan_->setValue(static_cast<int>(std::lround(s.tan * 100)));
  drain_->setValue(static_cast<int>(std::lround(s.drain * 100)));
  flush_->setValue(static_cast<int>(std::lround(s.flush * 100)));
}

bool CompareWorkspace::previewReady() const {
  return preview_ && preview_->source == session_.maps() &&
         sameStrengths(preview_->strengths, editStrengths());
}

void CompareWorkspace::previewEdits() {
  const auto maps = session_.maps();
  const EditStrengths s = editStrengths();
  if (!maps || sameStrengths(s, {})) {
    preview_.reset();
    show();
    return;
  }
  if (previewJob_) jobs_.cancel(previewJob_);  // a newer slider position wins
  const auto rig = session_.rig();
  const SkinModel* model = &session_.model();
  const QString light = illuminant();
  previewJob_ = jobs_.submit(
      tr("Preview %1").arg(describe(s)), [=, this](const JobContext& ctx) -> std::function<void()> {
        auto p = std::make_shared<Preview>();
        p->strengths = s;
        p->light = light;
        p->source = maps;
        p->edited = std::make_shared<const MapBundle>(editMaps(*maps, s, model->config()));
        workflows::ReconstructOptions request;
        request.light = light.toStdString();
        request.maps = p->edited.get();
        request.rig = rig.get();
        request.model = model;
        p->linear = workflows::reconstruct(request, ctx.sub(0, 1, "reconstructing")).linear;
        return [this, p] {
          preview_ = p;
          show();
        };
      });
}

bool CompareWorkspace::applyEdits() {
  if (!previewReady()) return false;
  undo_->push(new EditCommand(session_, preview_->source, session_.mapsPath(), preview_->edited,
                              describe(preview_->strengths), ownChange_));
  const QSignalBlocker a(tan_), b(drain_), c(flush_);
  setEditStrengths({});
  editInfo_->setText(describe({}));
  show();
  return true;
}

int CompareWorkspace::saveEditedMaps() {
  const auto maps = session_.maps();
  if (!maps) return 0;
  const QString out = session_.newFileName("maps-edited", "exr");
  // The bundle the first edit was applied to, recorded as the CLI's `edit` does.
  QString source;
  if (undo_->count() > 0)
    if (const auto* first = dynamic_cast<const EditCommand*>(undo_->command(0)))
      source = first->beforePath();
  return jobs_.submit(tr("Save %1").arg(QFileInfo(out).fileName()),
                      [=, this](const JobContext&) -> std::function<void()> {
                        // A new name, written atomically.
                        workflows::writeEditedMaps(*maps, source.toStdString(), out.toStdString());
                        return [=, this] {
                          if (session_.maps() != maps) return;
                          ownChange_ = true;
                          session_.setMaps(maps, out);
                          ownChange_ = false;
                          summary_->setText(tr("Saved the edited maps as %1.").arg(out));
                        };
                      });
}

}  // namespace skin::ui

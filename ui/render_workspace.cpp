#include "ui/render_workspace.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFileInfo>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QPixmap>
#include <QPushButton>
#include <QShortcut>
#include <QVBoxLayout>
#include <algorithm>
#include <mutex>
#include <utility>

#include "core/maps/maps_ops.h"
#include "core/workflows/render_workflow.h"
#include "ui/image_view.h"
#include "ui/map_render.h"

namespace skin::ui {

namespace {

QStringList sixLeds() {
  QStringList out;
  for (const char* led : kLedNames) out << QString(led);
  return out;
}

std::vector<RenderLight> lightsFor(const QString& lighting) {
  // A lamp up and to the left of the subject, 300 mm away: the sphere's LEDs one at a time.
  const RenderLight lamp = parseRenderLight("point:-150,150,220");
  if (lighting == "point") return {lamp};
  if (lighting == "point+uniform") return {lamp, parseRenderLight("uniform::0.4")};
  return {RenderLight{}};
}

// What a finished render recomputed and what it cost, from its info and counters: a render
// submitted over a kept diffuse layer whose counters show no scattering work only recomposed
// the specular layer.
QString describe(const nlohmann::json& info, bool reusedDiffuse) {
  const nlohmann::json counters = info.value("counters", nlohmann::json::object());
  const bool diffuseWork = counters.value("blurs", 0) + counters.value("gather_taps", 0) +
                               counters.value("profile_nodes", 0) >
                           0;
  bool specular = false;
  for (const auto& e : info.value("effects", nlohmann::json::array()))
    specular = specular || e == "specular";
  const double seconds = info.value("seconds", 0.0);
  // reused_diffuse: the renderer's own word that it took the layer.
  if (reusedDiffuse && !diffuseWork && info.value("reused_diffuse", true))
    return QObject::tr("Specular recomposed over the kept diffuse, %1 s").arg(seconds, 0, 'f', 2);
  QString text = QObject::tr("%1, %2 s; %3 scattering")
                     .arg(specular ? QObject::tr("Diffuse + specular") : QObject::tr("Diffuse"))
                     .arg(seconds, 0, 'f', 2)
                     .arg(QString::fromStdString(info.value("scattering", "")));
  for (const auto& p : info.value("profiles", nlohmann::json::array())) {
    const double build = p.value("build_seconds", 0.0);
    text += QObject::tr(
                "; profiles: %1 nodes (%2), Gaussian fit misplaces at most %3 % of the "
                "energy")
                .arg(p.value("nodes", 0))
                .arg(build > 0 ? QObject::tr("computed in %1 s").arg(build, 0, 'f', 2)
                               : QObject::tr("cached"))
                .arg(100 * p.value("gaussian_fit_error_max", 0.0), 0, 'f', 1);
  }
  return text;
}

}  // namespace

RenderWorkspace::RenderWorkspace(Session& session, JobQueue& jobs, QWidget* parent)
    : QWidget(parent), session_(session), jobs_(jobs) {
  photo_ = new ImageView(this);
  view_ = new ImageView(this);
  buildControls();
  buildLayout();
  connectSignals();
  mapsChanged();
}

// The settings' widgets, initialised from a default-constructed RenderOptions.
void RenderWorkspace::buildControls() {
  const RenderOptions defaults;
  light_ = new QComboBox(this);
  QStringList lights = {QString::fromStdString(defaults.illuminant), "D65"};
  lights << sixLeds();
  for (const QString& l : lights) light_->addItem(l, l);
  light_->setToolTip(
      tr("the light's spectrum (the six LEDs, the rig's D65 metamer, CIE D65); "
         "the camera stays balanced for the D65 metamer"));
  lighting_ = new QComboBox(this);
  lighting_->addItem(tr("Uniform sphere"), "uniform");
  lighting_->addItem(tr("Point light"), "point");
  lighting_->addItem(tr("Point + uniform"), "point+uniform");
  method_ = new QComboBox(this);
  method_->addItem(tr("Gaussians (fast)"), "gaussians");
  method_->addItem(tr("Exact gather (slow)"), "exact");
  method_->addItem(tr("Homogeneous"), "homogeneous");
  method_->setCurrentIndex(method_->findData(
      QString::fromStdString(std::string(scatteringMethodName(defaults.scattering)))));
  method_->setToolTip(
      tr("how scattering convolves: each texel's profile as fitted Gaussians, each texel's own "
         "tabulated profile (the reference), or one profile for the whole map"));
  quality_ = new QComboBox(this);
  quality_->addItem(tr("Draft profiles"), "draft");
  quality_->addItem(tr("Standard profiles"), "standard");  // the default table
  quality_->addItem(tr("Fine profiles"), "fine");
  quality_->setCurrentIndex(1);
  quality_->setToolTip(
      tr("how many parameter vectors get their own scattering profile (16, 256 "
         "or 2304; the rest interpolate): time against accuracy, see "
         "docs/rendering.md"));
  specModel_ = new QComboBox(this);
  for (SpecularModel m : {SpecularModel::Ggx, SpecularModel::BlinnPhong})
    specModel_->addItem(m == SpecularModel::Ggx ? tr("GGX") : tr("Blinn-Phong"),
                        QString::fromStdString(std::string(specularModelName(m))));
  specModel_->setCurrentIndex(specModel_->findData(
      QString::fromStdString(std::string(specularModelName(defaults.specular.model)))));
  specModel_->setToolTip(tr("the specular lobe"));
  roughness_ = new QDoubleSpinBox(this);
  roughness_->setRange(0.05, 1);
  roughness_->setSingleStep(0.05);
  roughness_->setValue(defaults.specular.roughness);
  roughness_->setToolTip(
      tr("specular roughness; a change recomposes the specular layer over the kept diffuse"));
  specIntensity_ = new QDoubleSpinBox(this);
  specIntensity_->setRange(0, 4);
  specIntensity_->setSingleStep(0.1);
  specIntensity_->setValue(defaults.specular.intensity);
  specIntensity_->setToolTip(tr("specular intensity (× the Fresnel reflectance)"));
  exposure_ = new QDoubleSpinBox(this);
  exposure_->setRange(-8, 8);
  exposure_->setSingleStep(0.25);
  exposure_->setSuffix(tr(" EV"));
  effectsBox_ = new QGroupBox(tr("Effects (only these are computed)"), this);
  auto* effectsRow = new QHBoxLayout(effectsBox_);
  const std::pair<RenderEffect, const char*> names[] = {
      {RenderEffect::Subsurface, "Subsurface scattering"},
      {RenderEffect::Shading, "Shading"},
      {RenderEffect::Shadows, "Shadows"},
      {RenderEffect::Specular, "Specular"},
      {RenderEffect::AmbientOcclusion, "Ambient occlusion"}};
  for (const auto& [effect, name] : names) {
    auto* box = new QCheckBox(tr(name), effectsBox_);
    box->setChecked(effect == RenderEffect::Subsurface || effect == RenderEffect::Specular);
    effectBoxes_[effect] = box;
    effectsRow->addWidget(box);
  }
  renderButton_ = new QPushButton(tr("Render (Ctrl+R)"), this);
  renderButton_->setShortcut(QKeySequence("Ctrl+R"));
  rowButton_ = new QPushButton(tr("Six LEDs"), this);
  rowButton_->setToolTip(tr("the maps under each of the sphere's LEDs (paper Fig. 1)"));
}

void RenderWorkspace::buildLayout() {
  // Two rows, so that the window keeps the width of the other workspaces.
  auto* bar = new QHBoxLayout;
  bar->addWidget(new QLabel(tr("Light"), this));
  bar->addWidget(light_);
  bar->addWidget(new QLabel(tr("Lighting"), this));
  bar->addWidget(lighting_);
  bar->addWidget(new QLabel(tr("Scattering"), this));
  bar->addWidget(method_);
  bar->addWidget(quality_);
  bar->addStretch();
  auto* bar2 = new QHBoxLayout;
  bar2->addWidget(new QLabel(tr("Specular"), this));
  bar2->addWidget(specModel_);
  bar2->addWidget(new QLabel(tr("Roughness"), this));
  bar2->addWidget(roughness_);
  bar2->addWidget(new QLabel(tr("Intensity"), this));
  bar2->addWidget(specIntensity_);
  bar2->addWidget(new QLabel(tr("Exposure"), this));
  bar2->addWidget(exposure_);
  bar2->addStretch();
  bar2->addWidget(renderButton_);
  bar2->addWidget(rowButton_);
  photoTitle_ = new QLabel(this);
  renderTitle_ = new QLabel(this);
  auto* left = new QVBoxLayout;
  left->addWidget(photoTitle_);
  left->addWidget(photo_, 1);
  auto* right = new QVBoxLayout;
  right->addWidget(renderTitle_);
  right->addWidget(view_, 1);
  auto* views = new QHBoxLayout;
  views->addLayout(left, 1);
  views->addLayout(right, 1);
  auto* rowBox = new QGroupBox(tr("Under the six LEDs"), this);
  auto* rowGrid = new QGridLayout(rowBox);
  const QStringList leds = sixLeds();
  for (int i = 0; i < leds.size(); ++i) {
    auto* image = new QLabel(rowBox);
    image->setMinimumSize(80, 60);
    image->setAlignment(Qt::AlignCenter);
    row_.push_back(image);
    rowGrid->addWidget(image, 0, i);
    rowGrid->addWidget(new QLabel(leds[i], rowBox), 1, i, Qt::AlignHCenter);
  }
  summary_ = new QLabel(this);
  summary_->setWordWrap(true);
  auto* v = new QVBoxLayout(this);
  v->addLayout(bar);
  v->addLayout(bar2);
  v->addWidget(effectsBox_);
  v->addLayout(views, 1);
  v->addWidget(rowBox);
  v->addWidget(summary_);
}

void RenderWorkspace::connectSignals() {
  for (auto& [effect, box] : effectBoxes_)
    connect(box, &QCheckBox::toggled, this, [this] { show(); });
  connect(photo_, &ImageView::viewChanged, view_, &ImageView::setView);
  connect(view_, &ImageView::viewChanged, photo_, &ImageView::setView);
  connect(renderButton_, &QPushButton::clicked, this, [this] { render(); });
  connect(rowButton_, &QPushButton::clicked, this, [this] { renderLedRow(); });
  for (QComboBox* c : {light_, lighting_, method_, quality_, specModel_})
    connect(c, &QComboBox::currentIndexChanged, this, [this] { show(); });
  for (QDoubleSpinBox* b : {roughness_, specIntensity_, exposure_})
    connect(b, &QDoubleSpinBox::valueChanged, this, [this] { show(); });
  connect(&session_, &Session::mapsChanged, this, [this] { mapsChanged(); });
  connect(&session_, &Session::photographsChanged, this, [this] { mapsChanged(); });
  connect(&jobs_, &JobQueue::finished, this, [this](int id, bool ok, const QString& error) {
    for (auto it = pending_.begin(); it != pending_.end();)
      if (it->second == id) {
        if (!ok) summary_->setText(error.isEmpty() ? tr("Render cancelled.") : error);
        it = pending_.erase(it);
      } else {
        ++it;
      }
    // Its diffuse layers are kept now (or were never made): later jobs need not wait for them.
    std::erase_if(coming_, [id](const auto& c) { return c.second->job == id; });
    show();
  });
}

void RenderWorkspace::setIlluminant(const QString& light) {
  const int i = light_->findData(light);
  if (i >= 0) light_->setCurrentIndex(i);
}

QString RenderWorkspace::illuminant() const {
  return light_->currentData().toString();
}

void RenderWorkspace::setLighting(const QString& lighting) {
  const int i = lighting_->findData(lighting);
  if (i >= 0) lighting_->setCurrentIndex(i);
}

void RenderWorkspace::setEffects(const std::set<RenderEffect>& effects) {
  for (auto& [effect, box] : effectBoxes_) box->setChecked(effects.count(effect) > 0);
}

std::set<RenderEffect> RenderWorkspace::effects() const {
  std::set<RenderEffect> out;
  for (const auto& [effect, box] : effectBoxes_)
    if (box->isChecked()) out.insert(effect);
  return out;
}

void RenderWorkspace::setScattering(ScatteringMethod m) {
  const int i = method_->findData(QString::fromStdString(std::string(scatteringMethodName(m))));
  if (i >= 0) method_->setCurrentIndex(i);
}

void RenderWorkspace::setQuality(const QString& quality) {
  const int i = quality_->findData(quality);
  if (i >= 0) quality_->setCurrentIndex(i);
}

void RenderWorkspace::setRoughness(double roughness) {
  roughness_->setValue(roughness);
}

void RenderWorkspace::setSpecularIntensity(double intensity) {
  specIntensity_->setValue(intensity);
}

void RenderWorkspace::setSpecularModel(SpecularModel m) {
  const int i = specModel_->findData(QString::fromStdString(std::string(specularModelName(m))));
  if (i >= 0) specModel_->setCurrentIndex(i);
}

RenderOptions RenderWorkspace::options() const {
  RenderOptions o;
  o.lights = lightsFor(lighting_->currentData().toString());
  o.effects = effects();
  // Shadows need a point light: with the uniform sphere alone there is nothing to cast them.
  if (lighting_->currentData().toString() == "uniform") o.effects.erase(RenderEffect::Shadows);
  o.scattering = parseScatteringMethod(method_->currentData().toString().toStdString());
  o.specular.model = parseSpecularModel(specModel_->currentData().toString().toStdString());
  o.specular.roughness = roughness_->value();
  o.specular.intensity = specIntensity_->value();
  const QString quality = quality_->currentData().toString();
  o.profiles.bins = quality == "draft"  ? std::array<int, 4>{4, 1, 4, 1}
                    : quality == "fine" ? std::array<int, 4>{12, 4, 12, 4}
                                        : ProfileTableOptions{}.bins;
  return o;
}

// The effects as rendered (options(): shadows dropped under the uniform sphere), so that a
// setting without effect on the image keeps the render.
QString RenderWorkspace::diffuseKey(const QString& light) const {
  QStringList parts = {light, lighting_->currentData().toString(),
                       method_->currentData().toString(), quality_->currentData().toString()};
  for (RenderEffect e : options().effects)
    parts << QString::fromStdString(std::string(renderEffectName(e)));
  return parts.join('|');
}

QString RenderWorkspace::specularKey() const {
  if (!options().effects.count(RenderEffect::Specular)) return {};
  return QStringList{specModel_->currentData().toString(), QString::number(roughness_->value()),
                     QString::number(specIntensity_->value())}
      .join('|');
}

QString RenderWorkspace::key(const QString& light) const {
  return diffuseKey(light) + '#' + specularKey();
}

void RenderWorkspace::mapsChanged() {
  const std::map<QString, int> pending = std::exchange(pending_, {});
  for (const auto& [k, id] : pending) jobs_.cancel(id);
  done_.clear();
  diffuse_.clear();
  coming_.clear();
  photo_linear_.reset();
  const Photographs photos = session_.photographs();
  const auto maps = session_.maps();
  if (maps && !photos.broadband.isEmpty()) {
    // The photograph, white-balanced to D65 like the renders, read off the UI thread.
    const auto rig = session_.rig();
    const SkinModel* model = &session_.model();
    jobs_.submit(tr("Read the photograph"), [=, this](const JobContext&) -> std::function<void()> {
      PixelOptions o;
      o.encoding = photos.encoding;
      o.whiteLevel = photos.whiteLevel;
      auto photo = std::make_shared<const Image>(photographToLinearSrgb(
          readImage(photos.broadband.toStdString()), o, *rig, model->grid()));
      return [this, photo, maps] {
        if (maps != session_.maps()) return;
        photo_linear_ = photo;
        show();
      };
    });
  }
  show();
}

int RenderWorkspace::render() {
  const QString light = illuminant();
  if (!session_.maps() || done_.count(key(light)) || pending_.count(key(light))) {
    show();
    return 0;
  }
  return submitRenders(tr("Render under %1").arg(light), {light});
}

int RenderWorkspace::renderLedRow() {
  if (!session_.maps()) return 0;
  QStringList lights;
  for (const QString& led : sixLeds())
    if (!done_.count(key(led)) && !pending_.count(key(led))) lights << led;
  if (lights.isEmpty()) {
    show();
    return 0;
  }
  return submitRenders(tr("Render under the six LEDs"), lights);
}

// A diffuse layer a queued render will make, for specular-only renders queued after it: the
// queue runs one job at a time, so a later job finds it filled (null if the maker failed).
struct RenderWorkspace::DiffuseSlot {
  int job = 0;  // the job that fills it
  std::mutex mutex;
  std::shared_ptr<const std::vector<float>> layer;
};

// One job through the render workflow for `lights` at the current settings; each finished
// render is kept under its settings' key and its diffuse layer under its diffuse key. A light
// whose diffuse layer is kept or being made (only the specular settings changed) reuses it.
int RenderWorkspace::submitRenders(const QString& title, const QStringList& lights) {
  const auto maps = session_.maps();
  const auto rig = session_.rig();
  workflows::RenderWorkflowOptions o;
  o.maps = maps;
  o.model = &session_.model();
  o.render = options();
  o.illuminants.clear();
  const bool specular = o.render.effects.count(RenderEffect::Specular) > 0;
  QStringList keys, diffuseKeys;
  std::vector<std::shared_ptr<const std::vector<float>>> kept;
  std::vector<std::shared_ptr<DiffuseSlot>> from, fill;  // per light: read at start, or filled
  bool reusesAll = true;
  for (const QString& light : lights) {
    o.illuminants.push_back(light.toStdString());
    keys << key(light);
    const QString dk = diffuseKeys.emplace_back(diffuseKey(light));
    const auto k = specular ? diffuse_.find(dk) : diffuse_.end();
    const auto c = specular && k == diffuse_.end() ? coming_.find(dk) : coming_.end();
    kept.push_back(k == diffuse_.end() ? nullptr : k->second);
    from.push_back(c == coming_.end() ? nullptr : c->second);
    fill.push_back(kept.back() || from.back() ? nullptr : std::make_shared<DiffuseSlot>());
    reusesAll = reusesAll && !fill.back();
  }
  const QString jobTitle =
      reusesAll ? tr("Recompose the specular layer (%1)").arg(lights.join(", ")) : title;
  const int id = jobs_.submit(jobTitle, [=, this](const JobContext& ctx) -> std::function<void()> {
    workflows::RenderWorkflowOptions run = o;
    std::vector<std::shared_ptr<const std::vector<float>>> reuse = kept;
    for (std::size_t i = 0; i < reuse.size(); ++i)
      if (from[i]) {
        const std::lock_guard lock(from[i]->mutex);
        reuse[i] = from[i]->layer;
      }
    if (std::any_of(reuse.begin(), reuse.end(), [](const auto& d) { return d != nullptr; }))
      run.reuseDiffuse = reuse;
    workflows::RenderWorkflowResult r = workflows::renderWorkflow(*rig, run, ctx);
    struct Done {
      QString key, diffuseKey;
      std::shared_ptr<const Rendered> rendered;
      std::shared_ptr<const std::vector<float>> diffuse;
    };
    std::vector<Done> out;
    for (std::size_t i = 0; i < r.renders.size(); ++i) {
      auto& one = r.renders[i];
      const auto diffuse = one.diffuseLayer ? one.diffuseLayer : reuse[i];
      if (fill[i]) {
        const std::lock_guard lock(fill[i]->mutex);
        fill[i]->layer = diffuse;
      }
      const auto q = static_cast<qsizetype>(i);
      out.push_back({keys[q], diffuseKeys[q],
                     std::make_shared<const Rendered>(
                         Rendered{std::move(one.image), std::move(one.info), reuse[i] != nullptr}),
                     diffuse});
    }
    return [this, out, maps] {
      if (maps != session_.maps()) return;
      for (const auto& d : out) {
        done_[d.key] = d.rendered;
        if (d.diffuse) diffuse_[d.diffuseKey] = d.diffuse;
      }
      show();
    };
  });
  for (const QString& k : keys) pending_[k] = id;
  for (std::size_t i = 0; i < fill.size(); ++i)
    if (fill[i]) {
      fill[i]->job = id;
      coming_[diffuseKeys[static_cast<qsizetype>(i)]] = fill[i];
    }
  show();
  return id;
}

bool RenderWorkspace::hasRender() const {
  return done_.count(key(illuminant())) > 0;
}

int RenderWorkspace::ledRowRenders() const {
  int n = 0;
  for (const QString& led : sixLeds()) n += done_.count(key(led)) ? 1 : 0;
  return n;
}

QString RenderWorkspace::summary() const {
  return summary_->text();
}

const Image* RenderWorkspace::linearRender() const {
  const auto it = done_.find(key(illuminant()));
  return it == done_.end() ? nullptr : &it->second->linear;
}

nlohmann::json RenderWorkspace::renderInfo() const {
  return renderInfo(illuminant());
}

nlohmann::json RenderWorkspace::renderInfo(const QString& light) const {
  const auto it = done_.find(key(light));
  return it == done_.end() ? nlohmann::json() : it->second->info;
}

void RenderWorkspace::show() {
  const auto maps = session_.maps();
  const double ev = exposure_->value();
  renderButton_->setEnabled(maps != nullptr);
  rowButton_->setEnabled(maps != nullptr);
  photo_->setImage(photo_linear_ ? renderLinearSrgb(*photo_linear_, ev, 1) : QImage());
  photoTitle_->setText(photo_linear_
                           ? tr("<b>Photograph</b> (broadband shot, white-balanced to D65)")
                           : tr("<b>Photograph</b>: none (fit a capture in this session)"));
  const QString light = illuminant(), k = key(light);
  const auto it = done_.find(k);
  view_->setImage(it == done_.end() ? QImage() : renderLinearSrgb(it->second->linear, ev, 1));
  QStringList effectNames;
  for (RenderEffect e : effects())
    effectNames << QString::fromStdString(std::string(renderEffectName(e)));
  renderTitle_->setText(
      tr("<b>Render</b> under %1, %2 — %3")
          .arg(light, lighting_->currentText(),
               effectNames.isEmpty() ? tr("no effects (the albedo)") : effectNames.join(", ")));
  const QStringList leds = sixLeds();
  for (int i = 0; i < leds.size(); ++i) {
    const auto r = done_.find(key(leds[i]));
    row_[static_cast<std::size_t>(i)]->setPixmap(
        r == done_.end() ? QPixmap()
                         : QPixmap::fromImage(renderLinearSrgb(r->second->linear, ev, 1)
                                                  .scaled(160, 120, Qt::KeepAspectRatio,
                                                          Qt::SmoothTransformation)));
  }
  if (!maps) {
    summary_->setText(tr("Open or fit parameter maps to render them."));
    return;
  }
  if (pending_.count(k)) {
    summary_->setText(tr("Rendering under %1… (progress in the job list)").arg(light));
    return;
  }
  if (it == done_.end()) {
    const bool kept = !specularKey().isEmpty() && diffuse_.count(diffuseKey(light));
    summary_->setText(
        kept ? tr("Press Render to recompose the specular layer over the kept diffuse layer.")
             : tr("Press Render for these settings, or Six LEDs for the paper's Fig. 1 row."));
    return;
  }
  summary_->setText(describe(it->second->info, it->second->reusedDiffuse));
}

}  // namespace skin::ui

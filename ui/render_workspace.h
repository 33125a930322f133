#pragma once
// Render: the maps relit with heterogeneous subsurface scattering and a specular layer (paper
// §7.1) under a chosen light, beside the photograph; effect toggles, the lighting, the
// scattering method, and the paper's Fig. 1 row under each of the sphere's six LEDs. Every
// render is a job; finished renders are kept per setting, and a change of the specular settings
// alone recomposes the specular layer over the kept diffuse layer (RenderOptions::reuseDiffuse).
#include <QWidget>
#include <map>
#include <memory>
#include <set>

#include "core/io/image_io.h"
#include "core/render/render.h"
#include "ui/job_queue.h"
#include "ui/session.h"

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QGroupBox;
class QLabel;
class QPushButton;

namespace skin::ui {

class ImageView;

class RenderWorkspace : public QWidget {
  Q_OBJECT
 public:
  RenderWorkspace(Session& session, JobQueue& jobs, QWidget* parent = nullptr);

  void setIlluminant(const QString& light);  // "W27" … "Blue", "d65-metamer", "D65"
  QString illuminant() const;
  // "uniform" (the sphere all around), "point" (a lamp up and to the left), "point+uniform".
  void setLighting(const QString& lighting);
  void setEffects(const std::set<RenderEffect>& effects);
  std::set<RenderEffect> effects() const;
  void setScattering(ScatteringMethod m);
  // The profile table's resolution: "draft" (16 profiles), "standard" (256), "fine" (2304);
  // skinstudio bench --filter render.profile-table prints what each costs and gains.
  void setQuality(const QString& quality);
  void setRoughness(double roughness);
  void setSpecularIntensity(double intensity);
  void setSpecularModel(SpecularModel m);
  // Queues the render for the current settings unless it is kept; returns the job id or 0.
  int render();
  // Queues the six-LED row (W27, W40, W57, Red, Green, Blue); returns the job id or 0.
  int renderLedRow();
  bool hasRender() const;     // for the current settings
  int ledRowRenders() const;  // of the current effects and lighting, 0..6
  QString summary() const;
  // The render of the current settings (linear sRGB) and its info with counters; null when none.
  const Image* linearRender() const;
  nlohmann::json renderInfo() const;
  nlohmann::json renderInfo(const QString& light) const;  // under that light, other settings kept
  ImageView* renderView() const { return view_; }

 private:
  void buildControls();
  void buildLayout();
  void connectSignals();
  RenderOptions options() const;  // the settings, without the light's colour
  int submitRenders(const QString& title, const QStringList& lights);
  // What the diffuse layer depends on (the light, lighting, effects, scattering, quality), what
  // only the specular layer does (empty when specular is off), and the render's key: both.
  QString diffuseKey(const QString& light) const;
  QString specularKey() const;
  QString key(const QString& light) const;
  void mapsChanged();
  void show();

  Session& session_;
  JobQueue& jobs_;
  ImageView *photo_, *view_;
  QComboBox *light_, *lighting_, *method_, *quality_, *specModel_;
  std::map<RenderEffect, QCheckBox*> effectBoxes_;
  QGroupBox* effectsBox_ = nullptr;
  QDoubleSpinBox *roughness_, *specIntensity_, *exposure_;
  QPushButton *renderButton_, *rowButton_;
  QLabel *summary_, *photoTitle_, *renderTitle_;
  std::vector<QLabel*> row_;
  struct Rendered {
    Image linear;
    nlohmann::json info;
    bool reusedDiffuse = false;  // submitted over a kept diffuse layer
  };
  std::map<QString, std::shared_ptr<const Rendered>> done_;
  // Per diffuse key, the view's diffuse layer of a finished render (for specular-only changes),
  // and the one a queued render will make.
  std::map<QString, std::shared_ptr<const std::vector<float>>> diffuse_;
  struct DiffuseSlot;
  std::map<QString, std::shared_ptr<DiffuseSlot>> coming_;
  std::map<QString, int> pending_;
  std::shared_ptr<const Image> photo_linear_;
};

}  // namespace skin::ui

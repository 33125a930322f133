#pragma once
// Fit: the two shots (or one), the rig profile, the method and a quality preset whose expected
// accuracy and time were measured on this machine; the fit runs as a job and its maps open in
// Inspect.
#include <QWidget>
#include <array>

#include "ui/job_queue.h"
#include "ui/session.h"

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QLineEdit;
class QPushButton;

namespace skin::ui {

struct FitPreset {
  QString name;
  std::array<int, 4> bins;
};
const std::vector<FitPreset>& fitPresets();  // Draft, Standard, Best

class FitWorkspace : public QWidget {
  Q_OBJECT
 public:
  FitWorkspace(Session& session, JobQueue& jobs, QWidget* parent = nullptr);

  void setBroadband(const QString& path);
  void setBlueMix(const QString& path);
  void setPreset(const QString& name);
  void setMethod(const QString& name);  // "lut" | "lut-refine" | "nn"
  void setNetworkFile(const QString& path);
  // The decoding, as the user sets it: a chosen value is used even where the shots' metadata
  // says otherwise (the fit says so). Until then the form follows the broadband shot's metadata
  // (workflows::readShotMetadata), shown under the fields.
  void setEncoding(const QString& name);  // "linear" | "srgb" | "camera"
  void setWhiteLevel(double level);
  QString shotSettingsText() const;  // what the form took from the shot's metadata
  QString statusText() const;        // the last fit's outcome (with its warnings)
  // Queues the fit into a new <outputBase>-<time>.exr in the session folder; returns the job id
  // (0 when the form is incomplete: the reason is shown).
  int startFit(const QString& outputBase = "maps");
  // Queues the measurement of every preset on a small synthetic capture (cached per machine,
  // model and rig).
  int measurePresets();
  int measurePreset(const QString& name);
  bool presetMeasured(const QString& name) const;
  // On by default: the first fit with a preset is preceded by its measurement.
  void setMeasureOnFirstUse(bool on) { measureOnFirstUse_ = on; }
  QString presetSummary(const QString& name) const;  // what the preset label shows

 signals:
  void mapsReady(const QString& path);
  void demoRequested();

 private:
  void refreshPresetLabel();
  void syncFromSession();
  // Reads the broadband shot's metadata into the encoding and white level the user has not
  // chosen (the defaults when it has none) and says where they came from.
  void followShotMetadata();

  Session& session_;
  JobQueue& jobs_;
  QLineEdit *broadband_, *blueMix_, *mask_, *rig_, *network_;
  QCheckBox* spatial_;
  QComboBox *encoding_, *mode_, *method_, *preset_;
  QDoubleSpinBox* whiteLevel_;
  QLabel *presetInfo_, *status_, *shotSettings_;
  QPushButton *run_, *measure_, *demo_;
  int lastFit_ = 0;
  bool measureOnFirstUse_ = true;
  bool whiteLevelChosen_ = false, encodingChosen_ = false;
  bool followingMetadata_ = false;  // the form's own changes are not the user's choices
};

}  // namespace skin::ui

#pragma once
// Compare: the photograph and the reconstruction from the maps side by side with synchronised
// zoom and pan, an A/B flip, a wipe, and the ΔE00 map with its legend (paper Fig. 7 and 18).
// Reconstructions are computed as jobs and kept per illuminant.
#include <QWidget>
#include <map>
#include <memory>

#include "core/io/image_io.h"
#include "core/maps/maps_ops.h"
#include "ui/job_queue.h"
#include "ui/map_render.h"
#include "ui/session.h"

class QButtonGroup;
class QComboBox;
class QDoubleSpinBox;
class QGroupBox;
class QLabel;
class QPushButton;
class QSlider;
class QTimer;
class QUndoStack;

namespace skin::ui {

class ImageView;

class CompareWorkspace : public QWidget {
  Q_OBJECT
 public:
  enum class Layout { SideBySide, Flip, Wipe, DeltaE };
  CompareWorkspace(Session& session, JobQueue& jobs, QWidget* parent = nullptr);

  // "W27" … "Blue", "d65-metamer", "D65", or a spectrum file. Queues the reconstruction unless
  // it is cached; returns the job id or 0.
  int setIlluminant(const QString& light);
  QString illuminant() const;
  void setLayout(Layout l);
  bool hasReconstruction(const QString& light) const { return recon_.count(light) > 0; }
  QString summary() const;  // the ΔE00 line under the views
  bool deltaELegendShown() const;
  // The paper's physiological edits (§7), previewed live, applied with undo and redo, saved as a
  // new bundle (the opened one is never overwritten).
  void setEditStrengths(const EditStrengths& s);
  EditStrengths editStrengths() const;
  bool previewReady() const;
  bool applyEdits();     // false until the preview for the current strengths is ready
  int saveEditedMaps();  // job id; the file name is new
  QUndoStack* undoStack() const { return undo_; }
  ImageView* photoView() const { return photo_; }
  ImageView* reconstructionView() const { return recon_view_; }

 private:
  void mapsChanged();
  QGroupBox* createEdits();
  static std::shared_ptr<const Image> loadPhotograph(const Photographs& p, const RigProfile& rig,
                                                     const SkinModel& model);
  void show();
  void previewEdits();

  Session& session_;
  JobQueue& jobs_;
  ImageView *photo_, *recon_view_;
  ColorLegend* legend_;
  QComboBox* light_;
  QDoubleSpinBox *exposure_, *gamma_;
  QButtonGroup* layout_;
  QLabel *summary_, *photoTitle_, *reconTitle_;
  std::shared_ptr<const Image> photoLinear_;
  QString photoError_;
  struct Reconstruction {
    Image linear;
    std::vector<float> deltaE;  // against the photograph (d65-metamer only)
    CompareStats stats;
    std::shared_ptr<const Image> photo;  // as linear sRGB, read by the job when not yet loaded
    QString photoError;
  };
  std::map<QString, std::shared_ptr<const Reconstruction>> recon_;
  std::map<QString, int> pending_;
  Layout mode_ = Layout::SideBySide;

  QSlider *tan_, *drain_, *flush_;
  QLabel* editInfo_;
  QPushButton *applyEdit_, *saveEdit_;
  QUndoStack* undo_;
  QTimer* previewTimer_;
  struct Preview {
    EditStrengths strengths;
    QString light;
    std::shared_ptr<const MapBundle> source, edited;
    Image linear;
  };
  std::shared_ptr<const Preview> preview_;
  int previewJob_ = 0;
  bool ownChange_ = false;  // the session's maps changed by an edit here: keep the undo stack
};

}  // namespace skin::ui

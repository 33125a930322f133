#pragma once
// Compare: the photograph and the reconstruction from the maps side by side with synchronised
// zoom and pan, an A/B flip, a wipe, and the ΔE00 map with its legend (paper Fig. 7 and 18).
// Reconstructions are computed as jobs and kept per illuminant.
#include <QWidget>
#include <map>
#include <memory>

#include "core/fit/maps_ops.h"
#include "core/io/image_io.h"
#include "ui/job_queue.h"
#include "ui/map_render.h"
#include "ui/session.h"

class QButtonGroup;
class QComboBox;
class QDoubleSpinBox;
class QLabel;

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
  ImageView* photoView() const { return photo_; }
  ImageView* reconstructionView() const { return recon_view_; }

 private:
  void mapsChanged();
  void loadPhotograph();
  void show();

  Session& session_;
  JobQueue& jobs_;
  ImageView *photo_, *recon_view_;
  ColorLegend* legend_;
  QComboBox* light_;
  QDoubleSpinBox* exposure_;
  QButtonGroup* layout_;
  QLabel *summary_, *photoTitle_, *reconTitle_;
  std::shared_ptr<const Image> photoLinear_;
  QString photoError_;
  struct Reconstruction {
    Image linear;
    std::vector<float> deltaE;  // against the photograph (d65-metamer only)
    CompareStats stats;
  };
  std::map<QString, std::shared_ptr<const Reconstruction>> recon_;
  std::map<QString, int> pending_;
  Layout mode_ = Layout::SideBySide;
};

}  // namespace skin::ui

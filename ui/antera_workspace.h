#pragma once
// Antera: import a Miravex Antera 3D export (paper §5.1) in three steps — assign the files to
// their roles (or find them in a folder), say how each scalar map is stored (grayscale, or false
// colour through a colormap over a value range), choose pitch, mode and LUT quality — then the
// import runs as a job, shows the remap statistics and opens the map bundle in Inspect.
#include <QWidget>

#include "core/fit/antera.h"
#include "ui/job_queue.h"
#include "ui/session.h"

class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QLineEdit;

namespace skin::ui {

class AnteraWorkspace : public QWidget {
  Q_OBJECT
 public:
  AnteraWorkspace(Session& session, JobQueue& jobs, QWidget* parent = nullptr);

  // Fills the roles from the files in a folder; returns the error, or empty.
  QString findFiles(const QString& folder);
  void setInputs(const AnteraInputs& in);
  AnteraInputs inputs() const;
  void setMode(const QString& mode);  // "augmented" | "albedo-only"
  void setPreset(const QString& preset);
  int startImport();  // job id, 0 when the form is incomplete (the reason is shown)
  QString remapText() const;

 signals:
  void mapsReady(const QString& path);

 private:
  struct ScalarRow {
    QLineEdit* file;
    QComboBox* storage;  // gray | jet | a CSV colormap file
    QLineEdit* colormapFile;
    QDoubleSpinBox *min, *max;
  };
  ScalarRow scalarRow(const QString& role);
  ScalarMapSpec spec(const ScalarRow& r) const;
  void setSpec(ScalarRow& r, const ScalarMapSpec& s);

  Session& session_;
  JobQueue& jobs_;
  QLineEdit *albedo_, *height_;
  QComboBox *albedoEncoding_, *mode_, *preset_;
  QDoubleSpinBox *pitch_, *heightScale_;
  ScalarRow pigmentation_, redness_;
  QLabel *status_, *remap_;
  QWidget* rowsHost_ = nullptr;
  int lastImport_ = 0;
};

}  // namespace skin::ui

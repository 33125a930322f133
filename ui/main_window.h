#pragma once
// The main window: a side bar of workspaces (Fit, Inspect, Compare, Antera, Calibration, Capture),
// the session's folder, the job queue and the log as docks; recent folders and window state in
// QSettings; drag-and-drop of files and folders; "Open demo" simulates a capture so a new user
// reaches maps in a few clicks.
#include <QMainWindow>

#include "ui/job_queue.h"
#include "ui/session.h"

class QFileSystemModel;
class QListView;
class QListWidget;
class QMenu;
class QPlainTextEdit;
class QStackedWidget;
class QTreeWidget;

namespace skin::ui {

class AnteraWorkspace;
class CalibrationWorkspace;
class CaptureWorkspace;
class RenderWorkspace;
class CompareWorkspace;
class FitWorkspace;
class InspectWorkspace;
class ThumbnailModel;

class MainWindow : public QMainWindow {
  Q_OBJECT
 public:
  explicit MainWindow(QWidget* parent = nullptr);
  ~MainWindow() override;

  // "fit" | "inspect" | "compare" | "antera" | "calibration" | "capture"; false for an unknown
  // name.
  bool showWorkspace(const QString& name);
  QString currentWorkspace() const;
  // A folder (session), a map bundle (Inspect) or a shot (Fit). Errors go to the status bar and
  // the log, and are returned.
  QString openPath(const QString& path);
  // Simulates a face capture pair into a new folder and opens it; returns the job id.
  int openDemo();

  Session& session() { return session_; }
  JobQueue& jobs() { return jobs_; }
  FitWorkspace* fit() const { return fit_; }
  InspectWorkspace* inspect() const { return inspect_; }
  CompareWorkspace* compare() const { return compare_; }
  AnteraWorkspace* antera() const { return antera_; }
  CalibrationWorkspace* calibration() const { return calibration_; }
  CaptureWorkspace* capture() const { return capture_; }
  RenderWorkspace* render() const { return render_; }
  ThumbnailModel* thumbnails() const { return thumbnails_; }

 protected:
  void closeEvent(QCloseEvent*) override;
  void dragEnterEvent(QDragEnterEvent*) override;
  void dropEvent(QDropEvent*) override;

 private:
  void buildMenus();
  void refreshJobs();
  void refreshRecent();
  void addRecent(const QString& folder);

  // Members go before the child widgets do; the queue (declared last) first of all: it waits for
  // the running job, which may still use the session.
  Session session_;
  JobQueue jobs_;
  QListWidget* sidebar_;
  QStackedWidget* stack_;
  FitWorkspace* fit_;
  InspectWorkspace* inspect_;
  CompareWorkspace* compare_;
  AnteraWorkspace* antera_;
  CalibrationWorkspace* calibration_;
  CaptureWorkspace* capture_;
  RenderWorkspace* render_;
  QFileSystemModel* files_;
  ThumbnailModel* thumbnails_;
  QListView* fileList_;
  QTreeWidget* jobList_;
  QPlainTextEdit* log_;
  QMenu* recent_;
};

// Log lines from every QLoggingCategory, for the log panel (installed once per process).
void installLogSink(QPlainTextEdit* panel);

}  // namespace skin::ui

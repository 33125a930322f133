#include "ui/main_window.h"

#include <QAction>
#include <QApplication>
#include <QCloseEvent>
#include <QDateTime>
#include <QDir>
#include <QDockWidget>
#include <QFileDialog>
#include <QFileInfo>
#include <QFileSystemModel>
#include <QHeaderView>
#include <QListView>
#include <QListWidget>
#include <QLoggingCategory>
#include <QMenuBar>
#include <QMessageBox>
#include <QMimeData>
#include <QPlainTextEdit>
#include <QPointer>
#include <QProgressBar>
#include <QPushButton>
#include <QSettings>
#include <QSplitter>
#include <QStackedWidget>
#include <QStandardPaths>
#include <QStatusBar>
#include <QTreeWidget>
#include <QUrl>
#include <QVBoxLayout>
#include <mutex>

#include "core/util/error.h"
#include "core/util/json_io.h"
#include "core/workflows/simulate_workflow.h"
#include "ui/about_dialog.h"
#include "ui/antera_workspace.h"
#include "ui/calibration_workspace.h"
#include "ui/capture_workspace.h"
#include "ui/compare_workspace.h"
#include "ui/fit_workspace.h"
#include "ui/inspect_workspace.h"
#include "ui/render_workspace.h"
#include "ui/thumbnail_model.h"

Q_LOGGING_CATEGORY(lcWindow, "skinstudio.window")

namespace skin::ui {

namespace {

const QStringList kWorkspaces = {"fit",         "inspect", "compare", "antera",
                                 "calibration", "capture", "render"};

std::mutex logMutex;
QPointer<QPlainTextEdit> logPanel;
QtMessageHandler previousHandler = nullptr;

void logHandler(QtMsgType type, const QMessageLogContext& context, const QString& message) {
  if (previousHandler) previousHandler(type, context, message);
  std::lock_guard lock(logMutex);
  if (!logPanel) return;
  const char* level = type == QtWarningMsg    ? "warning"
                      : type == QtCriticalMsg ? "error"
                      : type == QtDebugMsg    ? "debug"
                                              : "info";
  const QString line = QString("%1 %2 %3: %4")
                           .arg(QDateTime::currentDateTime().toString("HH:mm:ss"),
                                context.category ? context.category : "default", level, message);
  QMetaObject::invokeMethod(logPanel, [panel = logPanel, line] {
    if (panel) panel->appendPlainText(line);
  });
}

}  // namespace

void installLogSink(QPlainTextEdit* panel) {
  std::lock_guard lock(logMutex);
  logPanel = panel;
  if (!previousHandler) previousHandler = qInstallMessageHandler(logHandler);
}

MainWindow::MainWindow(QWidget* parent) : QMainWindow(parent) {
  setWindowTitle(tr("skinstudio"));
  setAcceptDrops(true);
  setObjectName("skinstudio-main");

  sidebar_ = new QListWidget(this);
  sidebar_->addItems({tr("Fit"), tr("Inspect"), tr("Compare"), tr("Antera"), tr("Calibration"),
                      tr("Capture"), tr("Render")});
  sidebar_->setMaximumWidth(110);
  sidebar_->setMinimumWidth(80);
  sidebar_->setToolTip(tr("Workspaces (Ctrl+1 … Ctrl+7)"));
  stack_ = new QStackedWidget(this);
  fit_ = new FitWorkspace(session_, jobs_, stack_);
  inspect_ = new InspectWorkspace(session_, stack_);
  compare_ = new CompareWorkspace(session_, jobs_, stack_);
  antera_ = new AnteraWorkspace(session_, jobs_, stack_);
  calibration_ = new CalibrationWorkspace(session_, jobs_, stack_);
  capture_ = new CaptureWorkspace(session_, jobs_, fit_, stack_);
  render_ = new RenderWorkspace(session_, jobs_, stack_);
  stack_->addWidget(fit_);
  stack_->addWidget(inspect_);
  stack_->addWidget(compare_);
  stack_->addWidget(antera_);
  stack_->addWidget(calibration_);
  stack_->addWidget(capture_);
  stack_->addWidget(render_);
  auto* centre = new QSplitter(this);
  centre->addWidget(sidebar_);
  centre->addWidget(stack_);
  centre->setStretchFactor(1, 1);
  centre->setSizes({100, 1100});
  setCentralWidget(centre);
  connect(sidebar_, &QListWidget::currentRowChanged, stack_, &QStackedWidget::setCurrentIndex);
  sidebar_->setCurrentRow(0);

  // The session folder: captures and map bundles.
  files_ = new QFileSystemModel(this);
  files_->setNameFilters(
      {"*.exr", "*.tif", "*.tiff", "*.png", "*.jpg", "*.jpeg", "*.cr2", "*.json"});
  files_->setNameFilterDisables(false);
  thumbnails_ = new ThumbnailModel(files_, this);
  fileList_ = new QListView(this);
  fileList_->setModel(thumbnails_);
  fileList_->setIconSize(QSize(ThumbnailModel::kSize, ThumbnailModel::kSize));
  fileList_->setUniformItemSizes(true);  // virtualised: large folders stay fast
  auto* filesDock = new QDockWidget(tr("Session"), this);
  filesDock->setObjectName("session-dock");
  filesDock->setWidget(fileList_);
  addDockWidget(Qt::LeftDockWidgetArea, filesDock);
  connect(fileList_, &QListView::activated, this, [this](const QModelIndex& i) {
    openPath(files_->filePath(thumbnails_->mapToSource(i)));
  });
  connect(&session_, &Session::folderChanged, this, [this](const QString& folder) {
    fileList_->setRootIndex(thumbnails_->mapFromSource(files_->setRootPath(folder)));
    addRecent(folder);
    setWindowTitle(tr("skinstudio — %1").arg(folder));
  });

  // Jobs: progress, ETA, cancel.
  jobList_ = new QTreeWidget(this);
  jobList_->setHeaderLabels({tr("job"), tr("state"), tr("progress"), tr("time"), tr("left")});
  jobList_->header()->setSectionResizeMode(0, QHeaderView::Stretch);
  jobList_->setRootIsDecorated(false);
  auto* cancel = new QPushButton(tr("Cancel"), this);
  cancel->setShortcut(QKeySequence(Qt::Key_Escape));
  cancel->setToolTip(tr("Cancel the selected job, or all (Esc)"));
  connect(cancel, &QPushButton::clicked, this, [this] {
    const auto items = jobList_->selectedItems();
    if (items.isEmpty())
      jobs_.cancelAll();
    else
      for (auto* it : items) jobs_.cancel(it->data(0, Qt::UserRole).toInt());
  });
  auto* jobsBox = new QWidget(this);
  auto* jobsLayout = new QVBoxLayout(jobsBox);
  jobsLayout->setContentsMargins(2, 2, 2, 2);
  jobsLayout->addWidget(jobList_);
  jobsLayout->addWidget(cancel);
  auto* jobsDock = new QDockWidget(tr("Jobs"), this);
  jobsDock->setObjectName("jobs-dock");
  jobsDock->setWidget(jobsBox);
  addDockWidget(Qt::BottomDockWidgetArea, jobsDock);
  connect(&jobs_, &JobQueue::changed, this, [this] { refreshJobs(); });
  connect(&jobs_, &JobQueue::finished, this, [this](int id, bool ok, const QString& error) {
    const auto info = jobs_.info(id);
    statusBar()->showMessage(ok ? tr("%1: done in %2").arg(info.title, formatSeconds(info.seconds))
                             : error.isEmpty() ? tr("%1: cancelled").arg(info.title)
                                               : tr("%1: %2").arg(info.title, error));
    if (!ok && !error.isEmpty()) qCWarning(lcWindow).noquote() << info.title << error;
  });

  log_ = new QPlainTextEdit(this);
  log_->setReadOnly(true);
  log_->setMaximumBlockCount(5000);
  auto* logDock = new QDockWidget(tr("Log"), this);
  logDock->setObjectName("log-dock");
  logDock->setWidget(log_);
  addDockWidget(Qt::BottomDockWidgetArea, logDock);
  tabifyDockWidget(jobsDock, logDock);
  jobsDock->raise();
  installLogSink(log_);

  connect(fit_, &FitWorkspace::mapsReady, this, [this] { showWorkspace("inspect"); });
  connect(fit_, &FitWorkspace::demoRequested, this, [this] { openDemo(); });
  connect(antera_, &AnteraWorkspace::mapsReady, this, [this] { showWorkspace("inspect"); });
  buildMenus();
  statusBar()->showMessage(tr("Open a session folder or a map bundle, or try File → Open demo."));

  QSettings settings;
  restoreGeometry(settings.value("window/geometry").toByteArray());
  restoreState(settings.value("window/state").toByteArray());
  if (!settings.contains("window/geometry")) {
    resize(1280, 800);
    resizeDocks({filesDock}, {200}, Qt::Horizontal);
    resizeDocks({jobsDock}, {150}, Qt::Vertical);
  }
}

MainWindow::~MainWindow() {
  jobs_.cancelAll();
}

void MainWindow::buildMenus() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(tr("Open &folder…"), QKeySequence::Open, this, [this] {
    const QString d =
        QFileDialog::getExistingDirectory(this, tr("Session folder"), session_.folder());
    if (!d.isEmpty()) openPath(d);
  });
  file->addAction(tr("Open f&ile…"), QKeySequence("Ctrl+Shift+O"), this, [this] {
    const QString f = QFileDialog::getOpenFileName(
        this, tr("Open a map bundle or a shot"), session_.folder(),
        tr("Images and map bundles (*.exr *.tif *.tiff *.png *.jpg *.jpeg *.cr2)"));
    if (!f.isEmpty()) openPath(f);
  });
  file->addAction(tr("Open &demo"), QKeySequence("Ctrl+D"), this, [this] { openDemo(); });
  recent_ = file->addMenu(tr("&Recent folders"));
  refreshRecent();
  file->addSeparator();
  file->addAction(tr("&Quit"), QKeySequence::Quit, this, &QWidget::close);
  QMenu* view = menuBar()->addMenu(tr("&View"));
  for (int i = 0; i < kWorkspaces.size(); ++i)
    view->addAction(sidebar_->item(i)->text(), QKeySequence(QString("Ctrl+%1").arg(i + 1)), this,
                    [this, i] { sidebar_->setCurrentRow(i); });
  QMenu* help = menuBar()->addMenu(tr("&Help"));
  help->addAction(tr("&About skinstudio"), this, [this] { AboutDialog(this).exec(); });
}

bool MainWindow::showWorkspace(const QString& name) {
  const int i = static_cast<int>(kWorkspaces.indexOf(name));
  if (i < 0) return false;
  sidebar_->setCurrentRow(i);
  return true;
}

QString MainWindow::currentWorkspace() const {
  return kWorkspaces.value(stack_->currentIndex());
}

QString MainWindow::openPath(const QString& path) {
  const QFileInfo info(path);
  QString error;
  try {
    if (!info.exists()) fail(path.toStdString(), ": no such file or folder");
    if (info.fileName() == "session.json") {
      // A capture session (the desktop opens one by its session.json): its film strip.
      capture_->openSession(info.absolutePath());
      session_.setFolder(info.absolutePath());
      showWorkspace("capture");
    } else if (info.isDir()) {
      session_.setFolder(info.absoluteFilePath());
      // A simulated capture says how to read its shots (manifest.json "fit").
      const QDir dir(info.absoluteFilePath());
      if (QFileInfo::exists(dir.filePath("manifest.json"))) {
        // A manifest that does not read (damaged, hostile) is said and the folder opened as is.
        try {
          const auto m = readJsonFile(dir.filePath("manifest.json").toStdString());
          interpretJson(dir.filePath("manifest.json").toStdString(), [&] {
            if (m.is_object() && m.contains("files") && m.contains("fit")) {
              Photographs p;
              for (const auto& e : m["files"]) {
                const QString name = dir.filePath(QString::fromStdString(e.value("file", "")));
                if (e.value("shot", "") == "broadband") p.broadband = name;
                if (e.value("shot", "") == "blue-mix") p.blueMix = name;
                if (e.value("shot", "") == "chart") calibration_->setChartPhoto(name);
              }
              if (QFileInfo::exists(dir.filePath("mask.png"))) p.mask = dir.filePath("mask.png");
              p.encoding = parseInputEncoding(m["fit"].value("input_encoding", "linear"));
              p.whiteLevel = m["fit"].value("white_level", 1.0);
              if (!p.broadband.isEmpty()) session_.setPhotographs(p);
            }
          });
        } catch (const Error& e) {
          QMessageBox::warning(this, tr("Simulated capture"), QString::fromStdString(e.what()));
        }
      }
      showWorkspace("fit");
    } else if (info.suffix().compare("exr", Qt::CaseInsensitive) == 0 && [&] {
                 try {
                   auto maps = std::make_shared<const MapBundle>(
                       readMapBundle(info.absoluteFilePath().toStdString()));
                   if (session_.folder().isEmpty()) session_.setFolder(info.absolutePath());
                   session_.setMaps(maps, info.absoluteFilePath());
                   return true;
                 } catch (const Error&) {
                   return false;  // an EXR that is not a bundle: a shot
                 }
               }()) {
      showWorkspace("inspect");
    } else {
      readImage(info.absoluteFilePath().toStdString());  // fails with a clear message if unusable
      if (session_.folder().isEmpty()) session_.setFolder(info.absolutePath());
      fit_->setBroadband(info.absoluteFilePath());
      showWorkspace("fit");
    }
    statusBar()->showMessage(tr("Opened %1").arg(path));
  } catch (const std::exception& e) {
    error = QString::fromUtf8(e.what());
    statusBar()->showMessage(error);
    qCWarning(lcWindow).noquote() << error;
  }
  return error;
}

int MainWindow::openDemo() {
  const QString root =
      QStandardPaths::writableLocation(QStandardPaths::GenericDataLocation) + "/skinstudio/demo";
  const QString dir =
      QDir(root).filePath("demo-" + QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss-zzz"));
  QDir().mkpath(root);
  return jobs_.submit(tr("Simulate a demo capture"),
                      [this, dir](const JobContext& ctx) -> std::function<void()> {
                        // A face in the sphere, seen by a camera with sensor noise (paper §4).
                        workflows::SimulateOptions o;
                        o.scene.subject.width = 360;
                        o.scene.subject.height = 300;
                        o.scene.effects = {Effect::Noise};
                        o.scene.chartShot = true;  // for the Calibration workspace
                        o.source = "demo scene";
                        o.output = dir.toStdString();
                        o.model = session_.model().config();
                        const auto r = workflows::simulateWorkflow(o, ctx);
                        // The face's outline, so that the fit leaves the noisy background out.
                        writeImage((dir + "/mask.png").toStdString(),
                                   channelImage(r.result.truth, "mask"), PixelFormat::UInt8);
                        return [this, dir] { openPath(dir); };
                      });
}

void MainWindow::refreshJobs() {
  const auto all = jobs_.jobs();
  if (jobList_->topLevelItemCount() > static_cast<int>(all.size())) jobList_->clear();  // pruned
  while (jobList_->topLevelItemCount() < static_cast<int>(all.size())) {
    auto* item = new QTreeWidgetItem(jobList_);
    jobList_->setItemWidget(item, 2, new QProgressBar(jobList_));
  }
  for (std::size_t k = 0; k < all.size(); ++k) {
    const auto& j = all[k];
    auto* item = jobList_->topLevelItem(static_cast<int>(k));
    item->setData(0, Qt::UserRole, j.id);
    item->setText(0, j.title + (j.stage.isEmpty() ? QString() : " — " + j.stage));
    item->setText(1, jobStateName(j.state));
    item->setToolTip(0, j.error);
    if (auto* bar = qobject_cast<QProgressBar*>(jobList_->itemWidget(item, 2)))
      bar->setValue(static_cast<int>(j.fraction * 100));
    item->setText(3, formatSeconds(j.seconds));
    item->setText(4, j.state == JobQueue::State::Running ? formatSeconds(j.etaSeconds) : QString());
  }
}

void MainWindow::addRecent(const QString& folder) {
  QSettings settings;
  QStringList recent = settings.value("recent/folders").toStringList();
  recent.removeAll(folder);
  recent.prepend(folder);
  while (recent.size() > 10) recent.removeLast();
  settings.setValue("recent/folders", recent);
  refreshRecent();
}

void MainWindow::refreshRecent() {
  if (!recent_) return;
  recent_->clear();
  const QStringList recent = QSettings().value("recent/folders").toStringList();
  for (const QString& f : recent) recent_->addAction(f, this, [this, f] { openPath(f); });
  recent_->setEnabled(!recent.isEmpty());
}

void MainWindow::closeEvent(QCloseEvent* e) {
  if (jobs_.busy() &&
      QMessageBox::question(this, tr("Jobs are running"),
                            tr("Cancel the running jobs and quit? Nothing half-done is kept.")) !=
          QMessageBox::Yes) {
    e->ignore();
    return;
  }
  jobs_.cancelAll();
  QSettings settings;
  settings.setValue("window/geometry", saveGeometry());
  settings.setValue("window/state", saveState());
  e->accept();
}

void MainWindow::dragEnterEvent(QDragEnterEvent* e) {
  if (e->mimeData()->hasUrls()) e->acceptProposedAction();
}

void MainWindow::dropEvent(QDropEvent* e) {
  for (const QUrl& url : e->mimeData()->urls())
    if (url.isLocalFile()) openPath(url.toLocalFile());
}

}  // namespace skin::ui

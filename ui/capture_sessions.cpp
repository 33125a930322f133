#include <QCheckBox>
#include <QComboBox>
#include <QDateTime>
#include <QDir>
#include <QFileInfo>
#include <QLabel>
#include <QLineEdit>
#include <QListWidget>
#include <QPushButton>
#include <QRegularExpression>
#include <QSignalBlocker>
#include <QTimer>
#include <algorithm>
#include <functional>

#include "core/io/image_io.h"
#include "core/util/error.h"
#include "core/workflows/fit_workflow.h"
#include "hardware/capture/capture_session.h"
#include "hardware/capture/journal.h"
#include "hardware/capture/sphere_lights.h"
#include "ui/capture_display.h"
#include "ui/capture_workspace.h"
#include "ui/fit_workspace.h"

// The Capture workspace's sessions: capture, resume, close and verify as jobs, the progress read
// from the journal, the film strip, and the fits of every view.
namespace skin::ui {

// "Detected on start": the sessions folder's interrupted sessions, offered for resume or close.
void CaptureWorkspace::refreshInterrupted() {
  interrupted_.clear();
  for (const auto& p : capture::session::interrupted(sessionsFolder().toStdString()))
    interrupted_ << QString::fromStdString(p.string());
  const bool any = !interrupted_.isEmpty();
  interruptedText_->setText(
      any ? tr("Interrupted session: %1%2 — resume it (the rest is captured again) or close it "
               "as it is; nothing captured is lost either way.")
                .arg(QFileInfo(interrupted_.front()).fileName(),
                     interrupted_.size() > 1 ? tr(" (and %1 more)").arg(interrupted_.size() - 1)
                                             : QString())
          : QString());
  resume_->setVisible(any);
  close_->setVisible(any);
  resume_->setEnabled(any && connected());
  const QSignalBlocker block(sessions_);
  sessions_->clear();
  for (const QString& s : sessions())
    sessions_->addItem(
        QFileInfo(s).fileName() + (interrupted_.contains(s) ? tr(" (interrupted)") : QString()), s);
  sessions_->setCurrentIndex(std::max(0, sessions_->findData(lastSession_)));
}

QStringList CaptureWorkspace::sessions() const {
  QStringList out;
  const QDir root(sessionsFolder());
  for (const QFileInfo& f : root.entryInfoList(QDir::Dirs | QDir::NoDotAndDotDot, QDir::Time))
    if (QFileInfo::exists(QDir(f.filePath()).filePath("session.json"))) out << f.filePath();
  return out;
}

void CaptureWorkspace::openSession(const QString& dir) {
  if (dir.isEmpty()) return;
  try {
    lastState_ = QString::fromStdString(capture::session::stateOf(dir.toStdString()));
  } catch (const std::exception& e) {
    status_->setText(QString::fromUtf8(e.what()));
    return;
  }
  status_->setText(tr("%1: %2").arg(dir, lastState_));
  showSession(dir);
}

int CaptureWorkspace::captureSession() {
  if (!connected()) {
    status_->setText(tr("Connect the rig first."));
    return 0;
  }
  capture::CapturePreset preset;
  try {
    preset = capture::CapturePreset::load(preset_->currentText().trimmed().toStdString());
  } catch (const std::exception& e) {
    status_->setText(QString::fromUtf8(e.what()));
    return 0;
  }
  setLiveView(false);
  const QString subject = subject_->text().trimmed();
  QString base = subject.isEmpty() ? QString("session") : subject;
  base.replace(QRegularExpression("[^A-Za-z0-9._-]"), "_");
  const QDir root(sessionsFolder());
  QString dir =
      root.filePath(base + "-" + QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss"));
  for (int n = 2; QFileInfo::exists(dir); ++n)
    dir = root.filePath(QString("%1-%2-%3")
                            .arg(base, QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss"))
                            .arg(n));
  capture::SessionInfo info;
  info.subject = subject.toStdString();
  info.rigSource =
      session_.rigFile().isEmpty() ? "built-in default" : session_.rigFile().toStdString();
  std::shared_ptr<RigHolder> holder = rig_;
  for (auto* t : tiles_) {
    t->setWarning(QString());
    t->setProgress(0, 1);
  }
  capturing_ = dir;
  poll_->start();
  status_->setText(tr("Capturing %1…").arg(dir));
  return jobs_.submit(
      tr("Capture %1").arg(QFileInfo(dir).fileName()),
      [holder, preset, info, dir, this](const JobContext& ctx) {
        std::lock_guard lock(holder->mutex);
        if (!holder->connection) fail("the rig is not connected");
        capture::SessionInfo i = info;
        i.fitHint = holder->connection->fitHint;
        capture::SphereLights lights(holder->connection->ledPort, holder->profile);
        const auto r = capture::session::run(
            dir.toStdString(), preset, i, holder->profile, *holder->connection->rig, lights, ctx,
            [](const std::string& m) { qCInfo(lcCapture).noquote() << QString::fromStdString(m); });
        const nlohmann::json led = lights.status();
        return std::function<void()>([this, r, dir, led] {
          poll_->stop();
          pollJournal();
          capturing_.clear();
          showLed(led);
          lastState_ = QString::fromStdString(r.state);
          status_->setText(r.state == "complete"
                               ? tr("%1: complete.").arg(dir)
                               : tr("%1: interrupted at %2. Resume captures the rest.")
                                     .arg(dir, QString::fromStdString(r.interruption)));
          showSession(dir);
          refreshInterrupted();
          emit sessionFinished(dir, lastState_);
        });
      });
}

int CaptureWorkspace::sessionJob(const QString& title, const QString& dir, SessionAction action) {
  std::shared_ptr<RigHolder> holder = rig_;
  if (action == SessionAction::Resume) {
    if (!connected()) {
      status_->setText(tr("Connect the rig first."));
      return 0;
    }
    setLiveView(false);
    capturing_ = dir;
    poll_->start();
  }
  return jobs_.submit(title, [holder, dir, action, this](const JobContext& ctx) {
    const std::filesystem::path path = dir.toStdString();
    auto log = [](const std::string& m) {
      qCInfo(lcCapture).noquote() << QString::fromStdString(m);
    };
    QString text, state;
    if (action == SessionAction::Verify) {
      const capture::VerifyReport v = capture::session::verify(path, ctx);
      text = tr("%1: %2, %3 file(s) checked, %4")
                 .arg(dir, QString::fromStdString(v.state))
                 .arg(v.files)
                 .arg(v.ok() ? tr("ok") : tr("NOT OK"));
      for (const auto& p : v.problems)
        text += "\n" + QString::fromStdString(p.severity + ": " +
                                              (p.path.empty() ? "" : p.path + ": ") + p.message);
      state = QString::fromStdString(v.state);
    } else {
      capture::SessionResult r;
      if (action == SessionAction::Close) {
        r = capture::session::close(path, log);
      } else {
        std::lock_guard lock(holder->mutex);
        if (!holder->connection) fail("the rig is not connected");
        capture::SphereLights lights(holder->connection->ledPort,
                                     capture::session::rigProfileOf(path));
        r = capture::session::resume(path, *holder->connection->rig, lights, ctx, log);
      }
      state = QString::fromStdString(r.state);
      text = tr("%1: %2 (%3 file(s) recovered, %4 partial download(s) removed)")
                 .arg(dir, state)
                 .arg(r.recovered.size())
                 .arg(r.removedPartials.size());
      if (!r.interruption.empty())
        text += tr("; interrupted at %1").arg(QString::fromStdString(r.interruption));
    }
    return std::function<void()>([this, dir, text, state, action] {
      if (action == SessionAction::Resume) {
        poll_->stop();
        pollJournal();
        capturing_.clear();
      }
      status_->setText(text);
      if (action != SessionAction::Verify) {
        lastState_ = state;
        showSession(dir);
        refreshInterrupted();
        emit sessionFinished(dir, state);
      }
    });
  });
}

int CaptureWorkspace::resumeSession(const QString& dir) {
  return sessionJob(tr("Resume %1").arg(QFileInfo(dir).fileName()), dir, SessionAction::Resume);
}
int CaptureWorkspace::closeSession(const QString& dir) {
  return sessionJob(tr("Close %1").arg(QFileInfo(dir).fileName()), dir, SessionAction::Close);
}
int CaptureWorkspace::verifySession(const QString& dir) {
  if (dir.isEmpty()) return 0;
  return sessionJob(tr("Verify %1").arg(QFileInfo(dir).fileName()), dir, SessionAction::Verify);
}

// Per-camera progress and warnings from the journal the capture is writing.
void CaptureWorkspace::pollJournal() {
  if (capturing_.isEmpty()) return;
  const capture::CaptureProgress p = capture::readProgress(capturing_.toStdString());
  if (!p.started) return;  // not created yet
  for (int i = 0; i < cameraNames_.size() && i < static_cast<int>(tiles_.size()); ++i) {
    const auto it = p.cameras.find(cameraNames_[i].toStdString());
    CameraTile* tile = tiles_[static_cast<std::size_t>(i)];
    tile->setProgress(it == p.cameras.end() ? 0 : it->second.files, p.filesPerCamera);
    if (it != p.cameras.end() && !it->second.warning.empty())
      tile->setWarning(QString::fromStdString(it->second.warning));
  }
}

// The film strip of a session: every journaled file, thumbnails made in a job.
void CaptureWorkspace::showSession(const QString& dir) {
  lastSession_ = dir;
  session_.setFolder(dir);  // the Session panel lists its cameras' folders and, later, the maps
  verify_->setEnabled(true);
  strip_->clear();
  QStringList paths;
  for (const std::string& rel : capture::readProgress(dir.toStdString()).files)
    paths << QDir(dir).filePath(QString::fromStdString(rel));
  // By camera, then shot (the journal has them in download order): <camera>_<light>_<shot>.ext.
  auto key = [](const QString& p) {
    const QString stem = QFileInfo(p).completeBaseName();
    return QFileInfo(p).dir().dirName() + "/" + stem.section('_', -1) + stem;
  };
  std::sort(paths.begin(), paths.end(),
            [&](const QString& a, const QString& b) { return key(a) < key(b); });
  for (const QString& p : paths) {
    auto* item = new QListWidgetItem(QFileInfo(p).fileName(), strip_);
    item->setData(Qt::UserRole, p);
    item->setToolTip(p);
  }
  bool pairs = false;
  try {
    pairs = !capture::session::viewPairs(dir.toStdString()).empty();
  } catch (const Error&) {
  }
  fitAll_->setEnabled(pairs);
  const bool linear = emulated_, normalise = normalise_->isChecked();
  jobs_.submit(
      tr("Thumbnails of %1").arg(QFileInfo(dir).fileName()),
      [paths, linear, normalise, this](const JobContext& ctx) {
        std::vector<QImage> icons(static_cast<std::size_t>(paths.size()));
        parallelFor(
            icons.size(),
            [&](std::size_t b, std::size_t e) {
              for (std::size_t i = b; i < e; ++i) {
                try {
                  icons[i] = displayOf(readImage(paths[static_cast<int>(i)].toStdString()), linear,
                                       normalise, kStripIcon);
                } catch (const Error&) {
                  // left without an icon; verify names unreadable files
                }
              }
            },
            ctx, 1);
        return std::function<void()>([this, paths, icons] {
          for (int i = 0; i < strip_->count() && i < paths.size(); ++i)
            if (strip_->item(i)->data(Qt::UserRole).toString() == paths[i] &&
                !icons[static_cast<std::size_t>(i)].isNull())
              strip_->item(i)->setIcon(QPixmap::fromImage(icons[static_cast<std::size_t>(i)]));
        });
      });
}

// One fit workflow per camera (workflows::fitPhotographs, as the Fit workspace runs it), with
// the session's fit hint for the decoding and the chosen quality's LUT from the session's cache.
int CaptureWorkspace::fitAllViews() {
  if (lastSession_.isEmpty()) return 0;
  std::vector<capture::ViewPair> pairs;
  nlohmann::json info;
  try {
    pairs = capture::session::viewPairs(lastSession_.toStdString());
    info = capture::session::readInfo(lastSession_.toStdString());
  } catch (const std::exception& e) {
    status_->setText(QString::fromUtf8(e.what()));
    return 0;
  }
  session_.setFolder(lastSession_);  // the maps go next to the captures
  FitOptions o;
  try {
    if (info.contains("fit_hint")) {
      o.pixels.encoding = parseInputEncoding(info["fit_hint"].value("input_encoding", "linear"));
      o.pixels.whiteLevel = info["fit_hint"].value("white_level", 1.0);
    }
  } catch (const std::exception& e) {
    status_->setText(QString::fromUtf8(e.what()));
    return 0;
  }
  const FitPreset preset = fitPresets().at(static_cast<std::size_t>(fitQuality_->currentIndex()));
  Session* session = &session_;
  const std::shared_ptr<const RigProfile> rig = session_.rig();
  int last = 0;
  for (const auto& p : pairs) {
    const QString camera = QString::fromStdString(p.camera);
    const QString out = session_.newFileName("maps-" + camera, "exr");
    workflows::FitPhotographsOptions w;
    w.broadband = p.broadband.string();
    w.blueMix = p.blueMix.string();
    w.fit = o;
    w.output = out.toStdString();  // a new name: never replaces a file
    w.preset = preset.name.toStdString();
    last = jobs_.submit(
        tr("Fit %1 (%2)").arg(camera, preset.name),
        [w, session, rig, preset, out](const JobContext& ctx) -> std::function<void()> {
          workflows::FitPhotographsOptions options = w;
          options.model = &session->model();
          options.rig = rig.get();
          options.lutProvider = [session, preset](const std::string& condition,
                                                  const JobContext& c) {
            return workflows::LutWithSource{
                session->lut(condition, preset.bins, c),
                {{"cached", true}, {"preset", preset.name.toStdString()}}};
          };
          options.searchProvider = [session](const std::shared_ptr<const Lut>& lut,
                                             const FitOptions& fo, const JobContext& c) {
            return session->lutSearch(lut, fo, c);
          };
          auto maps =
              std::make_shared<const MapBundle>(workflows::fitPhotographs(options, ctx).maps);
          return [session, maps, out] { session->setMaps(maps, out); };
        });
  }
  status_->setText(tr("Queued %n fit(s) of %1 (%2); the maps appear in the Session panel.", nullptr,
                      static_cast<int>(pairs.size()))
                       .arg(QFileInfo(lastSession_).fileName(), preset.name));
  return last;
}

}  // namespace skin::ui

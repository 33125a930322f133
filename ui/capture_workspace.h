#pragma once
// The Capture workspace (docs/user-guide.md "Capture a session"): the rig dashboard — nine camera
// tiles with name, connection, battery, the last frame and flashing warnings — live view of every
// camera under the D65 metamer or the blue mix, the LED panel (light, levels, temperatures,
// faults, the blue-light exposure budget), the capture of a session with progress per camera,
// the session's film strip, verification, resume or close of an interrupted session, and one
// action that queues a fit of every camera's pair (the fit workflow). All hardware work runs as
// jobs, off the UI thread. "Use the emulated rig" connects the built-in emulated rig; Connect uses
// it too when no camera answers, and says so. capture_workspace.cpp: the layout, the rig and live
// view; capture_sessions.cpp: sessions, their journal and film strip, the fits; capture_tiles.cpp:
// the camera tiles and frames for the screen.
#include <QFrame>
#include <QImage>
#include <QPointer>
#include <QStringList>
#include <QWidget>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "ui/job_queue.h"
#include "ui/session.h"

class QCheckBox;
class QComboBox;
class QLabel;
class QLineEdit;
class QListWidget;
class QProgressBar;
class QPushButton;
class QTimer;

namespace skin::ui {

class FitWorkspace;
struct RigHolder;

class CameraTile : public QFrame {
  Q_OBJECT
 public:
  explicit CameraTile(QWidget* parent = nullptr);
  void setCamera(const QString& name, const QString& detail);
  void setState(const QString& state, bool ok);
  void setBattery(const QString& battery);
  void setFrame(const QImage& frame);
  void setWarning(const QString& warning);  // empty: none; otherwise it flashes
  void setProgress(int done, int total);
  QString warning() const { return warning_; }
  bool hasFrame() const { return hasFrame_; }
  void flash(bool on);

 private:
  QLabel *name_, *state_, *battery_, *image_, *warningLabel_;
  QProgressBar* progress_;
  QString warning_;
  bool hasFrame_ = false;
};

class CaptureWorkspace : public QWidget {
  Q_OBJECT
 public:
  CaptureWorkspace(Session& session, JobQueue& jobs, FitWorkspace* fit, QWidget* parent = nullptr);
  ~CaptureWorkspace() override;

  // The detected cameras, or the built-in emulated rig when none answers (the rig status says
  // so); the job's id, the tiles fill when it finishes.
  int connectRig();
  // The built-in emulated rig, without looking for cameras ("Use the emulated rig").
  int useEmulatedRig();
  bool connected() const { return cameraCount_ > 0; }
  int cameraCount() const { return cameraCount_; }
  bool emulated() const { return emulated_; }
  void setLiveView(bool on);
  bool liveViewOn() const { return liveJob_ != 0; }
  void setLiveLight(const QString& preset);  // "d65m" | "d65m-blue"
  int grabFrames();                          // one frame from every camera (no loop)
  int framesShown() const { return framesShown_; }
  CameraTile* tile(int i) const { return tiles_.at(static_cast<std::size_t>(i)); }
  nlohmann::json ledStatus() const { return ledStatus_; }

  void setSessionsFolder(const QString& folder);
  QString sessionsFolder() const;
  void setSubject(const QString& subject);
  void setPreset(const QString& nameOrFile);
  // Stops live view, captures a new session; returns the job id (0 when not connected).
  int captureSession();
  int resumeSession(const QString& dir);
  int closeSession(const QString& dir);
  int verifySession(const QString& dir);
  QString lastSession() const { return lastSession_; }
  QString lastState() const { return lastState_; }
  QString statusText() const;
  QStringList filmStrip() const;  // the files of the session on show, as listed
  QStringList interruptedSessions() const { return interrupted_; }
  QStringList sessions() const;          // the sessions in the sessions folder, newest first
  void openSession(const QString& dir);  // shows its film strip; Verify and Fit act on it
  // Queues a fit of every camera's broadband and blue-mix pair (the fit workflow, at the chosen
  // quality); the maps go to the session folder as maps-<camera>-….exr. Returns the last job id.
  int fitAllViews();
  void setFitQuality(const QString& preset);  // "Draft" | "Standard" | "Best"

 signals:
  void sessionFinished(const QString& dir, const QString& state);

 private:
  void showRig(const nlohmann::json& rig);
  void showFrames(const std::vector<QImage>& frames, const std::vector<std::string>& errors,
                  const nlohmann::json& led);
  void showLed(const nlohmann::json& led);
  void showSession(const QString& dir);
  void pollJournal();
  void refreshInterrupted();
  int startLiveJob(bool loop);
  int startConnect(bool emulatedOnly);
  enum class SessionAction { Resume, Close, Verify };
  int sessionJob(const QString& title, const QString& dir, SessionAction action);
  QWidget* buildLedPanel();
  QWidget* buildSessionPanel();
  void wireSignals();

  Session& session_;
  JobQueue& jobs_;
  FitWorkspace* fit_;
  std::shared_ptr<RigHolder> rig_;
  std::vector<CameraTile*> tiles_;
  QLabel *rigStatus_, *status_, *ledText_, *interruptedText_;
  QProgressBar* blueBudget_;
  QComboBox *light_, *preset_, *sessions_, *fitQuality_;
  QCheckBox *live_, *normalise_;
  QLineEdit *folder_, *subject_;
  QPushButton *connect_, *emulatedRig_, *capture_, *verify_, *resume_, *close_, *fitAll_;
  QListWidget* strip_;
  QTimer *flash_, *poll_;
  int cameraCount_ = 0;
  bool emulated_ = false;
  int liveJob_ = 0;
  int framesShown_ = 0;
  bool flashOn_ = false;
  nlohmann::json ledStatus_;
  QString lastSession_, lastState_, capturing_;
  QStringList interrupted_;
  QStringList cameraNames_;
};

}  // namespace skin::ui

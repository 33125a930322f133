#include "ui/capture_workspace.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDir>
#include <QFormLayout>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QListWidget>
#include <QProgressBar>
#include <QPushButton>
#include <QSignalBlocker>
#include <QStandardPaths>
#include <QTimer>
#include <QVBoxLayout>
#include <chrono>
#include <cmath>
#include <functional>
#include <thread>

#include "core/util/error.h"
#include "hardware/capture/capture_preset.h"
#include "hardware/capture/rig_connection.h"
#include "hardware/capture/sphere_lights.h"
#include "ui/capture_display.h"
#include "ui/file_field.h"
#include "ui/fit_workspace.h"

namespace skin::ui {

namespace {

capture::LightSetting lightNamed(const QString& preset) {
  capture::LightSetting l;
  l.preset = preset.toStdString();
  return l;
}

}  // namespace

CaptureWorkspace::CaptureWorkspace(Session& session, JobQueue& jobs, FitWorkspace* fit,
                                   QWidget* parent)
    : QWidget(parent),
      session_(session),
      jobs_(jobs),
      fit_(fit),
      rig_(std::make_shared<RigHolder>()) {
  connect_ = new QPushButton(tr("Connect"), this);
  connect_->setToolTip(
      tr("find the cameras and the LED controller (the built-in emulated rig "
         "when none is found)"));
  emulatedRig_ = new QPushButton(tr("Use the emulated rig"), this);
  emulatedRig_->setToolTip(
      tr("connect the built-in emulated rig (Canon EOS emulators and the LED "
         "controller emulator) without looking for cameras"));
  rigStatus_ = new QLabel(tr("Not connected."), this);
  rigStatus_->setWordWrap(true);
  live_ = new QCheckBox(tr("Live view"), this);
  live_->setShortcut(QKeySequence("Ctrl+L"));
  live_->setEnabled(false);
  light_ = new QComboBox(this);
  light_->addItem(tr("D65 metamer"), "d65m");
  light_->addItem(tr("D65 metamer + blue"), "d65m-blue");
  light_->setToolTip(tr("the light live view is shown under (lights are off otherwise)"));
  normalise_ = new QCheckBox(tr("Normalise brightness"), this);
  normalise_->setChecked(true);
  normalise_->setToolTip(
      tr("scale each frame so its brightest 1 % are near white (display "
         "only; the files are untouched)"));

  auto* grid = new QGridLayout;
  grid->setSpacing(4);
  for (int i = 0; i < 9; ++i) {
    auto* t = new CameraTile(this);
    tiles_.push_back(t);
    grid->addWidget(t, i / 3, i % 3);
  }

  QWidget* ledBox = buildLedPanel();
  QWidget* sessionBox = buildSessionPanel();
  auto* top = new QHBoxLayout;
  top->addWidget(connect_);
  top->addWidget(emulatedRig_);
  top->addWidget(live_);
  top->addWidget(normalise_);
  top->addWidget(rigStatus_, 1);
  auto* side = new QVBoxLayout;
  side->addWidget(ledBox);
  side->addWidget(sessionBox);
  side->addStretch();
  auto* middle = new QHBoxLayout;
  middle->addLayout(grid, 3);
  middle->addLayout(side, 1);
  auto* v = new QVBoxLayout(this);
  auto* title = new QLabel(tr("<h2>Capture</h2>Check the rig, preview both lights, capture the "
                              "pair from every camera and hand the session to fitting."),
                           this);
  title->setWordWrap(true);
  v->addWidget(title);
  v->addLayout(top);
  v->addLayout(middle, 1);
  auto* stripBar = new QHBoxLayout;
  stripBar->addWidget(new QLabel(tr("Session captures"), this));
  stripBar->addWidget(sessions_);
  stripBar->addStretch();
  v->addLayout(stripBar);
  v->addWidget(strip_);

  wireSignals();
  refreshInterrupted();
}

// The LED panel: the light live view is shown under, levels, temperatures, faults, blue dose.
QWidget* CaptureWorkspace::buildLedPanel() {
  ledText_ = new QLabel(tr("LED controller: not connected"), this);
  ledText_->setWordWrap(true);
  ledText_->setTextFormat(Qt::RichText);
  blueBudget_ = new QProgressBar(this);
  blueBudget_->setFormat(tr("blue dose %p % of the budget"));
  blueBudget_->setValue(0);
  auto* ledBox = new QGroupBox(tr("LED sphere"), this);
  auto* ledLayout = new QVBoxLayout(ledBox);
  ledLayout->addWidget(light_);
  ledLayout->addWidget(ledText_);
  ledLayout->addWidget(blueBudget_);

  return ledBox;
}

// The session panel: folder, subject, protocol, capture, verify, fit, recovery, status.
QWidget* CaptureWorkspace::buildSessionPanel() {
  folder_ = new QLineEdit(this);
  folder_->setText(QDir(QStandardPaths::writableLocation(QStandardPaths::DocumentsLocation))
                       .filePath("skinstudio-sessions"));
  subject_ = new QLineEdit(this);
  subject_->setPlaceholderText(tr("the subject's id (recorded in session.json)"));
  preset_ = new QComboBox(this);
  preset_->setEditable(true);
  for (const auto& n : capture::CapturePreset::builtInNames())
    preset_->addItem(QString::fromStdString(n));
  preset_->setToolTip(tr("a built-in protocol or a preset file (skinstudio capture preset)"));
  capture_ = new QPushButton(tr("Capture"), this);
  capture_->setShortcut(QKeySequence("Ctrl+Return"));
  capture_->setToolTip(tr("run the protocol on every camera (Ctrl+Return)"));
  capture_->setEnabled(false);
  verify_ = new QPushButton(tr("Verify"), this);
  fitAll_ = new QPushButton(tr("Fit every view"), this);
  fitAll_->setToolTip(tr("queue a fit of each camera's pair at the chosen quality"));
  fitQuality_ = new QComboBox(this);
  for (const FitPreset& p : fitPresets()) fitQuality_->addItem(p.name);
  fitQuality_->setCurrentIndex(1);  // Standard, as the Fit form
  fitQuality_->setToolTip(tr("the LUT resolution of the fits of every view"));
  fitAll_->setEnabled(false);
  verify_->setEnabled(false);
  interruptedText_ = new QLabel(this);
  interruptedText_->setWordWrap(true);
  interruptedText_->setStyleSheet("color: #c62828;");
  resume_ = new QPushButton(tr("Resume"), this);
  close_ = new QPushButton(tr("Close as is"), this);
  resume_->setVisible(false);
  close_->setVisible(false);
  status_ = new QLabel(this);
  status_->setWordWrap(true);
  status_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  sessions_ = new QComboBox(this);
  sessions_->setToolTip(tr("the sessions in the sessions folder, newest first"));
  sessions_->setMinimumContentsLength(24);
  strip_ = new QListWidget(this);
  strip_->setViewMode(QListView::IconMode);
  strip_->setFlow(QListView::LeftToRight);
  strip_->setWrapping(false);
  strip_->setIconSize(QSize(kStripIcon, kStripIcon));
  strip_->setFixedHeight(kStripIcon + 44);
  strip_->setMovement(QListView::Static);

  auto* form = new QFormLayout;
  form->addRow(tr("Sessions folder"), fileField(folder_, this));
  form->addRow(tr("Subject"), subject_);
  form->addRow(tr("Protocol"), preset_);
  form->addRow(tr("Fit quality"), fitQuality_);
  auto* sessionBox = new QGroupBox(tr("Session"), this);
  auto* sessionLayout = new QVBoxLayout(sessionBox);
  sessionLayout->addLayout(form);
  auto* buttons = new QHBoxLayout;
  buttons->addWidget(capture_);
  buttons->addWidget(verify_);
  buttons->addWidget(fitAll_);
  sessionLayout->addLayout(buttons);
  sessionLayout->addWidget(interruptedText_);
  auto* recovery = new QHBoxLayout;
  recovery->addWidget(resume_);
  recovery->addWidget(close_);
  recovery->addStretch();
  sessionLayout->addLayout(recovery);
  sessionLayout->addWidget(status_);

  return sessionBox;
}

void CaptureWorkspace::wireSignals() {
  flash_ = new QTimer(this);
  flash_->setInterval(500);
  connect(flash_, &QTimer::timeout, this, [this] {
    flashOn_ = !flashOn_;
    for (auto* t : tiles_) t->flash(flashOn_);
  });
  flash_->start();
  poll_ = new QTimer(this);
  poll_->setInterval(200);
  connect(poll_, &QTimer::timeout, this, [this] { pollJournal(); });

  connect(connect_, &QPushButton::clicked, this, [this] { connectRig(); });
  connect(emulatedRig_, &QPushButton::clicked, this, [this] { useEmulatedRig(); });
  connect(live_, &QCheckBox::toggled, this, [this](bool on) { setLiveView(on); });
  connect(light_, &QComboBox::currentIndexChanged, this, [this] {
    if (liveJob_) {
      setLiveView(false);
      setLiveView(true);
    }
  });
  connect(capture_, &QPushButton::clicked, this, [this] { captureSession(); });
  connect(verify_, &QPushButton::clicked, this, [this] { verifySession(lastSession_); });
  connect(fitAll_, &QPushButton::clicked, this, [this] { fitAllViews(); });
  connect(resume_, &QPushButton::clicked, this, [this] {
    if (!interrupted_.isEmpty()) resumeSession(interrupted_.front());
  });
  connect(close_, &QPushButton::clicked, this, [this] {
    if (!interrupted_.isEmpty()) closeSession(interrupted_.front());
  });
  connect(folder_, &QLineEdit::editingFinished, this, [this] { refreshInterrupted(); });
  connect(sessions_, &QComboBox::activated, this,
          [this](int i) { openSession(sessions_->itemData(i).toString()); });
  connect(strip_, &QListWidget::itemActivated, this, [this](QListWidgetItem* item) {
    session_.setFolder(lastSession_);
    fit_->setBroadband(item->data(Qt::UserRole).toString());
  });
}

CaptureWorkspace::~CaptureWorkspace() = default;

QString CaptureWorkspace::statusText() const {
  return status_->text();
}

void CaptureWorkspace::setSessionsFolder(const QString& folder) {
  folder_->setText(folder);
  refreshInterrupted();
}
QString CaptureWorkspace::sessionsFolder() const {
  return folder_->text().trimmed();
}
void CaptureWorkspace::setSubject(const QString& subject) {
  subject_->setText(subject);
}
void CaptureWorkspace::setFitQuality(const QString& preset) {
  fitQuality_->setCurrentIndex(std::max(0, fitQuality_->findText(preset)));
}
void CaptureWorkspace::setPreset(const QString& nameOrFile) {
  preset_->setCurrentText(nameOrFile);
}

QStringList CaptureWorkspace::filmStrip() const {
  QStringList out;
  for (int i = 0; i < strip_->count(); ++i) out << strip_->item(i)->text();
  return out;
}

int CaptureWorkspace::connectRig() {
  return startConnect(false);
}

int CaptureWorkspace::useEmulatedRig() {
  return startConnect(true);
}

int CaptureWorkspace::startConnect(bool emulatedOnly) {
  std::shared_ptr<RigHolder> holder = rig_;
  const std::shared_ptr<const RigProfile> profile = session_.rig();
  setLiveView(false);
  const QString title = emulatedOnly ? tr("Connect the emulated rig") : tr("Connect the rig");
  return jobs_.submit(title, [holder, profile, emulatedOnly, this](const JobContext&) {
    std::lock_guard lock(holder->mutex);
    holder->connection.reset();  // a reconnect closes the cameras first
    capture::RigConnectionOptions o;
    if (emulatedOnly) o.source = capture::RigSource::Emulated;
    o.rig.log = [](const std::string& m) {
      qCInfo(lcCapture).noquote() << QString::fromStdString(m);
    };
    o.names = camera::CameraNames::load();
    holder->connection =
        std::make_unique<capture::RigConnection>(capture::connectRig(std::move(o)));
    holder->profile = *profile;
    auto& rig = *holder->connection->rig;
    nlohmann::json cameras = nlohmann::json::array();
    const auto health = rig.health();
    for (std::size_t i = 0; i < rig.cameras().size(); ++i) {
      const auto& c = rig.cameras()[i];
      std::string battery;
      try {
        battery = rig.setting(static_cast<int>(i), "batterylevel");
      } catch (const Error&) {
        // not reported by this camera
      }
      cameras.push_back({{"name", c.name},
                         {"product", c.product.empty() ? c.model : c.product},
                         {"port", c.port},
                         {"serial", c.serial},
                         {"battery", battery},
                         {"state", i < health.size() ? health[i].state : "ok"}});
    }
    nlohmann::json led = nlohmann::json::object();
    if (!holder->connection->ledPort.empty()) {
      capture::SphereLights lights(holder->connection->ledPort, holder->profile);
      led = lights.status();
    }
    const nlohmann::json r = {{"cameras", cameras},
                              {"emulated", holder->connection->emulated},
                              {"notice", holder->connection->notice},
                              {"led_port", holder->connection->ledPort},
                              {"advice", rig.advice()},
                              {"led", led}};
    return std::function<void()>([this, r] { showRig(r); });
  });
}

void CaptureWorkspace::showRig(const nlohmann::json& r) {
  cameraCount_ = static_cast<int>(r["cameras"].size());
  emulated_ = r["emulated"].get<bool>();
  cameraNames_.clear();
  for (int i = 0; i < 9; ++i) {
    CameraTile* t = tiles_[static_cast<std::size_t>(i)];
    t->setVisible(i < cameraCount_);
    if (i >= cameraCount_) continue;
    const auto& c = r["cameras"][static_cast<std::size_t>(i)];
    cameraNames_ << QString::fromStdString(c["name"].get<std::string>());
    t->setCamera(cameraNames_.back(),
                 QString::fromStdString(concat(c["product"].get<std::string>(), "\n",
                                               c["port"].get<std::string>(), "\nserial ",
                                               c["serial"].get<std::string>())));
    t->setState(QString::fromStdString(c["state"].get<std::string>()), c["state"] == "ok");
    t->setBattery(QString::fromStdString(c["battery"].get<std::string>()));
  }
  QString text = tr("%n camera(s)", nullptr, cameraCount_);
  if (emulated_)
    text += r["notice"].get<std::string>().empty()
                ? tr(" — the built-in emulated rig")
                : tr(" — the built-in emulated rig (no camera found)");
  const std::string led = r["led_port"].get<std::string>();
  text += led.empty() ? tr("; no LED controller")
                      : tr("; LED controller on %1").arg(QString::fromStdString(led));
  for (const auto& a : r["advice"]) text += "\n" + QString::fromStdString(a.get<std::string>());
  rigStatus_->setText(text);
  showLed(r["led"]);
  const bool ready = cameraCount_ > 0 && !led.empty();
  live_->setEnabled(ready);
  capture_->setEnabled(ready);
  refreshInterrupted();
}

void CaptureWorkspace::showLed(const nlohmann::json& led) {
  if (!led.is_object() || led.empty()) return;
  ledStatus_ = led;
  QString levels;
  for (const auto& [name, level] : led["levels"].items())
    levels += QString("%1 %2  ").arg(QString::fromStdString(name)).arg(level.get<unsigned>());
  QString temps;
  for (const auto& t : led["temperatures_c"])
    temps += QString("%1 °C  ").arg(t.get<double>(), 0, 'f', 1);
  QString faults;
  for (const auto& f : led["faults"])
    if (f != "none") faults += QString::fromStdString(f.get<std::string>()) + " ";
  ledText_->setText(
      tr("Preset %1<br>Levels: %2<br>Temperatures: %3<br>Faults: %4")
          .arg(QString::fromStdString(led.value("preset", "none")), levels, temps,
               faults.isEmpty() ? tr("none") : "<b style='color:#c62828'>" + faults + "</b>"));
  const double limit = led.value("blue_limit", 0.0), dose = led.value("blue_dose", 0.0);
  blueBudget_->setValue(limit > 0 ? static_cast<int>(std::lround(100 * dose / limit)) : 0);
}

void CaptureWorkspace::setLiveView(bool on) {
  if (!on) {
    if (liveJob_) jobs_.cancel(liveJob_);
    liveJob_ = 0;
    if (live_->isChecked()) {
      const QSignalBlocker block(live_);
      live_->setChecked(false);
    }
    return;
  }
  if (liveJob_ || !connected()) return;
  if (!live_->isChecked()) {
    const QSignalBlocker block(live_);
    live_->setChecked(true);
  }
  liveJob_ = startLiveJob(true);
}

void CaptureWorkspace::setLiveLight(const QString& preset) {
  light_->setCurrentIndex(std::max(0, light_->findData(preset)));
}

int CaptureWorkspace::grabFrames() {
  return startLiveJob(false);
}

// Live view: the sphere shows the chosen light while every camera sends frames (at most 4 per
// second each); the lights go off when it stops.
int CaptureWorkspace::startLiveJob(bool loop) {
  std::shared_ptr<RigHolder> holder = rig_;
  const QString light = light_->currentData().toString();
  const bool normalise = normalise_->isChecked(), linear = emulated_;
  return jobs_.submit(
      loop ? tr("Live view (%1)").arg(light_->currentText()) : tr("Live frames"),
      [holder, light, loop, normalise, linear, this](const JobContext& ctx) {
        std::lock_guard lock(holder->mutex);
        if (!holder->connection) fail("the rig is not connected");
        capture::SphereLights lights(holder->connection->ledPort, holder->profile);
        lights.show(lightNamed(light));
        auto lastStatus = std::chrono::steady_clock::now() - std::chrono::seconds(10);
        nlohmann::json led;
        do {
          const auto t0 = std::chrono::steady_clock::now();
          std::vector<std::string> errors;
          const std::vector<std::string> jpegs = holder->connection->rig->previewAll(&errors);
          std::vector<QImage> frames(jpegs.size());
          for (std::size_t i = 0; i < jpegs.size(); ++i) {
            const QImage decoded = QImage::fromData(reinterpret_cast<const uchar*>(jpegs[i].data()),
                                                    static_cast<int>(jpegs[i].size()), "JPG");
            if (!decoded.isNull()) frames[i] = displayOf(decoded, linear, normalise, kTileFrame);
          }
          if (t0 - lastStatus > std::chrono::seconds(1)) {
            led = lights.status();
            lastStatus = t0;
          }
          QMetaObject::invokeMethod(
              this, [this, frames, errors, led] { showFrames(frames, errors, led); },
              Qt::QueuedConnection);
          if (!loop) break;
          std::this_thread::sleep_until(t0 + std::chrono::milliseconds(250));
        } while (!ctx.cancelled());
        return std::function<void()>();
      });
}

void CaptureWorkspace::showFrames(const std::vector<QImage>& frames,
                                  const std::vector<std::string>& errors,
                                  const nlohmann::json& led) {
  for (std::size_t i = 0; i < frames.size() && i < tiles_.size(); ++i) {
    tiles_[i]->setFrame(frames[i]);
    if (i < errors.size() && !errors[i].empty()) {
      tiles_[i]->setState(tr("no answer"), false);
      tiles_[i]->setWarning(QString::fromStdString(errors[i]));
    }
  }
  ++framesShown_;
  showLed(led);
}

}  // namespace skin::ui

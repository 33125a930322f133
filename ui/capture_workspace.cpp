#include "ui/capture_workspace.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDateTime>
#include <QDir>
#include <QFileInfo>
#include <QFormLayout>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QListWidget>
#include <QLoggingCategory>
#include <QProgressBar>
#include <QPushButton>
#include <QRegularExpression>
#include <QSignalBlocker>
#include <QStandardPaths>
#include <QTimer>
#include <QVBoxLayout>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "core/color/conversions.h"
#include "core/io/image_io.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "hardware/capture/capture_session.h"
#include "hardware/capture/journal.h"
#include "hardware/capture/rig_connection.h"
#include "hardware/capture/sphere_lights.h"
#include "ui/file_field.h"
#include "ui/fit_workspace.h"

Q_LOGGING_CATEGORY(lcCapture, "skinstudio.capture")

namespace skin::ui {

// The rig, used only from jobs (the queue runs one at a time); the mutex guards the handover.
struct RigHolder {
  std::mutex mutex;
  std::unique_ptr<capture::RigConnection> connection;
  RigProfile profile;
};

namespace {

constexpr int kTileFrame = 220;  // the longest side of a tile's frame, in pixels
constexpr int kStripIcon = 96;

// A frame for the screen: reduced to `maxSide`, optionally scaled so that its 99th percentile is
// near white (emulated and raw shots are dark), sRGB-encoded when the data are linear. Linear
// data are camera RGB without white balance: each channel gets its own gain then.
QImage toDisplay(int width, int height, const std::function<void(int, int, float*)>& pixel,
                 bool linear, bool normalise, int maxSide) {
  if (width <= 0 || height <= 0) return {};
  const int step = std::max(1, (std::max(width, height) + maxSide - 1) / maxSide);
  const int w = width / step, h = height / step;
  std::vector<float> rgb(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  std::array<std::vector<float>, 4> samples;  // R, G, B, and the brightest channel
  for (auto& s : samples) s.reserve(rgb.size() / 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float* p = &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                       static_cast<std::size_t>(x)) *
                      3];
      pixel(x * step, y * step, p);
      for (int c = 0; c < 3; ++c) samples[static_cast<std::size_t>(c)].push_back(p[c]);
      samples[3].push_back(std::max({p[0], p[1], p[2]}));
    }
  std::array<float, 3> gain{1, 1, 1};
  if (normalise && !samples[3].empty())
    for (int c = 0; c < 3; ++c) {
      const float top =
          capture::percentile(samples[linear ? static_cast<std::size_t>(c) : 3], 0.99);
      if (top > 1e-4f) gain[static_cast<std::size_t>(c)] = 0.95f / top;
    }
  QImage out(w, h, QImage::Format_RGB888);
  for (int y = 0; y < h; ++y) {
    uchar* line = out.scanLine(y);
    for (int x = 0; x < w * 3; ++x) {
      const float v = rgb[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) * 3 +
                          static_cast<std::size_t>(x)] *
                      gain[static_cast<std::size_t>(x % 3)];
      line[x] = static_cast<uchar>(
          std::lround(255 * (linear ? srgbEncode(std::clamp(static_cast<double>(v), 0.0, 1.0))
                                    : std::clamp(v, 0.0f, 1.0f))));
    }
  }
  return out;
}

QImage displayOf(const QImage& decoded, bool linear, bool normalise, int maxSide) {
  const QImage rgb = decoded.convertToFormat(QImage::Format_RGB888);
  return toDisplay(
      rgb.width(), rgb.height(),
      [&](int x, int y, float* p) {
        const uchar* s = rgb.constScanLine(y) + 3 * x;
        for (int c = 0; c < 3; ++c) p[c] = s[c] / 255.0f;
      },
      linear, normalise, maxSide);
}

QImage displayOf(const Image& image, bool linear, bool normalise, int maxSide) {
  return toDisplay(
      image.width, image.height,
      [&](int x, int y, float* p) {
        const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                              static_cast<std::size_t>(x);
        for (int c = 0; c < 3; ++c) p[c] = image.at(i, std::min(c, image.channels - 1));
      },
      linear, normalise, maxSide);
}

capture::LightSetting lightNamed(const QString& preset) {
  capture::LightSetting l;
  l.preset = preset.toStdString();
  return l;
}

}  // namespace

// ---- CameraTile -----------------------------------------------------------------------------

CameraTile::CameraTile(QWidget* parent) : QFrame(parent) {
  setFrameShape(QFrame::StyledPanel);
  name_ = new QLabel(tr("—"), this);
  QFont bold = name_->font();
  bold.setBold(true);
  name_->setFont(bold);
  state_ = new QLabel(this);
  battery_ = new QLabel(this);
  image_ = new QLabel(this);
  image_->setMinimumSize(kTileFrame / 2, kTileFrame / 3);
  image_->setAlignment(Qt::AlignCenter);
  image_->setText(tr("no frame"));
  image_->setStyleSheet("background: #202020; color: #a0a0a0;");
  warningLabel_ = new QLabel(this);
  warningLabel_->setWordWrap(true);
  progress_ = new QProgressBar(this);
  progress_->setMaximumHeight(10);
  progress_->setTextVisible(false);
  progress_->setValue(0);
  auto* top = new QHBoxLayout;
  top->addWidget(name_);
  top->addStretch();
  top->addWidget(battery_);
  top->addWidget(state_);
  auto* v = new QVBoxLayout(this);
  v->setContentsMargins(4, 4, 4, 4);
  v->addLayout(top);
  v->addWidget(image_, 1);
  v->addWidget(progress_);
  v->addWidget(warningLabel_);
}

void CameraTile::setCamera(const QString& name, const QString& detail) {
  name_->setText(name);
  setToolTip(detail);
}

void CameraTile::setState(const QString& state, bool ok) {
  state_->setText(state);
  state_->setStyleSheet(ok ? "color: #2e7d32;" : "color: #c62828; font-weight: bold;");
}

void CameraTile::setBattery(const QString& battery) {
  battery_->setText(battery.isEmpty() ? QString() : tr("battery %1").arg(battery));
}

void CameraTile::setFrame(const QImage& frame) {
  if (frame.isNull()) return;
  image_->setPixmap(QPixmap::fromImage(frame));
  hasFrame_ = true;
}

void CameraTile::setWarning(const QString& warning) {
  warning_ = warning;
  warningLabel_->setText(warning);
  flash(false);
}

void CameraTile::flash(bool on) {
  warningLabel_->setStyleSheet(warning_.isEmpty() ? QString()
                               : on               ? "background: #c62828; color: white;"
                                                  : "color: #c62828;");
}

void CameraTile::setProgress(int done, int total) {
  progress_->setRange(0, std::max(1, total));
  progress_->setValue(std::min(done, std::max(1, total)));
}

// ---- CaptureWorkspace -----------------------------------------------------------------------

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

  // The LED panel.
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

  // The session.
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
  fitAll_->setToolTip(tr("queue a fit of each camera's pair with the Fit form's quality"));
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

  auto* top = new QHBoxLayout;
  top->addWidget(connect_);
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
  refreshInterrupted();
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
void CaptureWorkspace::setPreset(const QString& nameOrFile) {
  preset_->setCurrentText(nameOrFile);
}

QStringList CaptureWorkspace::filmStrip() const {
  QStringList out;
  for (int i = 0; i < strip_->count(); ++i) out << strip_->item(i)->text();
  return out;
}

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

int CaptureWorkspace::connectRig() {
  std::shared_ptr<RigHolder> holder = rig_;
  const std::shared_ptr<const RigProfile> profile = session_.rig();
  setLiveView(false);
  return jobs_.submit(tr("Connect the rig"), [holder, profile, this](const JobContext&) {
    std::lock_guard lock(holder->mutex);
    holder->connection.reset();  // a reconnect closes the cameras first
    capture::RigConnectionOptions o;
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
  if (emulated_) text += tr(" — the built-in emulated rig (no camera found)");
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

// kind: 0 resume, 1 close, 2 verify.
int CaptureWorkspace::sessionJob(const QString& title, const QString& dir, int kind) {
  std::shared_ptr<RigHolder> holder = rig_;
  if (kind == 0) {
    if (!connected()) {
      status_->setText(tr("Connect the rig first."));
      return 0;
    }
    setLiveView(false);
    capturing_ = dir;
    poll_->start();
  }
  return jobs_.submit(title, [holder, dir, kind, this](const JobContext& ctx) {
    const std::filesystem::path path = dir.toStdString();
    auto log = [](const std::string& m) {
      qCInfo(lcCapture).noquote() << QString::fromStdString(m);
    };
    QString text, state;
    if (kind == 2) {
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
      if (kind == 1) {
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
    return std::function<void()>([this, dir, text, state, kind] {
      if (kind == 0) {
        poll_->stop();
        pollJournal();
        capturing_.clear();
      }
      status_->setText(text);
      if (kind != 2) {
        lastState_ = state;
        showSession(dir);
        refreshInterrupted();
        emit sessionFinished(dir, state);
      }
    });
  });
}

int CaptureWorkspace::resumeSession(const QString& dir) {
  return sessionJob(tr("Resume %1").arg(QFileInfo(dir).fileName()), dir, 0);
}
int CaptureWorkspace::closeSession(const QString& dir) {
  return sessionJob(tr("Close %1").arg(QFileInfo(dir).fileName()), dir, 1);
}
int CaptureWorkspace::verifySession(const QString& dir) {
  if (dir.isEmpty()) return 0;
  return sessionJob(tr("Verify %1").arg(QFileInfo(dir).fileName()), dir, 2);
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
  if (info.contains("fit_hint")) {
    fit_->setEncoding(QString::fromStdString(info["fit_hint"].value("input_encoding", "linear")));
    fit_->setWhiteLevel(info["fit_hint"].value("white_level", 1.0));
  }
  int last = 0;
  for (const auto& p : pairs) {
    fit_->setBroadband(QString::fromStdString(p.broadband.string()));
    fit_->setBlueMix(QString::fromStdString(p.blueMix.string()));
    if (const int id = fit_->startFit("maps-" + QString::fromStdString(p.camera))) last = id;
  }
  status_->setText(tr("Queued %n fit(s) of %1; the maps appear in the Session panel.", nullptr,
                      static_cast<int>(pairs.size()))
                       .arg(QFileInfo(lastSession_).fileName()));
  return last;
}

}  // namespace skin::ui

#pragma once
// Internal to the Capture workspace's files: the rig it holds across jobs, its log category and
// frames for the screen.
#include <QImage>
#include <QLoggingCategory>
#include <memory>
#include <mutex>

#include "core/io/image_io.h"
#include "core/rig/rig_profile.h"
#include "hardware/capture/rig_connection.h"

Q_DECLARE_LOGGING_CATEGORY(lcCapture)

namespace skin::ui {

// The rig, used only from jobs (the queue runs one at a time); the mutex guards the handover.
struct RigHolder {
  std::mutex mutex;
  std::unique_ptr<capture::RigConnection> connection;
  RigProfile profile;
};

inline constexpr int kTileFrame = 220;  // the longest side of a tile's frame, in pixels
inline constexpr int kStripIcon = 96;

// A frame for the screen: reduced to `maxSide`, optionally scaled so that its 99th percentile is
// near white (emulated and raw shots are dark), sRGB-encoded when the data are linear. Linear
// data are camera RGB without white balance: each channel gets its own gain then.
QImage displayOf(const QImage& decoded, bool linear, bool normalise, int maxSide);
QImage displayOf(const Image& image, bool linear, bool normalise, int maxSide);

}  // namespace skin::ui

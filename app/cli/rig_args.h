#pragma once
// The rig options the camera and capture commands share, and the rig they open: the built-in
// emulated rig with --emulated, else the configured or detected cameras, or the emulated rig
// (said on stderr) when there are none (docs/hardware.md "The emulated rig").
#include "app/cli/command.h"
#include "hardware/capture/rig_connection.h"

namespace skin::cli {

extern const Option kCameraPorts, kCaptureTarget, kCallTimeout, kLedPort, kEmulated;
capture::RigConnection openRig(const Args& a);

}  // namespace skin::cli

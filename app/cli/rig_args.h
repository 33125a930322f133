#pragma once
// The rig options the camera and capture commands share, and the rig they open: the configured
// or detected cameras, else the built-in emulated rig (docs/cli.md "camera").
#include "app/cli/command.h"
#include "hardware/capture/rig_connection.h"

namespace skin::cli {

extern const Option kCameraPorts, kCaptureTarget, kCallTimeout, kLedPort;
capture::RigConnection openRig(const Args& a);

}  // namespace skin::cli

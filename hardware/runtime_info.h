#pragma once
// The Qt runtime under the hardware layer: its version (for `skinstudio --version`), and the
// application object that Qt's device classes need.
#include <string>

namespace skin::hardware {

std::string qtRuntimeVersion();

// Creates a QCoreApplication if none exists (the CLI has none): QSerialPort needs an event
// dispatcher in the thread that opens it. Call from the main thread.
void ensureQtApplication();

}  // namespace skin::hardware

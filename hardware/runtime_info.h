#pragma once
// Versions of the runtime libraries the hardware layer is built on, for `skinstudio --version`.
#include <string>

namespace skin::hardware {

std::string qtRuntimeVersion();

}  // namespace skin::hardware

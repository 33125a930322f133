#pragma once
// Bench: what the camera rig costs, against the PTP/IP emulators through libgphoto2 — capture to
// disk for nine cameras against image size and format, the software-trigger spread, and the
// live-view frame rate against the number of cameras streaming.
#include <vector>

#include "core/bench/bench.h"

namespace skin::camera {

std::vector<bench::Case> benchCases();

}  // namespace skin::camera

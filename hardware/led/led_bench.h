#pragma once
// Bench: what the LED controller's reply timeout costs and buys, against the firmware emulator on
// a pseudo-terminal with a slow, lossy link.
#include <vector>

#include "core/bench/bench.h"

namespace skin::led {

std::vector<bench::Case> benchCases();

}  // namespace skin::led

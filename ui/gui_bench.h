#pragma once
// Bench cases that need the GUI: how responsive the window stays while a fit runs, and how
// quickly the Render workspace relights.
#include <vector>

#include "core/bench/bench.h"

namespace skin::ui {

std::vector<bench::Case> benchCases();

}  // namespace skin::ui

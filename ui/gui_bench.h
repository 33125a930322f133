#pragma once
// Bench cases that need the GUI: how responsive the window stays while a fit runs, and how
// quickly the Render workspace relights.
#include <memory>
#include <vector>

#include "core/bench/bench.h"

class QApplication;

namespace skin::ui {

std::vector<bench::Case> benchCases();

// The QApplication the GUI cases need (on the offscreen platform without a display), or null
// when an application exists. The bench command makes it before the first case: a hardware case
// would otherwise make a plain QCoreApplication first, after which no widget can be made.
std::unique_ptr<QApplication> ensureBenchApplication();

}  // namespace skin::ui

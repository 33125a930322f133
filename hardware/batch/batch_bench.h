#pragma once
// Bench: what a batch unit costs on this machine at the rig's full frame (6000 × 4000, the
// Canon 800D; 1500 × 1000 with --quick): each stage's per-unit time (median and worst of the
// runs), units per hour, and the wall time of a 100-session study on N such nodes.
#include <vector>

#include "core/bench/bench.h"

namespace skin::batch {

std::vector<bench::Case> benchCases();

}  // namespace skin::batch
